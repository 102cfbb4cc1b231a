"""Argument checks shared by the package: each raises a typed error naming the argument."""

from __future__ import annotations

import math
from enum import Enum
from typing import Any

import numpy as np

from .exceptions import InvalidParameterError, NonFiniteError, ShapeError

__all__ = [
    "as_float_array",
    "check_choice",
    "check_finite_scalar",
    "check_int",
    "check_positive",
]


def check_choice(kind: type[Enum], value: Any, name: str) -> Any:
    """Return ``kind(value)``, or raise naming ``name`` and listing the accepted values."""
    try:
        return kind(value)
    except ValueError:
        raise InvalidParameterError(
            f"{name} must be one of {[m.value for m in kind]}, got {value!r}"
        ) from None


def check_finite_scalar(value: Any, name: str) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"{name} must be a real number, got {value!r} ({type(value).__name__})"
        ) from None
    if not math.isfinite(out):
        raise NonFiniteError(f"{name} must be finite, got {out!r}")
    return out


def check_positive(value: Any, name: str) -> float:
    """Return ``value`` as a float, or raise unless it is finite and strictly positive."""
    out = check_finite_scalar(value, name)
    if out <= 0.0:
        raise InvalidParameterError(f"{name} must be > 0, got {out!r}")
    return out


def check_int(value: Any, name: str, *, minimum: int) -> int:
    """Return ``value`` as an int, or raise unless it is an integer ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidParameterError(
            f"{name} must be an integer >= {minimum}, got {value!r} ({type(value).__name__})"
        )
    if value < minimum:
        raise InvalidParameterError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def as_float_array(
    x: Any,
    name: str,
    *,
    ndim: int | None = None,
    shape: tuple[int | None, ...] | None = None,
    finite: bool = True,
) -> np.ndarray:
    """Convert ``x`` to a float64 array and check its dimensions, shape and finiteness.

    Parameters
    ----------
    x : array_like
        The argument.
    name : str
        The argument's name, used in error messages.
    ndim : int, optional
        Required number of dimensions.
    shape : tuple of int or None, optional
        Required shape; ``None`` entries accept any size.
    finite : bool, default True
        Raise :class:`NonFiniteError` on NaN or infinity.

    Returns
    -------
    numpy.ndarray
        ``x`` as a float64 array (no copy when it already is one).
    """
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ShapeError(f"{name} must be a numeric array, got {type(x).__name__}") from None
    if shape is not None:
        ndim = len(shape)
    if ndim is not None and arr.ndim != ndim:
        raise ShapeError(
            f"{name} must be a {ndim}-D array, got {arr.ndim}-D with shape {arr.shape}"
        )
    if shape is not None:
        for axis, (want, got) in enumerate(zip(shape, arr.shape, strict=True)):
            if want is not None and want != got:
                raise ShapeError(
                    f"{name} must have shape "
                    f"{tuple('any' if s is None else s for s in shape)}, got {arr.shape} "
                    f"(axis {axis} is {got}, expected {want})"
                )
    if finite and not np.isfinite(arr).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise NonFiniteError(f"{name} must be finite; found {arr[bad]!r} at index {bad}")
    return arr
