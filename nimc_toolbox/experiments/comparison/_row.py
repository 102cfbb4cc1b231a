"""One row of :func:`~nimc_toolbox.experiments.compare`'s table: a controller on one plant."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...controllers import input_limits
from ...plants import Plant
from ...simulation import BOUNDED_VERDICTS, SimResult
from .._solver import input_violation, solver_record
from ._adapted import adaptation_text
from ._pinned import pinned_text
from ._status import no_inverse_text, outside_text, relay_text, u_outside

__all__ = ["SENSOR_SUFFIX", "ComparisonRow"]

SENSOR_SUFFIX = " + sensor"
"""Appended to the plant label of the runs through the noisy/quantised sensor."""


@dataclass(frozen=True)
class ComparisonRow:
    """One plant x controller run, summarised (per output channel, in plant order).

    Attributes
    ----------
    plant : str
        "nominal" or "drifted", with :data:`SENSOR_SUFFIX` for the runs through the
        noisy sensor.
    controller : str
        One of :data:`COMPARE_CONTROLLERS`.
    mse : tuple of float
        Mean of (y - y_d)^2 per output (``inf`` where the run diverged).
    settling_time, overshoot : tuple of float
        On the first reference step (NaN where r does not step, ``inf`` unsettled).
    u_peak, u_rms, u_tv, chatter, saturated : tuple of float
        What the actuator saw, per input.
    diverged : bool
    t_diverged : float or None
    cause : str
    seconds : float
        Wall time of the run (without design; the NMPC's includes building its problem).
    seconds_per_sample : float
        ``seconds`` over the run's samples.
    violation, violation_fraction : float
        How far the applied input left the limits in force (``u_limit`` within the
        plant's ``input_range``): largest excess, and fraction of the samples with one
        (:func:`~nimc_toolbox.experiments._solver.input_violation`).
    solver : dict or None
        NMPC only: :func:`~nimc_toolbox.experiments._solver.solver_record`
        (failed solves with their time and status, solve time per sample median / max).
    verdict : str
        The run's :attr:`~nimc_toolbox.simulation.SimResult.verdict` kind ("tracking",
        "inaccurate", "stuck", "saturated", "growing", "left_region", "diverged").
    verdict_reason : str
        Its sentence.
    status : str
        The table's status cell: the verdict, with the cause where it is known (an
        exact inverse with no root in the plant's ``input_range``: "no inverse: u = 8.88
        outside input_range [0, 4] at t = 0.02 h; give u_limit"; an input that left the
        limits in force: "tracking; u reached 6.35 outside [0, 4]";
        :mod:`~nimc_toolbox.experiments.comparison._status`). Empty: built without it.
        An adaptive row adds what its adaptation did ("; adaptation: 0 RLS steps, 0
        stability and 1 large-error events (why)",
        :mod:`~nimc_toolbox.experiments.comparison._adapted`).
    adaptation : dict or None
        An adaptive NIMC's run: :func:`~nimc_toolbox.controllers.adaptation_record`
        (events, RLS steps, the supervisor's skips, the reason when nothing was learnt).
    """

    plant: str
    controller: str
    mse: tuple[float, ...]
    settling_time: tuple[float, ...]
    overshoot: tuple[float, ...]
    u_peak: tuple[float, ...]
    u_rms: tuple[float, ...]
    u_tv: tuple[float, ...]
    chatter: tuple[float, ...]
    saturated: tuple[float, ...]
    diverged: bool
    t_diverged: float | None
    cause: str
    seconds: float
    seconds_per_sample: float = math.nan
    violation: float = 0.0
    violation_fraction: float = 0.0
    solver: dict[str, Any] | None = None
    verdict: str = ""
    verdict_reason: str = ""
    status: str = ""
    adaptation: dict[str, Any] | None = None

    @property
    def bounded(self) -> bool:
        """The run stayed in its region without a growing error (by its verdict)."""
        if not self.verdict:
            return not self.diverged
        return self.verdict in BOUNDED_VERDICTS

    @classmethod
    def failed(cls, plant: str, controller: str, n_outputs: int, n_inputs: int, why: str) -> Any:
        """The row of a controller that could not be designed (no run: nothing measured).

        Parameters
        ----------
        plant : str
        controller : str
        n_outputs, n_inputs : int
            The plant's channels (the numbers are NaN, the MSE ``inf``).
        why : str
            What failed, e.g. "identification failed: NotInvertibleError: ...".

        Returns
        -------
        ComparisonRow
            ``verdict`` "failed", ``verdict_reason`` ``why``; ``status`` its first two
            clauses ("identification failed: IdentificationError"; the findings say
            the rest once).
        """
        nan_y, nan_u = (math.nan,) * n_outputs, (math.nan,) * n_inputs
        return cls(
            plant, controller, (math.inf,) * n_outputs, nan_y, nan_y, nan_u, nan_u, nan_u,
            nan_u, nan_u, diverged=False, t_diverged=None, cause=why, seconds=0.0,
            verdict="failed", verdict_reason=why, status=":".join(why.split(":")[:2]),
        )  # fmt: skip

    @classmethod
    def from_result(
        cls,
        plant: str,
        controller: str,
        res: SimResult,
        seconds: float,
        model: Plant | None = None,
        u_limit: Any = None,
        time_unit: str = "s",
    ) -> Any:
        """The row of one run.

        Parameters
        ----------
        plant : str
            "nominal" or "drifted".
        controller : str
        res : SimResult
        seconds : float
            Wall time of the run.
        model : Plant, optional
            The simulated plant, whose ``input_range`` bounds the input (default: no
            violation is computed).
        u_limit : optional
            The input limit every controller had.
        time_unit : str, default "s"
            The plant's time unit (for the status cell's times).

        Returns
        -------
        ComparisonRow
        """
        m = list(res.metrics().values())

        def col(key: str) -> tuple[float, ...]:
            return tuple(float(c[key]) for c in m)

        viol = {"max": 0.0, "fraction": 0.0}
        record = solver_record(res)
        status = res.verdict.kind.value
        if res.diverged:
            status = f"diverged at {res.t_diverged:.3g} {time_unit}"
        if model is not None:
            viol = input_violation(res, model, u_limit)
            rng = np.array(model.input_range, dtype=float).reshape(-1, 2)
            lim = input_limits(u_limit, rng.shape[0])
            low, high = np.maximum(lim.low, rng[:, 0]), np.minimum(lim.high, rng[:, 1])
            names = list(model.inputs)
            inverse = no_inverse_text(res.cause, rng.tolist(), res.t_diverged, time_unit, names)
            if res.diverged and inverse is not None:
                status = inverse
            elif viol["fraction"] and res.u[1:].size:
                where = outside_text(
                    u_outside(res.u[1:], low, high), list(zip(low, high, strict=True)), names
                )
                status += f"; {where}" if where else ""
        if not res.diverged:
            status += relay_text(res, m, time_unit)
            if model is not None:
                status += pinned_text(res, low, high, time_unit, record)
        adapted = res.meta.get("adaptation")
        status += adaptation_text(adapted)

        return cls(
            plant,
            controller,
            tuple(float(v) for v in res.mse),
            col("settling_time"),
            col("overshoot"),
            col("u_peak"),
            col("u_rms"),
            col("u_tv"),
            col("chatter"),
            col("saturated"),
            res.diverged,
            res.t_diverged,
            res.cause,
            seconds,
            seconds / max(len(res.t) - 1, 1),
            viol["max"],
            viol["fraction"],
            record,
            res.verdict.kind.value,
            res.verdict.reason,
            status,
            adapted,
        )
