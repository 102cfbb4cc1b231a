"""The inner loop's bandwidth on a noisy sensor, bounded by the inverse's learned range.

A learned inverse is only right where its data were: an FBF model fitted over its
``input_range_`` is poorly determined near the edges of that box (its corners hold few
samples; beyond them it extrapolates flat). The robust formulation's command

    w_k = v^(n)_k + sum_{i<n} K_i (v^(i)_k - x̂^(i)),   K_i = C(n, i) λ^(n-i)

is the inverse's top-derivative feature, and sensor noise reaches it with rms σ ||h||₂
(h the impulse response from the measurement to w, :func:`~nimc_toolbox.controllers.
_noise_bandwidth.command_noise_response`). When that rms is a large part of the learned
range of y^(n), the noise alone drives the inverse to where it is wrong.

Measured on a valve of our own (x'' + 0.9 x' + 0.3 x = 3e-4 u|u|, time in ms, x in [0.5,
1.5] mm, u in [0, 2], ``design_filter(8, 0.9)``, Δt 0.1 ms, white noise 1e-5 m = 1 % of
the span, the default identification, the nominal plant; docs/sensors.md,
``tests/controllers/test_noise_range.py`` runs it shorter): with ``noise_sd`` the noise
rule of ``_noise_bandwidth`` stops at its floor (4 filter speeds, λΔt 0.235), where σ
||h|| = 5.6e-4 m/ms² against a learned x'' range [-7.7e-4, 1.33e-3] (half-width 1.05e-3:
ratio 0.53). The command's 99th percentile |w| was 1.5e-3 in the exact NIMC's run
(5.9e-3 in the fuzzy one's), the fuzzy NIMC left its region at t = 8.7 ms while the
exact NIMC tracked. Clamping the features to the learned box did not help (the fitted
inverse turns over near the box's x'' edge: u = 0.09 at x'' = 1.33e-3 where the plant
needs u = 2.3), so the cause is the command's noise, not the extrapolation: at λΔt 0.17
/ 0.12 / 0.08 (ratio 0.22 / 0.09 / 0.035) the fuzzy NIMC tracked (normalised MSE 9.7e-5
/ 5.2e-5 / 3.4e-5, chatter 0.34 / 0.28 / 0.27).

:func:`range_limited_bandwidth` therefore lowers λ further (below the noise rule's
floor, never below ``RANGE_FLOOR`` filter speeds) until max_j σ_j ||h_j|| is at most
``RANGE_RATIO`` of the learned half-width of y_j^(n); :func:`learned_command_range`
reads that range from the inverse (the narrowest ``input_range_`` row of the feature
(j, n) among the FBF models that use it), and for an exact inverse takes the inputs'
authority (:func:`authority_range`: the y^(n) the corners of the plant's
``input_range`` give at rest at the operating range's centre; on the valve the exact
NIMC's chatter went 0.54 -> 0.28). An inverse with neither (an unbounded input) is
left to the noise rule.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..estimation import StateEstimator
from ..filters import DiscreteFilter
from ..plants import Plant, StateSpacePlant
from ._noise_bandwidth import (
    BANDWIDTH_STEP,
    command_noise_gain,
    command_noise_response,
    noise_limited_bandwidth,
)

__all__ = [
    "RANGE_FLOOR",
    "RANGE_RATIO",
    "authority_range",
    "command_noise_rms",
    "learned_command_range",
    "noisy_inner_bandwidth",
    "range_limited_bandwidth",
]

RANGE_RATIO = 0.1
"""Largest σ ||h||₂ over the learned half-width of y^(n): the command's noise rms at most a
tenth of it (3 σ within 30 %, the rest for the command itself; module docstring)."""

RANGE_FLOOR = 1.0
"""The smallest λ this rule sets, as a multiple of the filter's fastest pole."""


def learned_command_range(inverse: object, order: int, q: int) -> np.ndarray | None:
    """The learned range of each output's top derivative y_j^(n), shape (q, 2), or None.

    Parameters
    ----------
    inverse : object
        An inverse; a :class:`~nimc_toolbox.controllers.FuzzyInverse` (``models`` with a
        fitted ``input_range_`` and ``structure``) has a learned range, others have none.
    order : int
        Plant order n.
    q : int
        Number of outputs.

    Returns
    -------
    numpy.ndarray of shape (q, 2) or None
        Row j is the narrowest ``input_range_`` row of feature (j, n) over the models
        that use it ((-inf, inf) where none does); None if the inverse has no such
        models or no model uses a top derivative.
    """
    models = getattr(inverse, "models", None)
    structure = getattr(inverse, "structure", None)
    if models is None or structure is None:
        return authority_range(getattr(inverse, "plant", None), order, q)
    out = np.tile([-np.inf, np.inf], (q, 1))
    found = False
    for model, features in zip(models, structure, strict=False):
        box = getattr(model, "input_range_", None)
        if box is None:
            continue
        box = np.asarray(box, dtype=float).reshape(-1, 2)
        for col, (j, level) in enumerate(features):
            if level == order and 0 <= j < q and col < len(box):
                out[j, 0] = max(out[j, 0], box[col, 0])
                out[j, 1] = min(out[j, 1], box[col, 1])
                found = True
    return out if found else None


