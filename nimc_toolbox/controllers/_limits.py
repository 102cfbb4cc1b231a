"""Input limits of a controller: magnitude (saturation) and rate, applied as the plant sees them."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._validation import pairs_from_text
from ..exceptions import InvalidParameterError

__all__ = ["InputLimits", "checked_u_limit", "clipped", "input_limits", "u_limit_from_text"]


def clipped(a: Any, lo: Any, hi: Any) -> Any:
    """``a`` clipped to [lo, hi] in CasADi, an end that is None left open (fmax, then fmin).

    The one clipping of the symbolic limits, whether the bounds are constants
    (:class:`InputLimits`) or inputs of a parametric step.
    """
    if lo is not None:
        a = ca.fmax(a, lo)
    if hi is not None:
        a = ca.fmin(a, hi)
    return a


ULimit = float | str | Sequence[float] | Sequence[Sequence[float]] | None


def u_limit_from_text(text: str, name: str = "u_limit") -> float | list[tuple[float, float]]:
    """The command line's limit text: ``"U"`` (|u| <= U) or ``"LOW:HIGH[,LOW:HIGH]"`` per input.

    The one parser of ``nimc ... --u-limit`` and of a string ``u_limit`` in Python.

    Parameters
    ----------
    text : str
        E.g. ``"2.5"``, ``"0:4"`` or ``"-1:1,0.5:2"``.
    name : str, default "u_limit"
        The argument's name in error messages (``"--u-limit"`` on the command line).

    Returns
    -------
    float or list of (low, high)
    """
    if ":" not in text:
        try:
            value = float(text)
        except ValueError:
            raise InvalidParameterError(
                f"{name} {text!r}: write U (|u| <= U) or LOW:HIGH, e.g. 2.5 or 0:5"
            ) from None
        if not value > 0:
            raise InvalidParameterError(f"{name} must be > 0, got {text!r}")
        return value
    return pairs_from_text(text, name)


@dataclass(frozen=True)
class InputLimits:
    """Per-input bounds ``low <= u <= high`` and a rate bound ``|u_k - u_{k-1}| <= rate dt``.

    Attributes
    ----------
    low, high : numpy.ndarray of shape (q,)
        Bounds (``-inf``/``inf`` where unbounded).
    rate : numpy.ndarray of shape (q,)
        Largest rate of change (input units per second; ``inf``: none).
    """

    low: np.ndarray
    high: np.ndarray
    rate: np.ndarray

    @functools.cached_property
    def active(self) -> bool:
        """True if any bound is finite (computed once: the loop asks at every sample)."""
        return bool(
            np.isfinite(self.low).any()
            or np.isfinite(self.high).any()
            or np.isfinite(self.rate).any()
        )

    def describe(self) -> str:
        """The limits as the keyword arguments that set them (``""`` when there are none).

        Returns
        -------
        str
            E.g. ``"u_limit=[(-3, 3)], du_limit=[60]"``, for a controller's ``repr``.
        """
        parts = []
        if np.isfinite(self.low).any() or np.isfinite(self.high).any():
            bounds = zip(self.low, self.high, strict=True)
            pairs = ", ".join(f"({lo:g}, {hi:g})" for lo, hi in bounds)
            parts.append(f"u_limit=[{pairs}]")
        if np.isfinite(self.rate).any():
            parts.append(f"du_limit=[{', '.join(f'{r:g}' for r in self.rate)}]")
        return ", ".join(parts)

    def apply(self, u: np.ndarray, u_prev: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The input the plant sees, and which channels were limited.

        Parameters
        ----------
        u : numpy.ndarray of shape (q,)
            The commanded input.
        u_prev : numpy.ndarray of shape (q,)
            The input applied at the previous sample.
        dt : float

        Returns
        -------
        applied : numpy.ndarray of shape (q,)
        limited : numpy.ndarray of bool, shape (q,)
        """
        step = self.rate * dt
        lo = np.maximum(self.low, u_prev - step)
        hi = np.minimum(self.high, u_prev + step)
        applied = np.minimum(np.maximum(u, lo), hi)
        return applied, applied != u

    def apply_symbolic(self, u: ca.SX | ca.MX, u_prev: ca.SX | ca.MX, dt: float) -> tuple:
        """:meth:`apply` as CasADi expressions (the compiled loop).

        Parameters
        ----------
        u, u_prev : casadi.SX or casadi.MX of shape (q, 1)
        dt : float

        Returns
        -------
        applied : casadi.SX or casadi.MX of shape (q, 1)
        limited : casadi.SX or casadi.MX of shape (q, 1)
            1 where a limit acted.
        """
        q = self.low.size
        parts, flags = [], []
        for j in range(q):
            lo: Any = None  # None: unbounded on that side
            hi: Any = None
            if math.isfinite(self.rate[j]):
                lo = u_prev[j] - float(self.rate[j] * dt)
                hi = u_prev[j] + float(self.rate[j] * dt)
            if math.isfinite(self.low[j]):
                lo = float(self.low[j]) if lo is None else ca.fmax(float(self.low[j]), lo)
            if math.isfinite(self.high[j]):
                hi = float(self.high[j]) if hi is None else ca.fmin(float(self.high[j]), hi)
            parts.append(clipped(u[j], lo, hi))
            flags.append(parts[-1] != u[j])
        return ca.vertcat(*parts), ca.vertcat(*flags)


