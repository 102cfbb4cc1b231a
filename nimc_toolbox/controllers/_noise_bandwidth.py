"""The inner loop's bandwidth on a noisy sensor: as fast as the noise lets the input be smooth.

Where the sensor noise reaches the input. Per sample the robust formulation commands

    w_k = v^(n)_k + sum_{i<n} K_i (v^(i)_k - x̂^(i)_{k|k-1}),   K_i = C(n, i) λ^(n-i)

(:mod:`~nimc_toolbox.controllers._features`) and the inverse turns w into u (for a plant
linear in its top derivative, u = J w + ...). Measurement noise n enters twice:

* through the **estimate** x̂ (the estimator's gain times n, amplified by K_i up to λ^n);
* through the **feedback** d = y - v into e = r - a d and the filter F, whose top
  derivative v^(n) has a direct feedthrough of e (gain about ω_F^n).

Measured on Table 4.2's pendulum at 1e-3 rad with the exact inverse and
``noise_sd``'s Kalman differentiator (λΔt = 0.3): the noise's per-sample change of the
command was 6.7 (rad/s²) through the estimate and 0.014 through the feedback, so the
estimate path carries the chatter and the feedback filter is not where to act.

:func:`command_noise_gain` is the ℓ2 norm of Δw per unit of noise, ||Δh||₂ with h the
impulse response from the measurement to w through both paths (the controller alone, the
plant held: an open-loop, linear computation on copies of the estimator and filter).
White noise of standard deviation σ then moves the command by σ ||Δh||₂ (rms) per sample.
:func:`noise_limited_bandwidth` lowers λ from its noise-free value until that is at most
``COMMAND_NOISE_RATIO`` of the command's own scale s ω^n (s the output scale, ω the
filter's fastest pole; the pair rule of :mod:`~nimc_toolbox.controllers._noise_aware`
uses the same scale), never below ``INNER_FLOOR`` times the filter's speed.

The same module holds ``feedback="estimate"`` (:func:`check_feedback`): d = ŷ - v with
the estimator's ŷ, so the feedback path is F E (E the estimator's low-pass) instead of
F, whose top derivative passes white noise straight to the input (on order 1, once λ
is low, as large as the estimate path). F(r - a d) = F(r) - F(a d): this is the
two-degree-of-freedom IMC with a feedback filter E on d (Morari & Zafiriou).

The ratio is a trade-off, measured on Table 4.2 (exact inverse of the 4.1 model, 1e-3
rad, estimator at 2 λ; chatter is ``effort_metrics``'): λΔt 0.3 / 0.1 / 0.08 / 0.05 had
σ ||Δh|| / (s ω²) of 0.76 / 0.022 / 0.011 / 0.0028, chatter 0.75 / 0.45 / 0.34 / 0.09 and
MSE 1.3e-4 / 3.3e-3 / 5.7e-3 / 1.4e-2: a fixed inverse that is 13x off (that pendulum's
m l² against the model's) leans on a fast inner loop, and a noisy sensor does not allow
one. A floor of 4 filter speeds is what keeps every loop of ``benchmarks/noise_goals.py``
tracking (si_small, a light resonance near the filter's speed, broke at 1 and 3);
docs/sensors.md has the measured trade-off.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import numpy as np

from ..estimation import StateEstimator
from ..exceptions import InvalidParameterError
from ..filters import DiscreteFilter
from ._features import FeatureMap

__all__ = [
    "BANDWIDTH_STEP",
    "COMMAND_NOISE_RATIO",
    "FEEDBACKS",
    "INNER_FLOOR",
    "check_feedback",
    "command_noise_gain",
    "command_noise_response",
    "noise_limited_bandwidth",
]

COMMAND_NOISE_RATIO = 0.005
"""Largest σ ||Δh||₂ / (s ω^n): the noise's rms change of the command per sample over the
command's scale (module docstring)."""

INNER_FLOOR = 4.0
"""The smallest λ the noise rule sets, as a multiple of the filter's fastest pole."""

BANDWIDTH_STEP = 0.9
"""Factor by which :func:`noise_limited_bandwidth` lowers λΔt per trial."""

FEEDBACKS = ("measured", "estimate")
"""What the feedback d compares with v: the measured output, or the estimator's."""

_MAX_SAMPLES = 200_000
_CHUNK = 50


