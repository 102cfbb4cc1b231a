"""Membership functions (§2.3.3): pure vectorised kernels and frozen parameter classes.

The kernels (:func:`gaussian`, :func:`triangular`, ...) take an array ``x`` of any
shape and return memberships of the same shape in [0, 1]. The classes
(:class:`Gaussian`, :class:`Triangular`, ...) hold validated parameters and call
the kernels; they are what linguistic terms and Mamdani systems are built from.

Conventions at the edges of eq 2.17/2.18: a triangle or trapezoid has membership
one on its peak or plateau even when it is degenerate (``a == b`` makes a left
shoulder, ``c == d`` a right one), so a shoulder term at the end of a universe
reaches one there; the printed equations would give zero at ``x == a == b``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from .._validation import check_real
from ..exceptions import InvalidParameterError

__all__ = [
    "Gaussian",
    "GeneralizedBell",
    "MembershipFunction",
    "Sigmoid",
    "Trapezoidal",
    "Triangular",
    "gaussian",
    "generalized_bell",
    "sigmoid",
    "trapezoidal",
    "triangular",
]


def gaussian(x: ArrayLike, c: float, sigma: float) -> np.ndarray:
    """Gaussian membership of eq 2.16, ``exp(-((x - c) / sigma)**2)``.

    Note the seed's form has no factor 1/2: ``sigma`` here is sqrt(2) times the
    standard deviation of the bell.

    Parameters
    ----------
    x : array_like of any shape
    c : float
        Centre (membership one).
    sigma : float
        Width, > 0.

    Returns
    -------
    numpy.ndarray of the shape of ``x``
    """
    z = (np.asarray(x, dtype=float) - c) / sigma
    return np.exp(-(z * z))


def _rising(x: np.ndarray, a: float, b: float) -> np.ndarray:
    """Left edge: 0 up to ``a``, linear to 1 at ``b``, 1 beyond (a step at ``b`` if a == b)."""
    if b > a:
        with np.errstate(over="ignore", invalid="ignore"):  # the unused branch may overflow
            return np.where(x >= b, 1.0, (x - a) / (b - a))
    return np.where(x >= b, 1.0, 0.0)


def _falling(x: np.ndarray, c: float, d: float) -> np.ndarray:
    """Right edge: 1 up to ``c``, linear to 0 at ``d``, 0 beyond (a step at ``c`` if c == d)."""
    if d > c:
        with np.errstate(over="ignore", invalid="ignore"):
            return np.where(x <= c, 1.0, (d - x) / (d - c))
    return np.where(x <= c, 1.0, 0.0)


def triangular(x: ArrayLike, a: float, b: float, c: float) -> np.ndarray:
    """Triangular membership of eq 2.17 with feet ``a``, ``c`` and peak ``b`` (a <= b <= c).

    Parameters
    ----------
    x : array_like of any shape
    a, b, c : float
        Left foot, peak, right foot.

    Returns
    -------
    numpy.ndarray of the shape of ``x``
    """
    return trapezoidal(x, a, b, b, c)


def trapezoidal(x: ArrayLike, a: float, b: float, c: float, d: float) -> np.ndarray:
    """Trapezoidal membership of eq 2.18: feet ``a``, ``d``, plateau [b, c] (a <= b <= c <= d).

    Parameters
    ----------
    x : array_like of any shape
    a, b, c, d : float
        Left foot, start and end of the plateau, right foot.

    Returns
    -------
    numpy.ndarray of the shape of ``x``
    """
    x = np.asarray(x, dtype=float)
    return np.clip(np.minimum(_rising(x, a, b), _falling(x, c, d)), 0.0, 1.0)


def generalized_bell(x: ArrayLike, a: float, b: float, c: float) -> np.ndarray:
    """Generalised bell ``1 / (1 + |(x - c) / a|**(2 b))`` (width a > 0, slope b > 0, centre c).

    Parameters
    ----------
    x : array_like of any shape
    a, b, c : float
        Width (> 0), slope (> 0) and centre.

    Returns
    -------
    numpy.ndarray of the shape of ``x``
    """
    z = np.abs((np.asarray(x, dtype=float) - c) / a)
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + z ** (2.0 * b))


def sigmoid(x: ArrayLike, a: float, c: float) -> np.ndarray:
    """Sigmoid ``1 / (1 + exp(-a (x - c)))``: opens right for ``a > 0``, left for ``a < 0``.

    Parameters
    ----------
    x : array_like of any shape
    a : float
        Slope at the crossover, non-zero.
    c : float
        Crossover point (membership 1/2).

    Returns
    -------
    numpy.ndarray of the shape of ``x``
    """
    t = -a * (np.asarray(x, dtype=float) - c)
    # exp overflows to inf for very negative memberships; 1/(1+inf) = 0 is the right limit.
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.exp(t))


@runtime_checkable
class MembershipFunction(Protocol):
    """What a fuzzy term needs: a vectorised call and its peak (used by centre-average)."""

    def __call__(self, x: ArrayLike) -> np.ndarray:
        """Evaluate the membership of ``x``.

        Parameters
        ----------
        x : array_like of any shape
            Points of the universe.

        Returns
        -------
        numpy.ndarray of the shape of ``x``
            Memberships in [0, 1].
        """
        ...

    @property
    def peak(self) -> float:
        """A point of membership one (or close to it), used by centre-average defuzzification."""
        ...


def _ordered(names: str, values: tuple[float, ...]) -> None:
    for (n0, v0), (n1, v1) in zip(
        zip(names, values, strict=True), zip(names[1:], values[1:], strict=True), strict=False
    ):
        if v0 > v1:
            raise InvalidParameterError(
                f"membership parameters must satisfy {' <= '.join(names)}; "
                f"got {n0}={v0!r} > {n1}={v1!r}"
            )


@dataclass(frozen=True)
class Gaussian:
    """Gaussian term of eq 2.16 (see :func:`gaussian`).

    Parameters
    ----------
    c : float
        Centre (membership one).
    sigma : float
        Width, > 0 (sqrt(2) times the standard deviation).

    Raises
    ------
    InvalidParameterError
        If a parameter is not a real number or ``sigma <= 0``.
    NonFiniteError
        If a parameter is NaN or infinite.
    """

    c: float
    sigma: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "c", check_real(self.c, "c"))
        object.__setattr__(self, "sigma", check_real(self.sigma, "sigma", gt=0.0))

    def __call__(self, x: ArrayLike) -> np.ndarray:
        """Evaluate the membership of ``x``.

        Parameters
        ----------
        x : array_like of any shape
            Points of the universe.

        Returns
        -------
        numpy.ndarray of the shape of ``x``
            Memberships in [0, 1].
        """
        return gaussian(x, self.c, self.sigma)

    @property
    def peak(self) -> float:
        """The centre ``c``."""
        return self.c


@dataclass(frozen=True)
class Triangular:
    """Triangular term of eq 2.17 (see :func:`triangular`).

    Parameters
    ----------
    a, b, c : float
        Left foot, peak, right foot, with ``a <= b <= c`` and ``a < c``.

    Raises
    ------
    InvalidParameterError
        If a parameter is not a real number, or they are out of order or ``a == c``.
    NonFiniteError
        If a parameter is NaN or infinite.
    """

    a: float
    b: float
    c: float

    def __post_init__(self) -> None:
        vals = tuple(check_real(getattr(self, n), n) for n in "abc")
        _ordered("abc", vals)
        if vals[0] == vals[2]:
            raise InvalidParameterError(f"a triangle needs a < c, got a = c = {vals[0]!r}")
        for n, v in zip("abc", vals, strict=True):
            object.__setattr__(self, n, v)

    def __call__(self, x: ArrayLike) -> np.ndarray:
        """Evaluate the membership of ``x``.

        Parameters
        ----------
        x : array_like of any shape
            Points of the universe.

        Returns
        -------
        numpy.ndarray of the shape of ``x``
            Memberships in [0, 1].
        """
        return triangular(x, self.a, self.b, self.c)

    @property
    def peak(self) -> float:
        """The peak ``b``."""
        return self.b


@dataclass(frozen=True)
class Trapezoidal:
    """Trapezoidal term of eq 2.18 (see :func:`trapezoidal`); its peak is the plateau's middle.

    Parameters
    ----------
    a, b, c, d : float
        Left foot, plateau [b, c], right foot, with ``a <= b <= c <= d`` and ``a < d``.

    Raises
    ------
    InvalidParameterError
        If a parameter is not a real number, or they are out of order or ``a == d``.
    NonFiniteError
        If a parameter is NaN or infinite.
    """

    a: float
    b: float
    c: float
    d: float

    def __post_init__(self) -> None:
        vals = tuple(check_real(getattr(self, n), n) for n in "abcd")
        _ordered("abcd", vals)
        if vals[0] == vals[3]:
            raise InvalidParameterError(f"a trapezoid needs a < d, got a = d = {vals[0]!r}")
        for n, v in zip("abcd", vals, strict=True):
            object.__setattr__(self, n, v)

    def __call__(self, x: ArrayLike) -> np.ndarray:
        """Evaluate the membership of ``x``.

        Parameters
        ----------
        x : array_like of any shape
            Points of the universe.

        Returns
        -------
        numpy.ndarray of the shape of ``x``
            Memberships in [0, 1].
        """
        return trapezoidal(x, self.a, self.b, self.c, self.d)

    @property
    def peak(self) -> float:
        """The middle of the plateau, ``(b + c) / 2``."""
        return 0.5 * (self.b + self.c)


@dataclass(frozen=True)
class GeneralizedBell:
    """Generalised bell term (see :func:`generalized_bell`).

    Parameters
    ----------
    a : float
        Width, > 0.
    b : float
        Slope, > 0.
    c : float
        Centre (membership one).

    Raises
    ------
    InvalidParameterError
        If a parameter is not a real number, or ``a`` or ``b`` is not positive.
    NonFiniteError
        If a parameter is NaN or infinite.
    """

    a: float
    b: float
    c: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", check_real(self.a, "a", gt=0.0))
        object.__setattr__(self, "b", check_real(self.b, "b", gt=0.0))
        object.__setattr__(self, "c", check_real(self.c, "c"))

    def __call__(self, x: ArrayLike) -> np.ndarray:
        """Evaluate the membership of ``x``.

        Parameters
        ----------
        x : array_like of any shape
            Points of the universe.

        Returns
        -------
        numpy.ndarray of the shape of ``x``
            Memberships in [0, 1].
        """
        return generalized_bell(x, self.a, self.b, self.c)

    @property
    def peak(self) -> float:
        """The centre ``c``."""
        return self.c


@dataclass(frozen=True)
class Sigmoid:
    """Sigmoid term (see :func:`sigmoid`); its peak is taken where it reaches 0.99.

    Parameters
    ----------
    a : float
        Slope at the crossover, non-zero (> 0 opens right, < 0 left).
    c : float
        Crossover point (membership 1/2).

    Raises
    ------
    InvalidParameterError
        If a parameter is not a real number or ``a == 0``.
    NonFiniteError
        If a parameter is NaN or infinite.
    """

    a: float
    c: float

    def __post_init__(self) -> None:
        a = check_real(self.a, "a")
        if a == 0.0:
            raise InvalidParameterError("a (the sigmoid's slope) must be non-zero, got 0.0")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "c", check_real(self.c, "c"))

    def __call__(self, x: ArrayLike) -> np.ndarray:
        """Evaluate the membership of ``x``.

        Parameters
        ----------
        x : array_like of any shape
            Points of the universe.

        Returns
        -------
        numpy.ndarray of the shape of ``x``
            Memberships in [0, 1].
        """
        return sigmoid(x, self.a, self.c)

    @property
    def peak(self) -> float:
        """The point ``c + ln(99) / a`` where the sigmoid reaches 0.99."""
        return self.c + np.log(99.0) / self.a
