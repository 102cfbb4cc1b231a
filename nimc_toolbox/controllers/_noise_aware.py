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
  the inner loop, ω = m λ (m = ``ADAPTIVE_ESTIMATOR_MULTIPLE`` for every NIMC; the
  previous release gave an adaptive NIMC with a wide dead zone
  ``FIXED_ESTIMATOR_MULTIPLE``). m = 2 destabilised the
  adaptive loop even without noise (MSE 0.6), and, at the λ the noise rule sets, an
  accurate fixed inverse too (y'' = u / 2 at λΔt 0.125 left its region; 4 tracked);
* **feedback**: ``feedback="estimate"``, d = ŷ - v with the estimator's ŷ (the
  feedback path F E instead of F, whose top derivative passes white noise to u);
* **inner bandwidth** (fixed inverse): lowered at ``reset`` by
  :func:`~nimc_toolbox.controllers._noise_bandwidth.noise_limited_bandwidth` until
  the noise's rms change of the command per sample is at most ``COMMAND_NOISE_RATIO``
  of s ω^n, never below ``INNER_FLOOR`` filter speeds (the trade-off: a fixed model
  13x off Table 4.2's inertia tracks 14x worse, 1.7e-3, for chatter 0.61 against 0.75
  at 1e-3 rad; si_small, a light resonance near the filter's speed, broke below 4
  filter speeds; docs/sensors.md), then, for an inverse that knows its range of y^(n),
  by :func:`~nimc_toolbox.controllers._noise_range.range_limited_bandwidth` until the
  command's noise rms is a tenth of that range's half-width (down to 1 filter speed: a
  fuzzy NIMC on a noisy ms valve left its region at the floor). Not for an adaptive
  NIMC with a narrow dead zone (below) nor when ``inner_bandwidth`` is given;