def authority_range(plant: object, order: int, q: int) -> np.ndarray | None:
    """The top derivatives the inputs reach at rest at the operating range's centre, (q, 2).

    Parameters
    ----------
    plant : Plant or None
        An exact inverse's plant (its ``ode``, ``operating_range`` and ``input_range``).
    order, q : int
        Plant order n and number of outputs (the plant's, else None is returned).

    Returns
    -------
    numpy.ndarray of shape (q, 2) or None
        Row j spans y_j^(n) = dx/dt over the corners of the input box at the state
        (y_c, 0, ..., 0); None without an input-output plant of this shape (a
        state-space plant's states are not the output's derivatives) or with an
        unbounded input.
    """
    # an input-output plant's state is (y, y', ..., y^(n-1)); a state-space plant's is not
    if not isinstance(plant, Plant) or isinstance(plant, StateSpacePlant):
        return None
    if plant.order != order or plant.n_outputs != q or plant.n_states != q * order:
        return None
    box = np.asarray(plant.input_range, dtype=float).reshape(-1, 2)
    centre = np.asarray(plant.operating_range, dtype=float).reshape(-1, 2).mean(axis=1)
    if box.shape[0] != q or not np.all(np.isfinite(box)) or not np.all(np.isfinite(centre)):
        return None
    x = np.concatenate([centre, np.zeros(q * (order - 1))])
    corners = np.array(np.meshgrid(*box, indexing="ij")).reshape(q, -1).T
    top = np.array([plant.ode(x, u)[-q:] for u in corners])
    return np.column_stack([top.min(axis=0), top.max(axis=0)])


def range_limited_bandwidth(
    bandwidth: float,
    dt: float,
    filter_speed: float,
    noise_sd: np.ndarray,
    command_range: np.ndarray,
    response_norm: Callable[[float], np.ndarray],
    ratio: float = RANGE_RATIO,
    floor: float = RANGE_FLOOR,
) -> float:
    """λΔt lowered from ``bandwidth`` until the command's noise fits the learned range.

    Parameters
    ----------
    bandwidth : float
        The λΔt to start from (the noise rule's).
    dt : float
        Sampling period.
    filter_speed : float
        ω, the reference filter's fastest pole (1 / time unit).
    noise_sd : numpy.ndarray of shape (q,)
        σ_j in output units.
    command_range : numpy.ndarray of shape (q, 2)
        :func:`learned_command_range`; an infinite half-width bounds nothing.
    response_norm : callable
        λ (1 / time unit) -> ||h||₂ per output, shape (q,).
    ratio : float, default ``RANGE_RATIO``
    floor : float, default ``RANGE_FLOOR``
        λ never goes below ``floor`` ω (nor is raised to it).

    Returns
    -------
    float
        The largest ``bandwidth`` · ``BANDWIDTH_STEP``^j with max_j σ_j ||h_j|| <=
        ``ratio`` · half-width_j, or max(that search's end, min(``bandwidth``, ``floor`` ω
        Δt)).
    """
    half = 0.5 * (command_range[:, 1] - command_range[:, 0])
    bounded = np.isfinite(half) & (half > 0)
    if not np.any(bounded):
        return bandwidth
    lowest = min(bandwidth, floor * filter_speed * dt)
    sd = np.asarray(noise_sd, dtype=float)[bounded]

    def too_noisy(bw: float) -> bool:
        rms = sd * np.asarray(response_norm(bw / dt), dtype=float)[bounded]
        return bool(np.any(rms > ratio * half[bounded]))

    bw = bandwidth
    while bw > lowest and too_noisy(bw):
        bw *= BANDWIDTH_STEP
    return max(bw, lowest)


NoisePath = tuple[int, float, StateEstimator, DiscreteFilter, float, str]
"""(order n, Δt, estimator, discretised filter, a, feedback): the measurement-to-command path."""


def command_noise_rms(path: NoisePath, lam: float) -> np.ndarray:
    """||h||₂ per output, shape (q,): the command's rms per unit of white measurement noise."""
    n, dt, estimator, filt, a, feedback = path
    h = command_noise_response(n, dt, lam, estimator, filt, a, feedback)
    return np.sqrt(np.sum(h**2, axis=0))


def noisy_inner_bandwidth(
    bandwidth: float,
    filter_speed: float,
    path: NoisePath,
    relative_sd: np.ndarray,
    noise_sd: np.ndarray,
    inverse: object,
) -> float:
    """λΔt of a NIMC under ``noise_sd``: the noise rule, then the learned-range rule.

    Parameters
    ----------
    bandwidth : float
        The noise-free λΔt.
    filter_speed : float
        ω, the reference filter's fastest pole.
    path : tuple
        :data:`NoisePath` of the run.
    relative_sd, noise_sd : numpy.ndarray of shape (q,)
        σ_j / s_j and σ_j.
    inverse : object
        The NIMC's inverse (:func:`learned_command_range`).

    Returns
    -------
    float
        :func:`~nimc_toolbox.controllers._noise_bandwidth.noise_limited_bandwidth`'s λΔt,
        lowered further by :func:`range_limited_bandwidth` where the inverse has a
        learned range of y^(n).
    """
    n, dt = path[0], path[1]

    def gain(lam: float) -> np.ndarray:
        return command_noise_gain(n, dt, lam, *path[2:])

    bw = noise_limited_bandwidth(bandwidth, dt, n, filter_speed, relative_sd, gain)
    q = len(np.atleast_1d(noise_sd))
    box = learned_command_range(inverse, n, q)
    if box is None:
        return bw
    return range_limited_bandwidth(
        bw, dt, filter_speed, noise_sd, box, lambda lam: command_noise_rms(path, lam)
    )
