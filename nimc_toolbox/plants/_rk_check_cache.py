"""The RK4-vs-CVODES check once per plant step and region, not once per run.

:func:`~nimc_toolbox.plants.rk_step_error` costs :data:`~nimc_toolbox.plants.CHECK_SAMPLES`
CVODES steps per run (about 2.7 ms on the README's tank, as much as half of a 2,000-sample
compiled run). The one-step difference it measures is a function of the state and the
held input only, for a given RK4 step (the plant's residual, dt and the substep count:
one ``step_function``) and parameter vector. :func:`checked_step_error` therefore keeps,
per (step function, parameters), the *regions* earlier checks measured: the box of
states and of inputs that run covered, the largest change of each state in one sample,
and the largest absolute difference per state at the samples it checked.

A later run is **not** checked again on its own samples when all of these hold:

* its states and inputs stay inside the box of one stored region (every sample);
* no state changes more in one sample than it did in that region's run;
* the stored absolute differences, divided by this run's own state ranges, are within
  :data:`~nimc_toolbox.plants.RK_CHECK_TOLERANCE` (a run with smaller ranges is judged
  more strictly, as the per-run check would).

Otherwise (it leaves every stored region, moves faster, or would fail on the stored
numbers) the run is checked on its own samples as before, and a passing region is stored.
What is checked once is therefore the difference at the samples of the run that first
covered a region; what is checked per run is that the run stays in that region at every
sample (a box test on its states and inputs, no CVODES step).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ._rk_check import RK_CHECK_TOLERANCE, run_states, state_scales, step_errors
from ._steppers import Stepper

__all__ = ["MAX_KEYS", "MAX_REGIONS", "StepCheck", "checked_step_error", "clear_check_cache"]

MAX_KEYS = 32
"""(step function, parameters) pairs kept (the oldest dropped first)."""

MAX_REGIONS = 8
"""Regions kept per pair (the oldest dropped first)."""


@dataclass(frozen=True)
class StepCheck:
    """What :func:`checked_step_error` measured.

    Attributes
    ----------
    error : float
        As :func:`~nimc_toolbox.plants.rk_step_error`: the largest one-step difference
        relative to this run's state ranges (inf: not trustworthy).
    reused : bool
        True when the differences were measured on an earlier run whose region this run
        stays in (no CVODES step this run), False when measured on this run.
    """

    error: float
    reused: bool


@dataclass(frozen=True)
class _Region:
    s_low: np.ndarray
    s_high: np.ndarray
    u_low: np.ndarray
    u_high: np.ndarray
    move: np.ndarray
    abs_error: np.ndarray

    def holds(self, S: np.ndarray, U: np.ndarray, move: np.ndarray) -> bool:
        return bool(
            np.all(S >= self.s_low)
            and np.all(S <= self.s_high)
            and np.all(U >= self.u_low)
            and np.all(U <= self.u_high)
            and np.all(move <= self.move)
        )


_REGIONS: dict[tuple, tuple[ca.Function, list[_Region]]] = {}


def clear_check_cache() -> None:
    """Forget every stored region (the next run of each plant step is checked on itself)."""
    _REGIONS.clear()


def checked_step_error(
    stepper: Stepper, U: np.ndarray, x0: np.ndarray, *, states: np.ndarray | None = None
) -> StepCheck:
    """:func:`~nimc_toolbox.plants.rk_step_error`, reusing an earlier run's check inside its region.

    Parameters
    ----------
    stepper : Stepper
        The RK4 stepper the run used.
    U : numpy.ndarray of shape (n_samples, n_inputs)
        The run's inputs u_1 ... u_N.
    x0 : numpy.ndarray of shape (n_states,)
        The run's initial physical state.
    states : numpy.ndarray of shape (n_samples + 1, n_internal), optional
        The run's internal states s_0 ... s_N (default: replayed from ``x0``).

    Returns
    -------
    StepCheck
    """
    U = np.asarray(U, dtype=float)
    if U.shape[0] == 0:
        return StepCheck(0.0, False)
    S = run_states(stepper, U, x0) if states is None else np.asarray(states, dtype=float)
    if S is None or not (np.all(np.isfinite(S)) and np.all(np.isfinite(U))):
        return StepCheck(float("inf"), False)
    fn = stepper.step_function
    p = np.asarray(stepper.plant.p, dtype=float).ravel()
    key = (id(fn), p.tobytes())
    hit = _REGIONS.get(key)
    regions = hit[1] if hit is not None and hit[0] is fn else []
    scale = state_scales(S)
    move = np.max(np.abs(np.diff(S, axis=0)), axis=0)
    for region in regions:
        if region.holds(S, U, move):
            error = float(np.max(region.abs_error / scale))
            if error <= RK_CHECK_TOLERANCE:
                return StepCheck(error, True)
    abs_error = step_errors(stepper, U, S)
    if abs_error is None:
        return StepCheck(float("inf"), False)
    error = float(np.max(abs_error / scale))
    if not np.isfinite(error):
        return StepCheck(float("inf"), False)
    if error <= RK_CHECK_TOLERANCE:
        region = _Region(
            S.min(axis=0), S.max(axis=0), U.min(axis=0), U.max(axis=0), move, abs_error
        )
        if hit is None or hit[0] is not fn:
            if len(_REGIONS) >= MAX_KEYS:
                _REGIONS.pop(next(iter(_REGIONS)))
            _REGIONS[key] = (fn, regions)  # the function kept: its id stays its own
        regions.append(region)
        del regions[:-MAX_REGIONS]
    return StepCheck(error, False)