def checked_u_limit(u_limit: Any, n_inputs: int) -> Any:
    """A ``u_limit`` as the controllers take it, checked before any design or run.

    Text (``"0:5"``, the CLI's form) is parsed by :func:`u_limit_from_text`; the value is
    then checked as :func:`input_limits` checks it for ``n_inputs`` inputs.

    Parameters
    ----------
    u_limit : float, str, sequence of (low, high) pairs, or None
        As :class:`~nimc_toolbox.controllers.NIMC` and ``compare`` take it.
    n_inputs : int
        The plant's number of inputs.

    Returns
    -------
    float, sequence of (low, high) pairs, or None
        The value to hand to every controller (None for no limit).
    """
    if isinstance(u_limit, str):
        u_limit = u_limit_from_text(u_limit)
    input_limits(u_limit, n_inputs)
    return u_limit


def input_limits(
    u_limit: ULimit, q: int, du_limit: float | Sequence[float] | None = None
) -> InputLimits:
    """Normalise a ``u_limit`` / ``du_limit`` argument to :class:`InputLimits`.

    Parameters
    ----------
    u_limit : float, sequence of float, sequence of (low, high), str, or None
        A positive number bounds every input symmetrically (|u| <= u_limit); one number
        per input does so per channel; a nested sequence of (low, high) pairs, one per
        input or one for all, gives asymmetric bounds, e.g. ``[(0, 5)]`` for a current
        that cannot reverse. With one input a flat ``(low, high)`` is that pair. A
        string is the command line's ``--u-limit`` (:func:`u_limit_from_text`:
        ``"2.5"``, ``"0:5"``, ``"-1:1,0.5:2"``).
    q : int
        Number of inputs.
    du_limit : float or sequence of float, optional
        Largest rate of change per input (units per second), > 0.

    Returns
    -------
    InputLimits
    """
    inf = np.full(q, np.inf)
    if isinstance(u_limit, str):
        u_limit = u_limit_from_text(u_limit)
    if u_limit is None:
        low, high = -inf, inf.copy()
    else:
        try:
            arr = np.asarray(u_limit, dtype=float)
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"u_limit must be a number, one per input, or (low, high) pairs; got {u_limit!r}"
            ) from None
        if isinstance(u_limit, bool) or arr.dtype == bool:
            raise InvalidParameterError(f"u_limit must be a number, got {u_limit!r}")
        if q == 1 and arr.shape == (2,):
            arr = arr.reshape(1, 2)  # one input: a flat (low, high) can only be its pair
        if arr.ndim <= 1:
            if arr.ndim == 1 and arr.size not in (1, q):
                raise InvalidParameterError(
                    f"u_limit has {arr.size} values for {q} inputs; give one magnitude, one per "
                    "input, or (low, high) pairs as a nested sequence, e.g. [(0, 5)]"
                )
            mag = np.broadcast_to(arr, (q,)).astype(float)
            if np.any(np.isnan(mag)) or not np.all(mag > 0):
                raise InvalidParameterError(f"u_limit must be > 0, got {u_limit!r}")
            low, high = -mag, mag.copy()
        else:
            pairs = arr.reshape(-1, 2) if arr.ndim == 1 else arr
            if pairs.shape not in ((1, 2), (q, 2)):
                raise InvalidParameterError(
                    "u_limit pairs must have shape "
                    f"{'(1, 2)' if q == 1 else f'({q}, 2) or (1, 2)'}, got {arr.shape}"
                )
            pairs = np.broadcast_to(pairs, (q, 2))
            low, high = pairs[:, 0].copy(), pairs[:, 1].copy()
            if np.any(np.isnan(pairs)) or not np.all(low < high):
                raise InvalidParameterError(
                    f"u_limit pairs must satisfy low < high, got {np.asarray(u_limit).tolist()}"
                )
    if du_limit is None:
        rate = inf.copy()
    else:
        rate = np.broadcast_to(np.asarray(du_limit, dtype=float), (q,)).copy()
        if isinstance(du_limit, bool) or np.any(np.isnan(rate)) or not np.all(rate > 0):
            raise InvalidParameterError(f"du_limit must be > 0, got {du_limit!r}")
    return InputLimits(low, high, rate)
