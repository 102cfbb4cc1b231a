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

Where a run leaves a stored region at only a few of its steps (at most
:data:`PARTIAL_FRACTION` of them; a run with another filter, gain or inverse of the same
loop typically passes the box at the peaks of its input), only those steps are checked:
at most :data:`PARTIAL_SAMPLES` of them (all, or half spread over them and half where
the state moved most) get a CVODES step each, and the run passes when the larger of
the stored and the new differences is within the tolerance; the run's own box is then
stored with that larger difference (``samples`` in the check: the CVODES steps taken).
Otherwise (it leaves every stored region at many steps, or would fail on the stored
numbers) the run is checked on its own samples as before, and a passing region is stored.
What is checked once is therefore the difference at the samples of the run that first
covered a region; what is checked per run is that the run stays in that region at every
sample (a box test on its states and inputs, no CVODES step).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ._rk_check import (
    CHECK_SAMPLES,
    RK_CHECK_TOLERANCE,
    errors_at,
    run_states,
    state_scales,
    step_errors,
)
from ._steppers import Stepper

__all__ = [
    "MAX_KEYS",
    "MAX_REGIONS",
    "PARTIAL_FRACTION",
    "PARTIAL_SAMPLES",
    "StepCheck",
    "checked_step_error",
    "clear_check_cache",
]

PARTIAL_SAMPLES = 8
"""CVODES steps of a partial check (a run that leaves a stored region at few steps)."""

PARTIAL_FRACTION = 0.1
"""A run may leave a stored region at up to this fraction of its steps for a partial check."""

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
    samples : int
        CVODES steps taken for this run (0 when reused; :data:`PARTIAL_SAMPLES` for a
        partial check; :data:`~nimc_toolbox.plants.CHECK_SAMPLES` for a full one).
    """

    error: float
    reused: bool
    samples: int = 0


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

    def outside(self, S: np.ndarray, U: np.ndarray, moves: np.ndarray) -> np.ndarray:
        """Per step S[k] -> S[k + 1] under U[k]: whether it leaves this region."""
        s_out = np.any((S < self.s_low) | (S > self.s_high), axis=1)
        u_out = np.any((U < self.u_low) | (U > self.u_high), axis=1)
        return s_out[:-1] | s_out[1:] | u_out | np.any(moves > self.move, axis=1)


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
    moves = np.abs(np.diff(S, axis=0))
    move = np.max(moves, axis=0)
    for region in regions:
        if region.holds(S, U, move):
            error = float(np.max(region.abs_error / scale))
            if error <= RK_CHECK_TOLERANCE:
                return StepCheck(error, True)
    abs_error, samples = _partial(stepper, U, S, moves, scale, regions)
    if abs_error is None:
        abs_error, samples = step_errors(stepper, U, S), CHECK_SAMPLES
    if abs_error is None:
        return StepCheck(float("inf"), False, samples)
    error = float(np.max(abs_error / scale))
    if not np.isfinite(error):
        return StepCheck(float("inf"), False, samples)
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
    return StepCheck(error, False, samples)


def _partial(
    stepper: Stepper,
    U: np.ndarray,
    S: np.ndarray,
    moves: np.ndarray,
    scale: np.ndarray,
    regions: list[_Region],
) -> tuple[np.ndarray | None, int]:
    """(stored-or-new largest differences, CVODES steps) of a partial check, or (None, 0).

    The region the run leaves at the fewest steps; only those steps are measured. None
    where no region is left at few enough steps, CVODES fails, or the result would
    fail the tolerance (the full check then decides).
    """
    best, out = None, None
    for region in regions:
        mask = region.outside(S, U, moves)
        if out is None or mask.sum() < out.sum():
            best, out = region, mask
    if best is None or out is None or not 0 < out.sum() <= PARTIAL_FRACTION * U.shape[0]:
        return None, 0
    ks = np.flatnonzero(out)
    if ks.size > PARTIAL_SAMPLES:
        half = PARTIAL_SAMPLES // 2
        spread = ks[np.linspace(0, ks.size - 1, half).round().astype(int)]
        with np.errstate(invalid="ignore"):
            fastest = ks[np.argsort(np.max(moves[ks] / scale, axis=1))[-half:]]
        ks = np.unique(np.concatenate([spread, fastest]))
    new = errors_at(stepper, U, S, ks, PARTIAL_SAMPLES)
    if new is None:
        return None, 0
    combined = np.maximum(best.abs_error, new)
    if not float(np.max(combined / scale)) <= RK_CHECK_TOLERANCE:
        return None, 0
    return combined, PARTIAL_SAMPLES
