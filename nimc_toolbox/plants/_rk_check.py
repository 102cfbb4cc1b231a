"""How far a run's RK4 steps are from CVODES: the check behind ``integrator="rk_checked"``.

CasADi writes no C for CVODES, so a run on it cannot be compiled; RK4 under the same
zero-order hold compiles (straight-line SX) but its accuracy depends on the plant and
on dt. :func:`rk_step_error` measures it on the run itself: on the plant states the
run advanced (a compiled run returns them; otherwise the RK4 stepper replays the run's
inputs from its initial state, one ``mapaccum`` call of the same step function), and
at :data:`CHECK_SAMPLES` of the visited samples (evenly spread, and
those where the state moved most) one CVODES step (abstol = reltol = 1e-12, the
``"cvodes"`` integrator's own setting) from the same state under the same input is
compared with the RK4 step. The error of each state is relative to the range that
state covered over the run (its own scale, whatever the plant's units).

:func:`~nimc_toolbox.simulate` takes :data:`RK_SUBSTEPS` [0] RK4 steps per sample
first and reruns with the next count while the error is above
:data:`RK_CHECK_TOLERANCE`; past the last count it runs on CVODES. It takes the CVODES
steps once per region (:func:`~nimc_toolbox.plants.checked_step_error`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..exceptions import IntegrationError
from ._steppers import Stepper, ZOHStepper

__all__ = [
    "CHECK_SAMPLES",
    "CVODES_NOISE",
    "RK_CHECK_TOLERANCE",
    "RK_SUBSTEPS",
    "errors_at",
    "rk_step_error",
]

RK_CHECK_TOLERANCE = 1e-9
"""Largest one-step difference between RK4 and CVODES accepted, per state, as a fraction
of the range the state covers in the run. Over 2,000 samples the errors add at most to
2e-6 of the range; the MSEs and step metrics of ``compare`` then agree with a CVODES run
to 3-4 significant digits (benchmarks/README.md)."""

RK_SUBSTEPS = (4, 16, 64, 256)
"""RK4 steps per sample tried in turn (the error falls 250-1000x from one to the next on
a stiff first-order plant, tests/simulation/test_rk_checked.py)."""

CVODES_NOISE = 1e-10
"""Differences below ``CVODES_NOISE (1 + |s|)`` per step are not counted: 100 times the
reference's own tolerances (abstol = reltol = 1e-12), which a CVODES step restarted at
every sample does not always meet; on a run whose states barely move, RK4 with 4 and
with 16 substeps differed from CVODES by the same 1e-9 of the range."""

CHECK_SAMPLES = 32
"""Samples of a run at which RK4 is compared with CVODES (half spread evenly, half where
the state moved most)."""


_MAPS: dict[tuple[int, int], tuple[ca.Function, ca.Function]] = {}


def _cvodes_map(stepper: Stepper, n: int = CHECK_SAMPLES) -> ca.Function:
    """CVODES's step for ``stepper``'s plant and dt, mapped over ``n`` samples."""
    step = ZOHStepper(stepper.plant, stepper.dt, "cvodes").step_function  # built once
    hit = _MAPS.get((id(step), n))
    if hit is None or hit[0] is not step:
        if len(_MAPS) >= 64:
            _MAPS.pop(next(iter(_MAPS)))
        hit = _MAPS[id(step), n] = (step, step.map(n))  # step kept: its id stays
    return hit[1]


def rk_step_error(
    stepper: Stepper, U: np.ndarray, x0: np.ndarray, *, states: np.ndarray | None = None
) -> float:
    """Largest relative one-step difference between ``stepper`` and CVODES on a run.

    Parameters
    ----------
    stepper : Stepper
        The RK4 stepper the run used (``"rk"`` or ``"rk_checked"``).
    U : numpy.ndarray of shape (n_samples, n_inputs)
        The run's inputs u_1 ... u_N.
    x0 : numpy.ndarray of shape (n_states,)
        The run's initial physical state.
    states : numpy.ndarray of shape (n_samples + 1, n_internal), optional
        The states ``stepper.step_function`` advanced in the run, s_0 ... s_N (the
        compiled loop returns them). Default: the RK4 stepper replays ``U`` from
        ``x0`` to find them.

    Returns
    -------
    float
        max over the checked samples and the states of (|s_rk - s_cvodes| - noise) /
        range, with noise = :data:`CVODES_NOISE` (1 + |s_cvodes|) and range the
        state's peak-to-peak over the run (where a state does not move: its largest
        magnitude, else 1); 0 where every difference is below the noise or for a run
        without samples.
    """
    U = np.asarray(U, dtype=float)
    if U.shape[0] == 0:
        return 0.0
    S = run_states(stepper, U, x0) if states is None else np.asarray(states, dtype=float)
    if S is None:
        return float("inf")
    err = step_errors(stepper, U, S)
    if err is None:
        return float("inf")
    worst = float(np.max(err / state_scales(S)))
    return worst if np.isfinite(worst) else float("inf")


def run_states(stepper: Stepper, U: np.ndarray, x0: np.ndarray) -> np.ndarray | None:
    """The internal states s_0 ... s_N of ``stepper`` replaying ``U`` from ``x0`` (None: failed)."""
    try:
        _, X = stepper.run(U, x0)
    except IntegrationError:  # the replay left the finite numbers: nothing to trust
        return None
    return stepper.internal_from_physical(X)  # the states the step functions advance


def state_scales(S: np.ndarray) -> np.ndarray:
    """Each state's range over a run (peak-to-peak; flat: its largest magnitude, else 1)."""
    scale = np.ptp(S, axis=0)
    flat = scale <= 0.0
    scale[flat] = np.max(np.abs(S[:, flat]), axis=0) if flat.any() else 0.0
    scale[scale <= 0.0] = 1.0
    return scale


