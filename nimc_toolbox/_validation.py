"""Argument checks shared by the package: each raises a typed error naming the argument."""

from __future__ import annotations

import importlib
import math
import numbers
from enum import Enum
from typing import Any

import numpy as np

from .exceptions import InvalidParameterError, MissingDependencyError, NonFiniteError, ShapeError

__all__ = [
    "as_float_array",
    "as_real_array",
    "check_bool",
    "check_choice",
    "check_finite_scalar",
    "check_int",
    "check_intervals",
    "check_names",
    "check_positive",
    "check_real",
    "check_time_unit",
    "pairs_from_text",
    "require_extra",
]


def require_extra(module: str, extra: str, feature: str) -> Any:
    """Import an optional dependency, or raise naming the extra that installs it.

    The core of the package imports only numpy, scipy, matplotlib, control, casadi and
    tqdm; Dask, distributed, pandas and pyarrow come with an extra and are imported
    where they are used, through this function.

    Parameters
    ----------
    module : str
        The module to import (``"pandas"``, ``"distributed"``).
    extra : str
        The extra of ``nimc_toolbox`` that installs it (``"sweep"``).
    feature : str
        What needs it, for the message (``"sweep"``).

    Returns
    -------
    module
        The imported module.

    Raises
    ------
    MissingDependencyError
        If ``module`` is not installed.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependencyError(
            f"{feature} needs {module}, which is not installed; install the {extra!r} extra: "
            f'pip install "nimc_toolbox[{extra}]" (import failed: {exc})'
        ) from None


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


def check_names(values: Any, name: str, *, what: str = "name") -> tuple[str, ...]:
    """Return ``values`` as a tuple of distinct non-empty strings, or raise naming ``name``.

    A bare string is refused (``outputs="theta"`` would otherwise become five outputs
    ``t``, ``h``, ...).
    """
    if isinstance(values, str | bytes):
        raise InvalidParameterError(
            f"{name} must be a sequence of {what}s, got the single string {values!r}; "
            f"write [{values!r}]"
        )
    try:
        items = list(values)
    except TypeError:
        raise InvalidParameterError(
            f"{name} must be a sequence of {what}s, got {values!r} ({type(values).__name__})"
        ) from None
    for i, item in enumerate(items):
        if not isinstance(item, str) or not item.strip():
            raise InvalidParameterError(
                f"{name}[{i}] must be a non-empty string, got {item!r} ({type(item).__name__})"
            )
    seen: set[str] = set()
    for item in items:
        if item in seen:
            raise InvalidParameterError(
                f"{name} must be distinct; {item!r} appears twice in {items}"
            )
        seen.add(item)
    return tuple(items)


def check_intervals(
    value: Any, name: str, labels: tuple[str, ...], *, finite: bool
) -> tuple[tuple[float, float], ...]:
    """Return one ``(low, high)`` pair per label, or raise naming ``name``.

    Parameters
    ----------
    value : array_like of shape (2,) or (len(labels), 2)
        One pair for every label (shape ``(2,)`` or ``(1, 2)`` is broadcast).
    name : str
        The argument's name, used in error messages.
    labels : tuple of str
        What the pairs belong to (e.g. the plant's outputs), in order.
    finite : bool
        Require finite bounds; otherwise a bound may be infinite, ``low`` may be -inf and
        ``high`` +inf, but never NaN.

    Returns
    -------
    tuple of (float, float)
        With ``low < high`` in every pair.
    """
    m = len(labels)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"{name} must be (low, high) pairs of numbers, one per {list(labels)}, got {value!r}"
        ) from None
    if arr.shape == (2,):
        arr = np.tile(arr, (m, 1))
    elif arr.shape == (1, 2):
        arr = np.tile(arr[0], (m, 1))
    if arr.shape != (m, 2):
        raise ShapeError(
            f"{name} must be one (low, high) pair, or one pair for each of {list(labels)} "
            f"(shape ({m}, 2)); got shape {arr.shape}: {value!r}"
        )
    out = []
    for label, (low, high) in zip(labels, arr.tolist(), strict=True):
        if (
            np.isnan(low)
            or np.isnan(high)
            or (finite and not (np.isfinite(low) and np.isfinite(high)))
        ):
            kind = "finite" if finite else "numbers (not NaN)"
            raise NonFiniteError(f"{name} for {label!r} must be {kind}, got ({low!r}, {high!r})")
        if not low < high:
            raise InvalidParameterError(
                f"{name} for {label!r} must have low < high, got ({low!r}, {high!r})"
            )
        out.append((float(low), float(high)))
    return tuple(out)


# ---------------------------------------------------------------------- strict type checks
# The helpers below refuse what the older ones above let through by conversion: a bool
# where a number is expected (``True`` is not 1.0 s), a string ("1.5"), and a number
# where a bool is expected (``1`` is not ``True``).


def check_bool(value: Any, name: str) -> bool:
    """Return ``value`` as a bool, or raise unless it is ``True`` or ``False``.

    Parameters
    ----------
    value : bool or numpy.bool_
    name : str
        The argument's name, used in the error message.

    Returns
    -------
    bool

    Raises
    ------
    InvalidParameterError
        For anything but a bool, including ``0``, ``1`` and the strings ``"True"``,
        ``"false"``.
    """
    if isinstance(value, bool | np.bool_):
        return bool(value)
    raise InvalidParameterError(
        f"{name} must be True or False, got {value!r} ({type(value).__name__})"
    )


def _is_real(value: Any) -> bool:
    if isinstance(value, bool | np.bool_):
        return False
    if isinstance(value, numbers.Real):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"


def check_real(
    value: Any,
    name: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> float:
    """Return ``value`` as a finite float inside the given bounds, or raise.

    Unlike :func:`check_finite_scalar` it refuses bools and strings: only ints, floats,
    numpy integer and floating scalars (and 0-d arrays of them) are real numbers here.

    Parameters
    ----------
    value : int or float
    name : str
        The argument's name, used in error messages.
    gt, ge, lt, le : float, optional
        Bounds: value > gt, value >= ge, value < lt, value <= le.

    Returns
    -------
    float

    Raises
    ------
    InvalidParameterError
        For a bool, a string or another non-number, or a value outside the bounds.
    NonFiniteError
        For NaN or infinity.
    """
    if not _is_real(value):
        what = "a bool" if isinstance(value, bool | np.bool_) else type(value).__name__
        raise InvalidParameterError(f"{name} must be a real number, got {value!r} ({what})")
    out = float(value)
    if not math.isfinite(out):
        raise NonFiniteError(f"{name} must be finite, got {out!r}")
    low = (gt, "(", ">") if gt is not None else (ge, "[", ">=") if ge is not None else None
    high = (lt, ")", "<") if lt is not None else (le, "]", "<=") if le is not None else None
    too_low = low is not None and (out <= low[0] if low[1] == "(" else out < low[0])
    too_high = high is not None and (out >= high[0] if high[1] == ")" else out > high[0])
    if too_low or too_high:
        if low is not None and high is not None:
            want = f"lie in {low[1]}{low[0]:g}, {high[0]:g}{high[1]}"
        else:
            bound = low if low is not None else high
            assert bound is not None
            want = f"be {bound[2]} {bound[0]:g}"
        raise InvalidParameterError(f"{name} must {want}, got {out!r}")
    return out


def as_real_array(
    x: Any,
    name: str,
    *,
    ndim: int | None = None,
    shape: tuple[int | None, ...] | None = None,
    finite: bool = True,
) -> np.ndarray:
    """:func:`as_float_array` that refuses bool, string and complex arrays.

    Parameters
    ----------
    x : array_like
    name : str
        The argument's name, used in error messages.
    ndim, shape, finite
        As for :func:`as_float_array`.

    Returns
    -------
    numpy.ndarray
        ``x`` as a float64 array.

    Raises
    ------
    InvalidParameterError
        For an array of bools, strings, bytes or complex numbers.
    ShapeError, NonFiniteError
        As :func:`as_float_array` (the first non-finite entry is named by its index).
    """
    kind = (x if isinstance(x, np.ndarray) else np.asarray(x)).dtype.kind
    if kind not in "iufO":
        what = {"b": "bools", "U": "strings", "S": "bytes", "c": "complex numbers"}.get(
            kind, f"dtype kind {kind!r}"
        )
        raise InvalidParameterError(f"{name} must hold real numbers, got an array of {what}")
    arr = as_float_array(x, name, ndim=ndim, shape=shape, finite=False)
    if finite and not np.isfinite(arr).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise NonFiniteError(f"{name} must be finite; found {float(arr[bad])!r} at index {bad}")
    return arr


def check_time_unit(unit: Any) -> str:
    """A plant's time unit: a non-empty string without line breaks ("s", "h", "ms")."""
    if not isinstance(unit, str) or not unit.strip() or "\n" in unit:
        raise InvalidParameterError(
            f"time_unit must be a non-empty one-line string such as 's' or 'h', got {unit!r}"
        )
    return unit.strip()


def pairs_from_text(text: str, name: str) -> list[tuple[float, float]]:
    """``"0:5"`` or ``"0:5,-1:1"`` (one LOW:HIGH per channel) -> ``[(0.0, 5.0), ...]``.

    Parameters
    ----------
    text : str
    name : str
        The argument's name in the error message (e.g. ``"--region"``).

    Returns
    -------
    list of (float, float)

    Raises
    ------
    InvalidParameterError
        For a part that is not LOW:HIGH with low < high.
    """
    out = []
    for part in text.split(","):
        low, sep, high = part.strip().partition(":")
        try:
            pair = (float(low), float(high))
        except ValueError:
            sep = ""
        if not sep or not pair[0] < pair[1]:
            raise InvalidParameterError(
                f"{name} {text!r}: write LOW:HIGH (low < high), one per channel separated by "
                "commas, e.g. 0:5 or -1:1,0.5:2"
            )
        out.append(pair)
    return out