* **inner bandwidth** (adaptive, order n >= 2; the noise rule is not applied: at 4
  filter speeds it broke si_small's adaptive run under a quantiser, 1.8e-5 -> 13):
  λΔt at most ``NOISY_INNER_BANDWIDTH`` · (2/n)², a third of the noise-free cap. A
  fixed inverse kept λ before the noise rule: on Table 4.2 its
  model error needs the inner loop (λΔt 0.1 made the fixed NIMC's MSE 26x worse),
  while the adaptive one learns the error away (MSE 1.1e-5 at 0.1; at 0.15 the input
  peak at 1e-3 rad was 5.5 against 3.1). Order 1 keeps the noise-free rule: on the
  tank of ``benchmarks/noise_goals.py`` the cap made the adaptive run's MSE 4x worse
  (5.9e-5 against 1.4e-5 under 1 % noise);
* **learning pairs** (adaptive only): a Savitzky–Golay window e samples wider on each
  side (``learning_smoothing``), e from :func:`pair_smoothing_rule` when the run's Δt
  and filter are known (at ``reset``): at least ``PAIR_SMOOTHING``, wider until the
  noise of the pair's highest derivative, σ ||W_n||, is at most ``PAIR_NOISE_RATIO``
  of the derivative's own scale s ω^n (s the output scale, ω the filter's fastest
  pole), and never wider than ``PAIR_WIDTH_LIMIT`` / (ω Δt). A fixed number of
  samples is no scale of the plant: on a ms-scale micro-stage (Δt 0.1 ms, ts 10 ms,
  noise 1 % of the span) e = 5 left that noise at 17 % of the second derivative,
  RLS learnt it (errors in the variables) and the run grew (MSE 3.3e-7 against the
  fixed loop's 1.2e-8); e = 10 (4 %) learnt without harm (4.8e-8). On Table 4.2's
  pendulum the rule keeps e = 5 at 1e-4 and 1e-3 rad;
* **a wide dead zone** (``DEAD_ZONE_SIGMAS`` σ / s above ``WIDE_DEAD_ZONE``, order
  n >= 2): learning then acts only on transients, the slower inner loop and estimator
  would trade the inner loop's correction for learning that seldom happens, so the
  adaptive NIMC runs the fixed NIMC's whole loop: the noise rule's λ, the estimator at
  ``ADAPTIVE_ESTIMATOR_MULTIPLE`` λ and the command smoother; with the inverse
  unchanged it *is* the fixed loop, sample by sample. Before, it kept the noise-free λ
  and ω = 2λ without a smoother, which the fixed NIMC had left: measured at 1 % white
  noise, si_small's adaptive run was 1.51e-4 / u peak 1.90 / chatter 0.69 against the
  fixed one's 8.5e-5 / 0.71 / 0.27 (now equal to it), the stage's 1.3e-4 / 1.25 / 0.75
  (now 2.9e-4 / 0.39 / 0.42, the fixed one's). Table 4.2/4.3 (dead zone 0.06-0.6 %)
  keep the slower loop;
* **command smoother** (adaptive, order n >= 2, the ``Adaptation`` this function
  supervises): ``smooth_command`` as for a fixed NIMC, ω_c from the flip rule on the
  adaptive loop's own λ and estimator. Measured at 1e-3 rad (``benchmarks/noise_goals.py``):
  Table 4.2's adaptive chatter 0.57 -> 0.21 (MSE 2.7e-5 -> 6.6e-5, the fixed NIMC's
  1.8e-3), Table 4.3's 0.52 -> 0.15 (MSE 6.4e-4 -> 1.0e-2, the fixed one's 6.4e-2);
  with ω_c = 4λ instead of the rule's 5λ Table 4.3 reached 6.6e-2. Order 1 has none:
  on the tank it made the adaptive run worse than the fixed loop (1.4e-5 -> 3.9e-5,
  fixed 2.5e-5);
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
from ._learning import LearningPairs
from ._protocols import AdaptationLaw, operating_span
from ._supervisor import SupervisedStrategy, Supervision

__all__ = [
    "ADAPTIVE_ESTIMATOR_MULTIPLE",
    "DEAD_ZONE_SIGMAS",
    "FIXED_ESTIMATOR_MULTIPLE",
    "NOISY_INNER_BANDWIDTH",
    "PAIR_NOISE_RATIO",
    "PAIR_SMOOTHING",
    "PAIR_WIDTH_LIMIT",
    "WIDE_DEAD_ZONE",
    "NoiseDefaults",
    "check_noise_sd",
    "noise_defaults",
    "pair_smoothing_rule",
]

FIXED_ESTIMATOR_MULTIPLE = 2.0
"""ω / λ of the Kalman differentiator the previous release gave an adaptive NIMC with a
wide dead zone (``estimator=KalmanDifferentiator(n, inner_multiple=2)``,
``smooth_command=False`` and ``inner_bandwidth`` the noise-free rule's λΔt select that
loop again; now unused by :func:`noise_defaults`)."""

ADAPTIVE_ESTIMATOR_MULTIPLE = 4.0
"""ω / λ of the Kalman differentiator an adaptive NIMC gets under ``noise_sd``."""

NOISY_INNER_BANDWIDTH = 0.1
"""Largest λΔt of an adaptive NIMC's inner loop under ``noise_sd`` (order 2; (2/n)² of it
for order n > 2; order 1 keeps the noise-free rule)."""

PAIR_SMOOTHING = 5
"""``learning_smoothing`` an adaptive NIMC gets under ``noise_sd``."""

DEAD_ZONE_SIGMAS = 6.0
"""The dead zone on max_i |d_i| / s_i, in noise standard deviations (σ_i / s_i)."""

WIDE_DEAD_ZONE = 0.01
"""A dead zone (fraction of the output scale) above which an adaptive NIMC of order
n >= 2 keeps the fixed NIMC's inner loop and estimator (module docstring; measured
between 0.6 % on Table 4.2 at 1e-3 rad, where the slower loop helps, and 1.7 % on the
micro-stage's 1 % quantiser, where it made the adaptive NIMC 5.6x worse than the fixed
one; 6 % under its 1 % white noise: 4x)."""

PAIR_NOISE_RATIO = 0.05
"""Largest σ ||W_n|| / (s ω^n) of a learning pair's highest derivative (module docstring)."""

PAIR_WIDTH_LIMIT = 0.5
"""Largest e ω Δt of the learning pairs' extra width (module docstring; the
micro-stage's run left its region at 1.9)."""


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
    pair_noise : float or None
        max_i σ_i / s_i for :func:`pair_smoothing_rule` at ``reset`` (None: the
        ``learning_smoothing`` above is final).
    relative_sd : numpy.ndarray of shape (q,) or None
        σ_i / s_i for the inner loop's noise rule at ``reset``
        (:func:`~nimc_toolbox.controllers._noise_bandwidth.noise_limited_bandwidth`);
        None: no rule (no noise, or an adaptive NIMC that keeps its own loop).
    smooth : bool
        The command smoother is on by default for the adaptive NIMC (a fixed one has it
        by ``check_smooth``'s default).
    """

    noise_sd: np.ndarray
    estimator: StateEstimator | None
    adaptation: Adaptation | AdaptationLaw | None
    learning_smoothing: int
    inner_cap: float | None
    pair_noise: float | None = None
    relative_sd: np.ndarray | None = None
    smooth: bool = False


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
    estimate: bool = True,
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
    estimate : bool, default True
        Whether the loop can use an estimator (the robust formulation of the modified
        structure); False (the classic structure, whose features are the internal
        model's, noise-free): no Kalman differentiator is added.

    Returns
    -------
    NoiseDefaults
    """
    sd = check_noise_sd(noise_sd, q)
    given_pairs = 0 if learning_smoothing is None else learning_smoothing
    if not np.any(sd > 0):
        return NoiseDefaults(sd, estimator, adaptation, given_pairs, None)
    adaptive = adaptation is not None
    settings = adaptation if isinstance(adaptation, Adaptation) else Adaptation()
    per_output = sd / output_scale(settings, operating_span(inverse), q)
    relative = float(np.max(per_output))
    zone = settings.dead_zone if settings.dead_zone is not None else DEAD_ZONE_SIGMAS * relative
    # order 1 has no slower loop to give up; its ω = 4λ was the better one (the tank)
    wide = isinstance(adaptation, Adaptation) and zone > WIDE_DEAD_ZONE and order >= 2
    if estimator is None and estimate:
        # a fixed NIMC's λ is lowered by the noise rule at reset: at λΔt 0.125 an estimator
        # at 2 λ destabilised an accurate inverse's loop (y'' = u / 2), at 4 λ it tracked
        m = ADAPTIVE_ESTIMATOR_MULTIPLE
        estimator = KalmanDifferentiator(order, inner_multiple=m)
    if not adaptive:
        return NoiseDefaults(sd, estimator, None, given_pairs, None, None, per_output)
    pairs = PAIR_SMOOTHING if learning_smoothing is None else learning_smoothing
    # order 1 keeps its rule: measured on the tank, the cap made the run 4x worse
    cap = NOISY_INNER_BANDWIDTH * (2.0 / order) ** 2 if order >= 2 and not wide else None
    # a wide dead zone: the fixed NIMC's whole loop (the noise rule's λ, the estimator
    # at 4 λ and the smoother), which the adaptive one is while it does not learn
    relative_sd = per_output if wide else None
    # the command smoother for the law noise_sd builds, order >= 2 (the tank, order 1:
    # 1.4e-5 -> 3.9e-5 with it, worse than the fixed loop's 2.5e-5)
    smooth = isinstance(adaptation, Adaptation) and order >= 2
    law = adaptation  # a law the caller built (e.g. a SupervisedStrategy) is kept as it is
    if isinstance(adaptation, Adaptation):
        supervision = Supervision(noise_sd=tuple(sd.tolist()))
        law = SupervisedStrategy(_with_dead_zone(adaptation, sd, inverse, q), supervision)
    rule = relative if learning_smoothing is None else None
    return NoiseDefaults(sd, estimator, law, pairs, cap, rule, relative_sd, smooth)


def pair_smoothing_rule(
    order: int, dt: float, relative_sd: float, filter_speed: float, *, floor: int = PAIR_SMOOTHING
) -> int:
    """The learning pairs' extra width e for a sensor of noise ``relative_sd`` (docstring).

    Parameters
    ----------
    order : int
        Plant order n.
    dt : float
        Sampling period.
    relative_sd : float
        σ / s, the noise over the output scale.
    filter_speed : float
        ω, the magnitude of the reference filter's fastest pole (1 / time unit).
    floor : int, default ``PAIR_SMOOTHING``
        Smallest e returned.

    Returns
    -------
    int
        The smallest e >= ``floor`` with σ ||W_n|| <= ``PAIR_NOISE_RATIO`` s ω^n, at most
        max(``floor``, floor(``PAIR_WIDTH_LIMIT`` / (ω Δt))).
    """
    widest = max(floor, int(PAIR_WIDTH_LIMIT / (filter_speed * dt)))
    target = PAIR_NOISE_RATIO * filter_speed**order
    y0 = np.zeros(1)
    for e in range(floor, widest + 1):
        W = LearningPairs(order, "robust", dt, y0, e).weights
        if relative_sd * float(np.linalg.norm(W[order])) <= target:
            return e
    return widest


def _with_dead_zone(settings: Adaptation, sd: np.ndarray, inverse: object, q: int) -> Adaptation:
    if settings.dead_zone is not None:
        return settings
    scale = output_scale(settings, operating_span(inverse), q)
    zone = DEAD_ZONE_SIGMAS * float(np.max(sd / scale))
    return dataclasses.replace(settings, dead_zone=zone)
