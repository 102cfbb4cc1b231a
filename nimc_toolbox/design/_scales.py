"""The identification's scales, taken from the plant and the filter (never seconds or units).

* **Time**: the filter's 2 % settling time ``ts`` (the largest over its channels) is the
  unit of the hold times and of the run length.
* **Outputs**: the plant's ``operating_range``; the region the data span is that range
  widened about its middle, but only as far as the input limits in force (the plant's
  ``input_range`` within the user's ``u_limit``) can hold the plant at rest with some
  headroom (:func:`feasible_region`), checked before any run.
* **Inputs**: the same limits bound the excitation run (and its added noise).

These are pure functions; :func:`~nimc_toolbox.design.identify` calls them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import product

import control
import numpy as np

from ..controllers import input_limits
from ..exceptions import InvalidParameterError, NimcError
from ..filters import FilterSpec, settling_time, transfer_functions
from ..plants import Plant

__all__ = [
    "HEADROOM",
    "Region",
    "alternating_steps",
    "excitation_limits",
    "feasible_region",
    "filter_settling_time",
    "stretch_filter",
]

HEADROOM = 0.1
"""Input headroom kept free at the region's edge (for the transients), in the input's
own scale: the equilibrium input of every checked output level must lie at least
HEADROOM times the spread of the equilibrium inputs over the operating range inside the
limits (measured: 10 % of the input interval's width instead refused a plant whose
operating range sits near a one-sided limit, a force of 0.106 N against a limit of 0 in
[0, 2] N, that the exact inverse tracks)."""


@dataclass(frozen=True)
class Region:
    """The output region the identification data span.

    Attributes
    ----------
    low, high : numpy.ndarray of shape (q,)
    factor : float
        How many times the operating range was widened about its middle (1: not at all;
        NaN: the region was given).
    note : str
        Why it is not wider (empty when the recipe's widening was possible).
    """

    low: np.ndarray
    high: np.ndarray
    factor: float
    note: str = ""

    @property
    def middle(self) -> np.ndarray:
        """Middle per output."""
        return 0.5 * (self.low + self.high)

    @property
    def half_span(self) -> np.ndarray:
        """Half width per output."""
        return 0.5 * (self.high - self.low)

    def pairs(self) -> tuple[tuple[float, float], ...]:
        """(low, high) per output, plain floats."""
        return tuple((float(a), float(b)) for a, b in zip(self.low, self.high, strict=True))


def excitation_limits(plant: Plant, u_limit: object = None) -> tuple[np.ndarray, np.ndarray]:
    """The input limits in force: the plant's ``input_range`` within ``u_limit``.

    Parameters
    ----------
    plant : Plant
    u_limit : float, sequence or (low, high) pairs, optional
        As :class:`~nimc_toolbox.controllers.NIMC` takes it.

    Returns
    -------
    low, high : numpy.ndarray of shape (q,)
        ``-inf`` / ``inf`` where unbounded.
    """
    lim = input_limits(u_limit, len(plant.inputs))
    rng = np.asarray(plant.input_range, dtype=float).reshape(len(plant.inputs), 2)
    low, high = np.maximum(lim.low, rng[:, 0]), np.minimum(lim.high, rng[:, 1])
    if not np.all(low < high):
        raise InvalidParameterError(
            f"u_limit {u_limit!r} leaves no input inside the plant's input_range "
            f"{plant.input_range}"
        )
    return low, high


def filter_settling_time(filter: FilterSpec, q: int) -> float:
    """The filter's 2 % settling time, the largest over its channels (s).

    Parameters
    ----------
    filter : FilterSpec
    q : int
        Number of channels.

    Returns
    -------
    float
    """
    return max(settling_time(tf) for tf in transfer_functions(filter, q))


def stretch_filter(filter: FilterSpec, q: int, k: float) -> list[control.TransferFunction]:
    """F(k s) per channel: the same shape and DC gain, ``k`` times slower.

    Parameters
    ----------
    filter : FilterSpec
    q : int
    k : float
        Time stretch, > 0.

    Returns
    -------
    list of control.TransferFunction
    """
    out = []
    for tf in transfer_functions(filter, q):
        num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
        den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
        order = len(den) - 1
        # coefficient of s^i multiplies k^i; normalise so the DC terms stay
        den_k = den * k ** np.arange(order, -1, -1)
        num_k = num * k ** np.arange(len(num) - 1, -1, -1)
        out.append(control.tf(num_k, den_k))
    return out


def _equilibrium_inputs(plant: Plant, levels: Sequence[np.ndarray]) -> list[np.ndarray | None]:
    out: list[np.ndarray | None] = []
    for y in levels:
        try:
            out.append(np.asarray(plant.equilibrium(y).u, dtype=float))
        except NimcError:
            out.append(None)
    return out


def _grid(low: np.ndarray, high: np.ndarray, points: int = 5) -> list[np.ndarray]:
    axes = [np.linspace(a, b, points) for a, b in zip(low, high, strict=True)]
    return [np.array(p) for p in product(*axes)]


def feasible_region(
    plant: Plant,
    widen: float,
    limits: tuple[np.ndarray, np.ndarray],
    region: Sequence[tuple[float, float]] | None = None,
) -> Region:
    """The output region to identify over, checked against the input limits.

    The operating range is widened ``widen`` times about its middle; where the
    equilibrium inputs over a grid of that region (5 levels per output) do not fit the
    limits with :data:`HEADROOM`, the widening is reduced (in steps of a tenth) down to
    the operating range itself.

    Parameters
    ----------
    plant : Plant
    widen : float
        The recipe's ``amplitude_scale``, > 0.
    limits : (low, high)
        From :func:`excitation_limits`.
    region : sequence of (low, high), optional
        A region the user gave: it is checked, not changed.

    Returns
    -------
    Region

    Raises
    ------
    InvalidParameterError
        If even the operating range (or the given region) cannot be held at rest
        within the limits; the message names the output level and the input it needs.
    """
    lo_u, hi_u = limits
    op = np.asarray(plant.operating_range, dtype=float).reshape(plant.n_outputs, 2)
    mid, half = 0.5 * (op[:, 0] + op[:, 1]), 0.5 * (op[:, 1] - op[:, 0])
    bounded = np.isfinite(lo_u) | np.isfinite(hi_u)
    if region is not None:
        pairs = np.broadcast_to(np.asarray(region, dtype=float), (plant.n_outputs, 2))
        given = Region(pairs[:, 0].copy(), pairs[:, 1].copy(), float("nan"))
        if bounded.any():
            why = _infeasible(plant, given.low, given.high, limits, _margin(plant, op, limits))
            if why:
                raise InvalidParameterError(
                    f"IdentificationRecipe(region={given.pairs()}) cannot be held within the "
                    f"input limits [{lo_u.tolist()}, {hi_u.tolist()}]: {why}"
                )
        return given
    if not bounded.any():
        return Region(mid - widen * half, mid + widen * half, float(widen))
    margin = _margin(plant, op, limits)
    why = _infeasible(plant, op[:, 0], op[:, 1], limits, margin)
    if why:
        raise InvalidParameterError(
            f"the plant's operating_range {plant.operating_range} cannot be held at rest "
            f"within the input limits in force (input_range {plant.input_range} within "
            f"u_limit: [{lo_u.tolist()}, {hi_u.tolist()}], keeping {HEADROOM:.0%} headroom): "
            f"{why}; narrow the operating_range or widen u_limit"
        )
    factors = [widen - i * (widen - 1.0) / 10 for i in range(11)] if widen > 1 else [widen]
    first_why = ""
    for f in factors:
        why = _infeasible(plant, mid - f * half, mid + f * half, limits, margin)
        if not why:
            note = "" if f == widen else f"widened {f:.2g}x, not {widen:g}x: {first_why}"
            return Region(mid - f * half, mid + f * half, float(f), note)
        first_why = first_why or why
    return Region(op[:, 0].copy(), op[:, 1].copy(), 1.0, first_why)


def _margin(plant: Plant, op: np.ndarray, limits: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """HEADROOM times the spread of the equilibrium inputs over the operating range."""
    us = [u for u in _equilibrium_inputs(plant, _grid(op[:, 0], op[:, 1])) if u is not None]
    if not us:
        return np.zeros(len(plant.inputs))
    us_arr = np.asarray(us, dtype=float)
    spread = us_arr.max(axis=0) - us_arr.min(axis=0)
    return HEADROOM * np.maximum(spread, HEADROOM * np.abs(us_arr).max(axis=0))


def _infeasible(
    plant: Plant,
    low: np.ndarray,
    high: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray],
    margin: np.ndarray,
) -> str:
    """Why the region cannot be held at rest within the limits ("" if it can)."""
    lo_u, hi_u = limits
    levels = _grid(low, high)
    for y, u in zip(levels, _equilibrium_inputs(plant, levels), strict=True):
        if u is None:
            return f"no input holds y = {y.tolist()} at rest inside the plant's input_range"
        if np.any(u < lo_u + margin) or np.any(u > hi_u - margin):
            return f"holding y = {np.round(y, 6).tolist()} at rest takes u = {u.tolist()}"
    return ""


def alternating_steps(
    middle: np.ndarray,
    half_span: np.ndarray,
    n_samples: int,
    hold: tuple[float, float],
    dt: float,
    seed: int,
) -> np.ndarray:
    """Random levels that alternate in sign about ``middle``, held for random durations.

    Parameters
    ----------
    middle, half_span : numpy.ndarray of shape (q,)
    n_samples : int
        Samples N after the first.
    hold : (float, float)
        Range of the hold (s); each is rounded to whole samples, at least 1.
    dt : float
        Sampling period (s).
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    numpy.ndarray of shape (N + 1, q)
        Row 0 is ``middle``; magnitudes are uniform in [0.25, 1] times ``half_span``.
    """
    rng = np.random.default_rng(seed)
    q = len(middle)
    r = np.empty((n_samples + 1, q))
    r[0] = middle
    k, sign = 1, 1.0
    while k <= n_samples:
        length = max(1, round(rng.uniform(*hold) / dt))
        size = rng.uniform(0.25, 1.0, q)
        r[k : k + length] = middle + sign * half_span * size
        k += length
        sign = -sign
    return r