def step_errors(stepper: Stepper, U: np.ndarray, S: np.ndarray) -> np.ndarray | None:
    """Per state, the largest absolute RK4-vs-CVODES difference above the noise.

    Measured at :data:`CHECK_SAMPLES` steps S[k] -> S[k + 1] of the run (half spread
    evenly, half where the state moved most relative to its range).

    Returns
    -------
    numpy.ndarray of shape (n_internal,) or None
        None where CVODES failed where RK4 went (the run is not trustworthy).
    """
    N = U.shape[0]
    scale = state_scales(S)
    move = np.abs(np.diff(S, axis=0))
    half = CHECK_SAMPLES // 2
    spread = np.linspace(0, N - 1, min(N, half)).round().astype(int)
    with np.errstate(invalid="ignore"):
        fastest = np.argsort(np.max(move / scale, axis=1))[-half:]
    ks = np.unique(np.concatenate([spread, fastest]))  # 0-based: the step S[k] -> S[k + 1]
    return errors_at(stepper, U, S, ks, CHECK_SAMPLES)


def errors_at(
    stepper: Stepper, U: np.ndarray, S: np.ndarray, ks: np.ndarray, n: int
) -> np.ndarray | None:
    """Per state, the largest RK4-vs-CVODES difference above the noise at steps ``ks``.

    ``ks`` (0-based steps S[k] -> S[k + 1], at most ``n`` of them) is taken ``n`` times
    round (repeats) so one mapped CVODES function of ``n`` samples serves every run.

    Returns
    -------
    numpy.ndarray of shape (n_internal,) or None
        None where CVODES failed where RK4 went.
    """
    ks = np.resize(np.asarray(ks, dtype=int), n)  # a fixed count: one mapped function
    try:
        p = np.tile(np.asarray(stepper.plant.p, dtype=float).reshape(-1, 1), (1, ks.size))
        ref = np.asarray(_cvodes_map(stepper, n)(S[ks].T, U[ks].T, p)).T
    except RuntimeError:  # CVODES failed where RK4 went: the run is not trustworthy
        return None
    # below CVODES's own accuracy the difference says nothing about RK4
    floor = CVODES_NOISE * (1.0 + np.abs(ref))
    err = np.maximum(np.abs(S[ks + 1] - ref) - floor, 0.0)
    return np.max(err, axis=0)
