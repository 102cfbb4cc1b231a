"""The status cell's "; u pinned at ..." part: an input held on a limit while the run failed.

A run that is not tracking and whose input sits on one limit for most of its samples,
without the reversals of a relay (:func:`~._status.relay_text`), says so in the table,
with why where the NMPC's solver record tells: "left_region; dose pinned at its upper
limit 2 on 100% of the samples from t = 0.1 min (0 failed solves: the plan chose the
limit)". An NMPC on a model that is flat in its input at that limit (a saturation or a
square inside the model) adds how often the real-time iteration stepped off it
(:mod:`~nimc_toolbox.controllers.nmpc._flat`). Every number is the run's own.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ...simulation import SimResult, direction_reversals
from ._status import RELAY_REVERSALS, RELAY_SHARE

__all__ = ["PIN_TOLERANCE", "pinned_text"]

PIN_TOLERANCE = 1e-6
"""An input within this times (1 + |limit|) of a limit sits on it."""


def pinned_text(
    res: SimResult,
    low: np.ndarray,
    high: np.ndarray,
    time_unit: str,
    solver: Mapping[str, Any] | None = None,
) -> str:
    """The "; NAME pinned at its upper limit 2 on 100% of the samples from t = ..." part.

    Parameters
    ----------
    res : SimResult
        The run (its verdict, applied inputs and, for an NMPC, ``flat_step_off`` and
        ``u_command`` signals).
    low, high : numpy.ndarray of shape (p,)
        The limits in force.
    time_unit : str
        The plant's time unit.
    solver : mapping, optional
        The run's :func:`~nimc_toolbox.experiments._solver.solver_record`.

    Returns
    -------
    str
        Empty for a tracking run, or when no input sat on one limit on at least
        :data:`~._status.RELAY_SHARE` of the samples with fewer than
        :data:`~._status.RELAY_REVERSALS` reversals.
    """
    if res.diverged or res.verdict.kind.value == "tracking" or res.u.shape[0] < 2:
        return ""
    u = res.u[1:]
    t = res.t[1 : 1 + u.shape[0]]
    parts = []
    for j, name in enumerate(res.inputs):
        for which, bound in (("lower", low[j]), ("upper", high[j])):
            if not np.isfinite(bound):
                continue
            on = np.abs(u[:, j] - bound) <= PIN_TOLERANCE * (1.0 + abs(bound))
            share = float(on.mean())
            if share < RELAY_SHARE or direction_reversals(u[:, j]) >= RELAY_REVERSALS:
                continue
            text = (
                f"{name} pinned at its {which} limit {bound:g} on {share:.0%} of the samples "
                f"from t = {t[int(np.argmax(on))]:.3g} {time_unit}"
            )
            parts.append(text + _why(res, solver, on, j))
    return f"; {'; '.join(parts)}" if parts else ""


def _why(res: SimResult, solver: Mapping[str, Any] | None, on: np.ndarray, j: int) -> str:
    """The NMPC's part: failed solves, whether the plan chose the limit, flat step-offs."""
    if solver is None:
        return ""
    failures = int(solver.get("failures", 0))
    cmd = res.signals.get("u_command")
    bits = [f"{failures} failed solves"]
    if cmd is not None:
        cmd = np.asarray(cmd, dtype=float).reshape(on.size, -1)[:, j]
        u = res.u[1 : 1 + on.size, j]
        chose = float(np.mean(np.abs(cmd[on] - u[on]) <= PIN_TOLERANCE * (1.0 + np.abs(u[on]))))
        bits.append(f"the plan chose the limit on {chose:.0%} of them")
    flat = res.signals.get("flat_step_off")
    if flat is not None:
        n = int(np.count_nonzero(np.asarray(flat, dtype=float).reshape(-1)[: on.size]))
        if n:
            bits.append(
                f"the model is flat in the input at a limit: the real-time iteration "
                f"stepped off it on {n} samples"
            )
    return f" ({'; '.join(bits)})"
