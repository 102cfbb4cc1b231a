"""What a run costs and whether it kept its limits: per-sample compute, solver record, violations.

Shared by :func:`~nimc_toolbox.experiments.compare`, the reproduction, the sweeps and
``nimc simulate``, so every comparison reports the same figures for every controller:

* :func:`input_violation` - how far the applied input left the limits in force (the
  controller's ``u_limit`` intersected with the plant's ``input_range``): the largest
  excess and the fraction of samples with one, for any controller;
* :func:`solver_record` - an NMPC run's solver figures from its recorded signals
  (failed solves as events with their time and status, solve time per sample median
  and max, iterations, the limit violation of the command before the final clip);
  None for a controller without a solver.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..controllers import SolverStatus, ULimit, input_limits, solver_statistics
from ..plants import Plant
from ..simulation import RANGE_TOLERANCE, SimResult, range_excess

__all__ = ["MAX_EVENTS", "NMPC_SOLVER", "VIOLATION_TOLERANCE", "input_violation", "solver_record"]

NMPC_SOLVER = "sqp-rti"
"""The solver of the harness's NMPC (reproduction, ``nimc simulate``, :func:`compare`,
sweeps): the real-time iteration, one QP per sample from the shifted plan. On the 12
scenarios of the realistic setting and the README's two own plants it gives the MSE of
IPOPT to 2-3 digits at 0.15-0.45 times the solve time (docs/nmpc.md); horizon, grid and
weights are the fairness rule's defaults either way."""

MAX_EVENTS = 20
"""At most this many failed solves are listed one by one (all are counted)."""

VIOLATION_TOLERANCE = RANGE_TOLERANCE
"""An input beyond a bound by more than this times (1 + |u|) counts as a violation
(:func:`~nimc_toolbox.simulation.range_excess`'s tolerance)."""


def input_violation(res: SimResult, plant: Plant, u_limit: ULimit = None) -> dict[str, float]:
    """How far the applied inputs left ``u_limit`` within ``plant.input_range``.

    Parameters
    ----------
    res : SimResult
    plant : Plant
        The simulated plant (its ``input_range`` is what the actuator can do).
    u_limit : float, sequence or sequence of (low, high), optional
        The limit every controller of the comparison was given.

    Returns
    -------
    dict
        ``max`` (largest excess over a bound, input units, 0 when none) and
        ``fraction`` (of samples k = 1 ... N with any channel beyond a bound).
    """
    q = res.u.shape[1]
    lim = input_limits(u_limit, q)
    rng = np.array(plant.input_range, dtype=float).reshape(q, 2)
    low, high = np.maximum(lim.low, rng[:, 0]), np.minimum(lim.high, rng[:, 1])
    u = res.u[1:]
    if not u.size:
        return {"max": 0.0, "fraction": 0.0}
    excess, beyond = range_excess(u, low, high)
    return {"max": float(excess.max()), "fraction": float(beyond.any(axis=1).mean())}


def solver_record(res: SimResult) -> dict[str, Any] | None:
    """An NMPC run's solver figures, or None when the controller recorded no solver signals.

    Parameters
    ----------
    res : SimResult
        A run of :class:`~nimc_toolbox.controllers.NMPC` (its ``solver_ok``,
        ``solver_status``, ``solve_time`` ... signals).

    Returns
    -------
    dict or None
        ``samples``, ``failures`` (failed solves: each applied the shifted plan or the
        last input, none raised), ``failure_events`` (the first :data:`MAX_EVENTS` as
        ``{"t": s, "status": name}``), ``failure_status`` (count per status name),
        ``solve_time_median``, ``solve_time_max``, ``step_time_median`` (s per sample),
        ``iterations_median``, ``iterations_max``, ``violation_max`` (how far a command
        broke the input limits before the final clip), ``plan_violation_max`` and
        ``flat_step_offs`` (samples on which the real-time iteration moved its warm start
        off a bound where the model is flat in the input; 0 for IPOPT).
    """
    signals: Mapping[str, Any] = res.signals
    if "solver_ok" not in signals:
        return None
    stats = solver_statistics(signals)
    ok = np.asarray(signals["solver_ok"], dtype=bool).reshape(-1)
    status = np.asarray(signals.get("solver_status", np.zeros(ok.size)), dtype=int).reshape(-1)
    t = res.t[1 : 1 + ok.size]
    bad = np.flatnonzero(~ok)
    names = {int(s): s.name for s in SolverStatus}
    counts: dict[str, int] = {}
    for k in bad:
        name = names.get(int(status[k]), str(int(status[k])))
        counts[name] = counts.get(name, 0) + 1
    events = [
        {"t": float(t[k]), "status": names.get(int(status[k]), str(int(status[k])))}
        for k in bad[:MAX_EVENTS]
    ]

    def num(key: str) -> float | None:
        v = stats[key]
        return None if not math.isfinite(v) else float(v)

    return {
        "samples": int(ok.size),
        "failures": int(bad.size),
        "failure_events": events,
        "failure_status": counts,
        "solve_time_median": num("solve_time_median"),
        "solve_time_max": num("solve_time_max"),
        "step_time_median": num("step_time_median"),
        "iterations_median": num("iterations_median"),
        "iterations_max": num("iterations_max"),
        "violation_max": num("violation_max"),
        "plan_violation_max": num("plan_violation_max"),
        "flat_step_offs": int(
            np.count_nonzero(np.asarray(signals.get("flat_step_off", []), float))
        ),
    }
