"""Identify the learned inverse of a plant with internal states from closed-loop data.

The recipe of :func:`~nimc_toolbox.design.identify` carried over to u = C(x, y^(r)):

1. a reference of random steps across the operating range, held for 0.5-2 filter
   settling times (the plant's own time scale);
2. the exact inverse on the model's state in the classic structure, once clean and once
   with held random noise on the input (``noise_ratio`` of the clean input's spread);
3. the noisy run replayed open loop for the states x_k; each hold interval k gives the
   features (x_mid, w): x_mid = (x_{k-1} + x_k) / 2, the state in the middle of the
   interval (the NIMC evaluates the inverse at its prediction of it), and w the
   realised mean y^(r) over the interval,
   (L_f^(r-1)h(x_k) - L_f^(r-1)h(x_{k-1})) / dt; the target is u_k;
4. one FBF expansion per input fitted by least squares on (x_mid, w_j) -> u_j.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import check_int, check_positive
from ..controllers import NIMC, ExactInverse, FuzzyInverse, StateFuzzyInverse
from ..exceptions import IdentificationError, InvalidParameterError
from ..filters import FilterSpec, transfer_functions
from ..fuzzy import FBFRegressor
from ..plants import StateSpacePlant, make_stepper
from ..simulation import SimResult, simulate
from ._identification import NoisyInput

__all__ = ["StateIdentificationResult", "identify_state"]


@dataclass(frozen=True, eq=False)
class StateIdentificationResult:
    """What :func:`identify_state` learned and from which data.

    Attributes
    ----------
    inverse : StateFuzzyInverse
    features : numpy.ndarray of shape (N, q, n + 1)
        (x_mid, w_j) per interval and input.
    inputs : numpy.ndarray of shape (N, q)
    fit_rms : list of float
        Per input, the RMS of the fit residual.
    relative_rms : list of float
        ``fit_rms`` over the RMS of the input.
    run : SimResult
        The noisy closed-loop run.
    """

    inverse: StateFuzzyInverse
    features: np.ndarray
    inputs: np.ndarray
    fit_rms: list[float]
    relative_rms: list[float]
    run: SimResult


def _settling_time(filter: FilterSpec, q: int) -> float:
    """4 / (smallest |Re p|) of the filter's poles: an envelope estimate of its ts."""
    slow = min(float(np.abs(np.real(tf.poles())).min()) for tf in transfer_functions(filter, q))
    return 4.0 / slow


def identify_state(
    plant: StateSpacePlant,
    filter: FilterSpec,
    *,
    dt: float,
    n_samples: int = 2000,
    n_mf: int = 5,
    sigma: float | None = None,
    margin: float = 0.1,
    noise_ratio: float = 0.5,
    noise_hold: int = 1,
    random_state: int = 0,
    integrator: str = "cvodes",
) -> StateIdentificationResult:
    """Fit a :class:`~nimc_toolbox.controllers.StateFuzzyInverse` of ``plant`` (module docstring).

    Parameters
    ----------
    plant : StateSpacePlant
        The identification model; its exact inverse must be admissible (minimum phase).
    filter : control.TransferFunction or sequence of them
        The reference filter of the loop the data come from (order = relative degree).
    dt : float
        Sampling period, in the plant's time unit.
    n_samples : int, default 2000
    n_mf : int, default 5
        Gaussian terms per feature.
    sigma : float, optional
        Width of the Gaussians (normalised units); default the centre spacing.
    margin : float, default 0.1
    noise_ratio : float, default 0.5
    noise_hold : int, default 1
    random_state : int, default 0
    integrator : str, default "cvodes"

    Returns
    -------
    StateIdentificationResult

    Raises
    ------
    NonMinimumPhaseError
        If the plant's zero dynamics are unstable (no data can come from its exact inverse).
    InvalidParameterError
        For a plant that is not a state-space one, or bad settings.
    IdentificationError
        If the exact NIMC's excitation run diverged (the message suggests a slower
        filter: the input could not follow its steps).
    """
    if not isinstance(plant, StateSpacePlant):
        raise InvalidParameterError(
            f"plant must be a StateSpacePlant (use identify for input-output plants), got "
            f"{type(plant).__name__}"
        )
    dt = check_positive(dt, "dt")
    N = check_int(n_samples, "n_samples", minimum=10)
    q, r = plant.n_outputs, plant.order
    rng = np.random.default_rng(random_state)
    ts = _settling_time(filter, q)
    lo, hi = np.array(plant.operating_range, dtype=float).T
    ref = np.empty((N + 1, q))
    ref[0] = 0.5 * (lo + hi)
    k = 1
    while k <= N:
        hold = max(1, round(rng.uniform(0.5, 2.0) * ts / dt))
        ref[k : k + hold] = lo + (hi - lo) * rng.uniform(0.0, 1.0, q)
        k += hold
    x0 = plant.rest_state(ref[0])

    def run(noise: np.ndarray) -> SimResult:
        inner = NIMC(filter, ExactInverse(plant), structure="classic", model=plant)
        return simulate(plant, NoisyInput(inner, noise), ref, dt, N * dt, integrator, x0=x0)

    clean = run(np.zeros((N, q)))
    unit = plant.time_unit or "s"
    slower = (
        f"the exact NIMC could not follow the excitation's steps with a filter settling in "
        f"{ts:.3g} {unit}: a slower filter (or a narrower operating_range) asks less of the "
        "input"
    )
    if clean.diverged:
        raise IdentificationError(
            f"the identification run diverged at t = {clean.t_diverged:.3g} {unit} "
            f"({clean.cause}); {slower}"
        )
    spread = clean.u[1:].std(axis=0)
    levels = np.random.default_rng(random_state + 1).standard_normal((-(-N // noise_hold), q))
    noise = np.repeat(levels, noise_hold, axis=0)[:N] * noise_ratio * spread
    noisy = run(noise)
    if noisy.diverged:
        raise IdentificationError(
            f"the noisy identification run diverged at t = {noisy.t_diverged:.3g} {unit} "
            f"({noisy.cause}); {slower}"
        )
    U = noisy.u[1 : N + 1]
    _, X = make_stepper(plant, dt, integrator).run(U, x0)
    x_mid = 0.5 * (X[:-1] + X[1:])  # the mean state over the hold interval
    lie = plant.inverse()
    top = np.array([lie.derivatives(x)[:, r - 1] for x in X])  # (N + 1, q)
    w = (top[1:] - top[:-1]) / dt
    features = np.concatenate([np.repeat(x_mid[:, None, :], q, axis=1), w[:, :, None]], axis=2)
    fuzzy = FuzzyInverse(
        [FBFRegressor(n_mf=n_mf, sigma=sigma, margin=margin) for _ in range(q)],
        q,
        plant.n_states,
        input_range=plant.input_range,
    )
    fit, rel = [], []
    for j, model in enumerate(fuzzy.models):
        model.fit(fuzzy.features(features, j), U[:, j])
        fit.append(float(model.fit_residual_rms_))
        rel.append(float(model.fit_residual_rms_ / np.sqrt(np.mean(U[:, j] ** 2))))
    return StateIdentificationResult(StateFuzzyInverse(fuzzy, plant), features, U, fit, rel, noisy)
