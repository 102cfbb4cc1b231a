"""A NIMC for a noisy sensor: the defaults ``NIMC(..., noise_sd=σ)`` sets together.

The robust formulation differentiates the measured output, and the inner loop feeds
the estimate back with gains λ^(n-i) (:mod:`~nimc_toolbox.controllers._features`): the
input's noise grows with the estimator's bandwidth and with λ. An adaptive NIMC adds
a second path: its RLS learns from pairs whose features and inputs carry the same
noise (the input was computed from it), so noise is learnt as if it were the plant,
the inverse's gain rises, the loop's noise gain with it, and the run blows up
(measured on Table 4.2's pendulum at 1e-3 rad: MSE 150 with the literal strategy,
9-14 with the supervisor alone; ``benchmarks/noise_goals.py``).

Given the noise level σ (per output, in output units; for a quantiser of step Δ,
Δ/sqrt(12)), :func:`noise_defaults` fills what the caller left open:

* **estimator**: a :class:`~nimc_toolbox.estimation.KalmanDifferentiator` that follows
  the inner loop, ω = m λ (m = ``FIXED_ESTIMATOR_MULTIPLE`` for a fixed inverse,
  ``ADAPTIVE_ESTIMATOR_MULTIPLE`` for an adaptive one, whose learnt, larger gain needs
  the wider margin: m = 2 destabilised the adaptive loop even without noise, MSE 0.6);
* **inner bandwidth** (adaptive, order n >= 2): λΔt at most ``NOISY_INNER_BANDWIDTH``
  · (2/n)², a third of the noise-free cap. A fixed inverse keeps λ: on Table 4.2 its
  model error needs the inner loop (λΔt 0.1 made the fixed NIMC's MSE 26x worse),
  while the adaptive one learns the error away (MSE 1.1e-5 at 0.1; at 0.15 the input
  peak at 1e-3 rad was 5.5 against 3.1). Order 1 keeps the noise-free rule: on the
  tank of ``benchmarks/noise_goals.py`` the cap made the adaptive run's MSE 4x worse
  (5.9e-5 against 1.4e-5 under 1 % noise);
* **learning pairs** (adaptive only): a Savitzky–Golay window ``PAIR_SMOOTHING``
  samples wider on each side (``learning_smoothing``);
* **adaptation**: an :class:`~nimc_toolbox.controllers.Adaptation` becomes a
  :class:`~nimc_toolbox.controllers.SupervisedStrategy` (the supervisor of issue 25)
  with a dead zone of ``DEAD_ZONE_SIGMAS`` σ over the output scale, unless the
  settings give one, and the supervisor's dead zone on the prediction error
  (``Supervision(noise_sd=σ)``); a law the caller built (an ``AdaptationLaw``, a
  ``SupervisedStrategy``) is kept as it is.

Without ``noise_sd`` nothing changes (every noise-free default, and every number of
``nimc reproduce``, stays as it was).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..estimation import KalmanDifferentiator, StateEstimator
from ..exceptions import InvalidParameterError
from ._adaptation import Adaptation, output_scale
from ._protocols import AdaptationLaw, operating_span
from ._supervisor import SupervisedStrategy, Supervision

__all__ = [
    "ADAPTIVE_ESTIMATOR_MULTIPLE",
    "DEAD_ZONE_SIGMAS",
    "FIXED_ESTIMATOR_MULTIPLE",
    "NOISY_INNER_BANDWIDTH",
    "PAIR_SMOOTHING",
    "NoiseDefaults",
    "check_noise_sd",
    "noise_defaults",
]

FIXED_ESTIMATOR_MULTIPLE = 2.0
"""ω / λ of the Kalman differentiator a fixed NIMC gets under ``noise_sd``."""

ADAPTIVE_ESTIMATOR_MULTIPLE = 4.0
"""ω / λ of the Kalman differentiator an adaptive NIMC gets under ``noise_sd``."""

NOISY_INNER_BANDWIDTH = 0.1
"""Largest λΔt of an adaptive NIMC's inner loop under ``noise_sd`` (order 2; (2/n)² of it
for order n > 2; order 1 keeps the noise-free rule)."""

PAIR_SMOOTHING = 5
"""``learning_smoothing`` an adaptive NIMC gets under ``noise_sd``."""

DEAD_ZONE_SIGMAS = 6.0
"""The dead zone on max_i |d_i| / s_i, in noise standard deviations (σ_i / s_i)."""


@dataclass(frozen=True)
class NoiseDefaults:
    """What :func:`noise_defaults` chose.

    Attributes
    ----------
    noise_sd : numpy.ndarray of shape (q,)
    estimator : StateEstimator or None
    adaptation : Adaptation, AdaptationLaw or None
    learning_smoothing : int
    inner_cap : float or None
        Upper bound on λΔt (None: the noise-free rule alone).
    """

    noise_sd: np.ndarray
    estimator: StateEstimator | None
    adaptation: Adaptation | AdaptationLaw | None
    learning_smoothing: int
    inner_cap: float | None


def check_noise_sd(noise_sd: float | Sequence[float], q: int) -> np.ndarray:
    """σ per output, shape (q,): finite, >= 0, one value or one per output."""
    try:
        sd = np.asarray(noise_sd, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"noise_sd must be a number or one per output, got {noise_sd!r}"
        ) from None
    if sd.ndim > 1 or (sd.ndim == 1 and sd.size not in (1, q)):
        raise InvalidParameterError(
            f"noise_sd must be one number or {q} (one per output), got shape {sd.shape}"
        )
    if not np.all(np.isfinite(sd)) or np.any(sd < 0):
        raise InvalidParameterError(f"noise_sd must be finite and >= 0, got {noise_sd!r}")
    return np.broadcast_to(sd.reshape(-1), (q,)).copy()


def noise_defaults(
    noise_sd: float | Sequence[float],
    inverse: object,
    order: int,
    q: int,
    *,
    adaptation: Adaptation | AdaptationLaw | None,
    estimator: StateEstimator | None,
    learning_smoothing: int | None,
) -> NoiseDefaults:
    """The settings of a NIMC on a sensor of noise ``noise_sd`` (module docstring).

    Parameters
    ----------
    noise_sd : float or sequence of float
        σ per output (output units), >= 0; all zero: nothing is changed.
    inverse : InverseModel
        The NIMC's inverse (its operating span scales the dead zone).
    order, q : int
        Plant order n and number of outputs.
    adaptation, estimator, learning_smoothing
        What the caller gave (None: not given).

    Returns
    -------
    NoiseDefaults
    """
    sd = check_noise_sd(noise_sd, q)
    given_pairs = 0 if learning_smoothing is None else learning_smoothing
    if not np.any(sd > 0):
        return NoiseDefaults(sd, estimator, adaptation, given_pairs, None)
    adaptive = adaptation is not None
    if estimator is None:
        m = ADAPTIVE_ESTIMATOR_MULTIPLE if adaptive else FIXED_ESTIMATOR_MULTIPLE
        estimator = KalmanDifferentiator(order, inner_multiple=m)
    if not adaptive:
        return NoiseDefaults(sd, estimator, None, given_pairs, None)
    pairs = PAIR_SMOOTHING if learning_smoothing is None else learning_smoothing
    # order 1 keeps its rule: measured on the tank, the cap made the run 4x worse
    cap = NOISY_INNER_BANDWIDTH * (2.0 / order) ** 2 if order >= 2 else None
    law = adaptation  # a law the caller built (e.g. a SupervisedStrategy) is kept as it is
    if isinstance(adaptation, Adaptation):
        supervision = Supervision(noise_sd=tuple(sd.tolist()))
        law = SupervisedStrategy(_with_dead_zone(adaptation, sd, inverse, q), supervision)
    return NoiseDefaults(sd, estimator, law, pairs, cap)


def _with_dead_zone(settings: Adaptation, sd: np.ndarray, inverse: object, q: int) -> Adaptation:
    if settings.dead_zone is not None:
        return settings
    scale = output_scale(settings, operating_span(inverse), q)
    zone = DEAD_ZONE_SIGMAS * float(np.max(sd / scale))
    return dataclasses.replace(settings, dead_zone=zone)