def command_noise_response(
    order: int,
    dt: float,
    lam: float,
    estimator: StateEstimator,
    filter: DiscreteFilter,
    a: float = 1.0,
    feedback: str = "measured",
) -> np.ndarray:
    """h: the command w's response to a unit impulse on the measurement, shape (K, q).

    The parameters are :func:`command_noise_gain`'s; K is where a chunk of 50 samples
    adds nothing to ||Δh||² at double precision (at most 200 000).
    """
    n = order
    est = copy.deepcopy(estimator)
    match = getattr(est, "match_bandwidth", None)
    if match is not None:
        match(lam)
    q = filter.n_channels
    est.reset(dt, np.zeros(q))
    filt = copy.deepcopy(filter)
    filt.reset(np.zeros(q))
    features = FeatureMap.robust_from_state(n, dt, lam)
    estimate = feedback == "estimate"
    w = np.zeros(q)
    v = np.zeros(q)
    zero_u = np.zeros(q)
    total = np.zeros(q)
    chunk = np.zeros(q)
    prev = np.zeros(q)
    out = []
    for k in range(_MAX_SAMPLES):
        y = np.ones(q) if k == 0 else np.zeros(q)
        X = np.asarray(est.update(y, zero_u), dtype=float)
        V = filt.step_unchecked(-a * ((X[0] if estimate else y) - v))
        w = features(V, X[:n], w)[:, n]
        v = V[:, 0].copy()
        out.append(w)
        chunk += (w - prev) ** 2
        prev = w
        if (k + 1) % _CHUNK == 0:  # stop once a chunk adds nothing at double precision
            total += chunk
            if np.all(chunk <= 1e-16 * total):
                break
            chunk[:] = 0.0
    return np.array(out)


def command_noise_gain(
    order: int,
    dt: float,
    lam: float,
    estimator: StateEstimator,
    filter: DiscreteFilter,
    a: float = 1.0,
    feedback: str = "measured",
) -> np.ndarray:
    """||Δh||₂ per output: the command's per-sample change per unit of measurement noise.

    Parameters
    ----------
    order : int
        Plant order n.
    dt : float
        Sampling period.
    lam : float
        Inner bandwidth λ (1 / time unit).
    estimator : StateEstimator
        The NIMC's estimator (a linear one: finite differences, Savitzky–Golay, Kalman
        differentiator); a copy is told λ (``match_bandwidth``) and reset at zero.
    filter : DiscreteFilter
        The discretised reference filter (a copy is run from rest).
    a : float, default 1.0
        The feedback gain of e = r - a d.
    feedback : {"measured", "estimate"}, default "measured"
        d = y - v or d = ŷ - v (``NIMC(feedback=)``).

    Returns
    -------
    numpy.ndarray of shape (q,)
        sqrt(sum_k (h_k - h_{k-1})²), h the response of w to a unit impulse on y (h_{-1} = 0;
        :func:`command_noise_response`).
    """
    h = command_noise_response(order, dt, lam, estimator, filter, a, feedback)
    return np.sqrt(np.sum(np.diff(h, axis=0, prepend=0.0) ** 2, axis=0))


def noise_limited_bandwidth(
    bandwidth: float,
    dt: float,
    order: int,
    filter_speed: float,
    relative_sd: np.ndarray,
    gain: Callable[[float], np.ndarray],
    ratio: float = COMMAND_NOISE_RATIO,
    floor: float = INNER_FLOOR,
) -> float:
    """λΔt lowered from ``bandwidth`` until the noise's share of the command is ``ratio``.

    Parameters
    ----------
    bandwidth : float
        The noise-free λΔt (the upper bound).
    dt : float
        Sampling period.
    order : int
        Plant order n.
    filter_speed : float
        ω, the reference filter's fastest pole (1 / time unit); λ never goes below it.
    relative_sd : numpy.ndarray of shape (q,)
        σ_j / s_j, the noise over each output's scale.
    gain : callable
        λ (1 / time unit) -> :func:`command_noise_gain` of the NIMC at that λ, shape (q,).
    ratio : float, default ``COMMAND_NOISE_RATIO``
    floor : float, default ``INNER_FLOOR``
        λ never goes below ``floor`` ω.

    Returns
    -------
    float
        The largest λΔt = ``bandwidth`` · ``BANDWIDTH_STEP``^j (j = 0, 1, ...) with
        max_j (σ_j / s_j) ||Δh_j|| <= ``ratio`` ω^n, or min(``bandwidth``, ``floor`` ω Δt)
        if none above it is.
    """
    lowest = min(bandwidth, floor * filter_speed * dt)
    limit = ratio * filter_speed**order
    bw = bandwidth
    while bw > lowest and float(np.max(relative_sd * gain(bw / dt))) > limit:
        bw *= BANDWIDTH_STEP
    return max(bw, lowest)


def check_feedback(
    feedback: str | None, estimator: StateEstimator | None, noise_sd: np.ndarray | None
) -> str:
    """``NIMC(feedback=)``, checked; None: the default.

    The default is "estimate" under a positive ``noise_sd`` with an estimator, else
    "measured"; "estimate" needs an estimator.

    Raises
    ------
    InvalidParameterError
        Not one of ``FEEDBACKS``, or "estimate" without an estimator.
    """
    if feedback is None:
        noisy = noise_sd is not None and bool(np.any(np.asarray(noise_sd) > 0))
        return "estimate" if noisy and estimator is not None else "measured"
    if feedback not in FEEDBACKS:
        raise InvalidParameterError(f"feedback must be one of {FEEDBACKS}, got {feedback!r}")
    if feedback == "estimate" and estimator is None:
        raise InvalidParameterError(
            "feedback='estimate' needs an estimator (estimator=... or noise_sd=...), got none"
        )
    return feedback
