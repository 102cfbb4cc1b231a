"""Every membership function of MATLAB's Fuzzy Logic Toolbox and of fuzzylite, as one term class.

:class:`ShapeTerm` holds a shape's name (fuzzylite's class name), its parameters in
fuzzylite's order and a height; :meth:`ShapeTerm.from_matlab` takes MATLAB's name and
parameter order (``'gaussmf', [sigma c]``). The formulas are fuzzylite 8's (which are
MATLAB's for the MATLAB shapes), so files evaluate as those engines do: vertices of
triangles and trapezoids are one, NaN inputs give NaN.

========================  ===================================  ===========================
fuzzylite                 parameters                           MATLAB
========================  ===================================  ===========================
``Triangle``              left, top, right                     ``trimf [a b c]``
``Trapezoid``             a, b, c, d                           ``trapmf [a b c d]``
``Gaussian``              mean, sd                             ``gaussmf [sd mean]``
``GaussianProduct``       mean_a, sd_a, mean_b, sd_b           ``gauss2mf [sd1 c1 sd2 c2]``
``Bell``                  centre, width, slope                 ``gbellmf [a b c]``
``Sigmoid``               inflection, slope                    ``sigmf [a c]``
``SigmoidDifference``     left, rising, falling, right         ``dsigmf [a1 c1 a2 c2]``
``SigmoidProduct``        left, rising, falling, right         ``psigmf [a1 c1 a2 c2]``
``SShape``, ``ZShape``    start, end                           ``smf``, ``zmf [a b]``
``PiShape``               bottom-left, top-left, top-right,    ``pimf [a b c d]``
                          bottom-right
``Ramp``, ``Rectangle``,  start, end (Concave: inflection,     ``rampmf``, ``rectmf``,
``Concave``, ``Binary``,  end; Binary: start, direction)       ``concavemf``, ``binarymf``
``SemiEllipse``, ``Arc``
``Cosine``, ``Spike``     centre, width                        ``cosinemf``, ``spikemf``
``Discrete``              x1 y1 x2 y2 ... (linear between)     ``discretemf``
``Constant``              value (membership = value)           ``constant`` (Sugeno)
========================  ===================================  ===========================

Every shape but ``Constant`` takes an optional height (the last parameter in ``.fll``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import InvalidParameterError

__all__ = ["MATLAB_SHAPES", "SHAPES", "ShapeTerm"]

Kernel = Callable[..., np.ndarray]


def _nan_of(x: np.ndarray) -> np.ndarray:
    return np.where(np.isnan(x), np.nan, 1.0)


def _triangle(x: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(
            (x < a) | (x > c),
            0.0,
            np.where(
                (x == b) | ((a == -math.inf) & (x < b)) | ((c == math.inf) & (x > b)),
                1.0,
                np.where(x < b, (x - a) / (b - a), np.where(x > b, (c - x) / (c - b), np.nan)),
            ),
        )


def _trapezoid(x: np.ndarray, a: float, b: float, c: float, d: float) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(
            (x < a) | (x > d),
            0.0,
            np.where(
                ((b <= x) & (x <= c)) | ((a == -math.inf) & (x < b)) | ((d == math.inf) & (x > c)),
                1.0,
                np.where(x < b, (x - a) / (b - a), np.where(x > c, (d - x) / (d - c), np.nan)),
            ),
        )


def _gaussian(x: np.ndarray, m: float, sd: float) -> np.ndarray:
    return np.exp(-np.square(x - m) / (2.0 * sd**2))


def _gaussian_product(x: np.ndarray, ma: float, sa: float, mb: float, sb: float) -> np.ndarray:
    a = np.where(x < ma, _gaussian(x, ma, sa), 1.0)
    b = np.where(x > mb, _gaussian(x, mb, sb), 1.0)
    return a * b


def _bell(x: np.ndarray, c: float, w: float, s: float) -> np.ndarray:
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.power(np.abs((x - c) / w), 2.0 * s))


def _sigmoid(x: np.ndarray, i: float, s: float) -> np.ndarray:
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.exp(-s * (x - i)))


def _sigmoid_difference(x: np.ndarray, left: float, r: float, f: float, right: float) -> np.ndarray:
    return np.abs(_sigmoid(x, left, r) - _sigmoid(x, right, f))


def _sigmoid_product(x: np.ndarray, left: float, r: float, f: float, right: float) -> np.ndarray:
    return _sigmoid(x, left, r) * _sigmoid(x, right, f)


def _s_shape(x: np.ndarray, s: float, e: float) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(
            x <= s,
            0.0,
            np.where(
                x <= 0.5 * (s + e),
                2.0 * np.square((x - s) / (e - s)),
                np.where(x < e, 1.0 - 2.0 * np.square((x - e) / (e - s)), 1.0),
            ),
        )


def _z_shape(x: np.ndarray, s: float, e: float) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(
            x <= s,
            1.0,
            np.where(
                x < 0.5 * (s + e),
                1.0 - 2.0 * np.square((x - s) / (e - s)),
                np.where(x < e, 2.0 * np.square((x - e) / (e - s)), 0.0),
            ),
        )


def _pi_shape(x: np.ndarray, bl: float, tl: float, tr: float, br: float) -> np.ndarray:
    return _s_shape(x, bl, tl) * _z_shape(x, tr, br)


def _ramp(x: np.ndarray, s: float, e: float) -> np.ndarray:
    inc, dec = s < e, s > e
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.where(
            inc & (e > x) & (x > s),
            (x - s) / (e - s),
            np.where(
                dec & (e < x) & (x < s),
                (s - x) / (s - e),
                (inc & (x >= e)) | (dec & (x <= e)),
            ),
        )
    return np.where(inc == dec, np.nan, 1.0) * y


def _rectangle(x: np.ndarray, s: float, e: float) -> np.ndarray:
    lo, hi = min(s, e), max(s, e)
    return ((lo <= x) & (x <= hi)).astype(float)


def _cosine(x: np.ndarray, c: float, w: float) -> np.ndarray:
    within = (x >= c - 0.5 * w) & (x <= c + 0.5 * w)
    return np.where(np.isfinite(x) & within, 0.5 * (1.0 + np.cos(2.0 / w * np.pi * (x - c))), 0.0)


def _concave(x: np.ndarray, i: float, e: float) -> np.ndarray:
    inc, dec = (i <= e) & (x < e), (i >= e) & (x > e)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(
            inc, (e - i) / (2.0 * e - i - x), np.where(dec, (i - e) / (i - 2.0 * e + x), 1.0)
        )


def _spike(x: np.ndarray, c: float, w: float) -> np.ndarray:
    return np.exp(-np.abs(10.0 / w * (x - c)))


def _binary(x: np.ndarray, s: float, d: float) -> np.ndarray:
    return np.where(((d > s) & (x >= s)) | ((d < s) & (x <= s)), 1.0, 0.0)


def _semi_ellipse(x: np.ndarray, s: float, e: float) -> np.ndarray:
    lo, hi = min(s, e), max(s, e)
    r = (hi - lo) / 2
    c = lo + r
    with np.errstate(invalid="ignore"):
        return np.where((x >= lo) & (x <= hi), np.sqrt(r**2 - np.square(x - c)) / r, 0.0)


def _arc(x: np.ndarray, s: float, e: float) -> np.ndarray:
    r = e - s
    c = s + r
    left, right = s > e, s < e
    inside = (left & (c <= x) & (x <= s)) | (right & (s <= x) & (x <= c))
    with np.errstate(invalid="ignore"):
        arc = np.sqrt(r**2 - np.square(x - c)) / abs(r)
    return np.where(inside, arc, ((left & (x < e)) | (right & (x > e))).astype(float))


#: fuzzylite class name -> (number of parameters, kernel).
SHAPES: dict[str, tuple[int, Kernel]] = {
    "Triangle": (3, _triangle),
    "Trapezoid": (4, _trapezoid),
    "Gaussian": (2, _gaussian),
    "GaussianProduct": (4, _gaussian_product),
    "Bell": (3, _bell),
    "Sigmoid": (2, _sigmoid),
    "SigmoidDifference": (4, _sigmoid_difference),
    "SigmoidProduct": (4, _sigmoid_product),
    "SShape": (2, _s_shape),
    "ZShape": (2, _z_shape),
    "PiShape": (4, _pi_shape),
    "Ramp": (2, _ramp),
    "Rectangle": (2, _rectangle),
    "Cosine": (2, _cosine),
    "Concave": (2, _concave),
    "Spike": (2, _spike),
    "Binary": (2, _binary),
    "SemiEllipse": (2, _semi_ellipse),
    "Arc": (2, _arc),
    "Discrete": (-1, np.interp),
    "Constant": (1, np.full_like),
}

#: MATLAB name -> (fuzzylite name, permutation of MATLAB's parameters into fuzzylite's order).
MATLAB_SHAPES: dict[str, tuple[str, tuple[int, ...] | None]] = {
    "trimf": ("Triangle", None),
    "trapmf": ("Trapezoid", None),
    "gaussmf": ("Gaussian", (1, 0)),
    "gauss2mf": ("GaussianProduct", (1, 0, 3, 2)),
    "gbellmf": ("Bell", (2, 0, 1)),
    "sigmf": ("Sigmoid", (1, 0)),
    "dsigmf": ("SigmoidDifference", (1, 0, 2, 3)),
    "psigmf": ("SigmoidProduct", (1, 0, 2, 3)),
    "smf": ("SShape", None),
    "zmf": ("ZShape", None),
    "pimf": ("PiShape", None),
    "rampmf": ("Ramp", None),
    "rectmf": ("Rectangle", None),
    "cosinemf": ("Cosine", None),
    "concavemf": ("Concave", None),
    "spikemf": ("Spike", None),
    "binarymf": ("Binary", None),
    "discretemf": ("Discrete", None),
    "constant": ("Constant", None),
}

_MONOTONIC = frozenset({"Ramp", "Sigmoid", "SShape", "ZShape", "Concave", "Arc"})


@dataclass(frozen=True)
class ShapeTerm:
    """A membership function of MATLAB's toolbox or fuzzylite (see the module's table).

    Parameters
    ----------
    kind : str
        fuzzylite's class name (``"Triangle"``, ``"ZShape"``, ...).
    params : sequence of float
        Its parameters in fuzzylite's order (``Discrete``: x1 y1 x2 y2 ..., the x
        increasing).
    height : float, default 1.0
        Scales the membership (fuzzylite's optional last parameter).

    Raises
    ------
    InvalidParameterError
        For an unknown kind, a wrong number of parameters, or parameters that are
        not numbers; the message names the kind.

    Examples
    --------
    >>> float(ShapeTerm.from_matlab("zmf", [1.0, 3.0])(2.0))
    0.5
    """

    kind: str
    params: tuple[float, ...]
    height: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in SHAPES:
            raise InvalidParameterError(
                f"unknown membership function {self.kind!r}; known: {sorted(SHAPES)}"
            )
        try:
            params = tuple(float(p) for p in self.params)
            height = float(self.height)
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"{self.kind} parameters must be numbers, got {self.params!r}"
            ) from None
        n = SHAPES[self.kind][0]
        if n >= 0 and len(params) != n:
            raise InvalidParameterError(
                f"{self.kind} takes {n} parameters, got {len(params)}: {list(params)}"
            )
        if n < 0 and (len(params) < 2 or len(params) % 2):
            raise InvalidParameterError(
                f"{self.kind} takes x y pairs (an even number >= 2), got {len(params)}"
            )
        if self.kind == "Discrete" and np.any(np.diff(params[0::2]) < 0):
            raise InvalidParameterError(f"Discrete x values must not decrease, got {params[0::2]}")
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "height", height)

    @classmethod
    def from_matlab(cls, name: str, params: Sequence[float]) -> ShapeTerm:
        """The term of a MATLAB membership function in MATLAB's parameter order.

        Parameters
        ----------
        name : str
            ``"trimf"``, ``"gaussmf"``, ``"zmf"``, ... (see the module's table).
        params : sequence of float
            MATLAB's parameter vector.

        Returns
        -------
        ShapeTerm

        Raises
        ------
        InvalidParameterError
            For a name MATLAB's toolbox and fuzzylite do not define, or the wrong
            number of parameters.
        """
        if name not in MATLAB_SHAPES:
            raise InvalidParameterError(
                f"unknown membership function {name!r}; known: {sorted(MATLAB_SHAPES)}"
            )
        kind, perm = MATLAB_SHAPES[name]
        p = list(params)
        n = SHAPES[kind][0]
        while n >= 0 and len(p) > n and p[-1] == 0.0:  # old FIS files pad with zeros
            p.pop()
        if perm is not None:
            if len(p) != len(perm):
                raise InvalidParameterError(
                    f"{name} takes {len(perm)} parameters, got {len(p)}: {p}"
                )
            p = [p[i] for i in perm]
        return cls(kind, tuple(p))

    def __call__(self, x: ArrayLike) -> np.ndarray:
        """Evaluate the membership of ``x``.

        Parameters
        ----------
        x : array_like of any shape
            Points of the universe.

        Returns
        -------
        numpy.ndarray of the shape of ``x``
            Memberships (in [0, height]; NaN where ``x`` is NaN).
        """
        x = np.asarray(x, dtype=float)
        if self.kind == "Constant":
            return np.full_like(x, self.params[0])
        if self.kind == "Discrete":
            return self.height * np.interp(x, self.params[0::2], self.params[1::2])
        return self.height * _nan_of(x) * SHAPES[self.kind][1](x, *self.params)

    @property
    def monotonic(self) -> bool:
        """Whether the shape is monotonic (a Tsukamoto consequent)."""
        return self.kind in _MONOTONIC

    def tsukamoto(self, y: ArrayLike) -> np.ndarray:
        """The point where a monotonic term reaches membership ``y`` (fuzzylite's formulas).

        Parameters
        ----------
        y : array_like of any shape
            Activation degrees.

        Returns
        -------
        numpy.ndarray of the shape of ``y``

        Raises
        ------
        InvalidParameterError
            If the shape is not monotonic.
        """
        y = np.asarray(y, dtype=float)
        h, p = self.height, self.params
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.kind == "Ramp":
                return p[0] + (p[1] - p[0]) * y / h
            if self.kind == "Sigmoid":
                return p[0] + np.log(h / y - 1.0) / -p[1]
            if self.kind == "SShape":
                s, e = p
                return np.where(
                    y <= h / 2.0,
                    s + (e - s) * np.sqrt(y / (2 * h)),
                    e - (e - s) * np.sqrt((h - y) / (2 * h)),
                )
            if self.kind == "ZShape":
                s, e = p
                return np.where(
                    y <= h / 2.0,
                    e - (e - s) * np.sqrt(y / (2 * h)),
                    s + (e - s) * np.sqrt((h - y) / (2 * h)),
                )
            if self.kind == "Concave":
                i, e = p
                return h * (i - e) / y + 2 * e - i
            if self.kind == "Arc":
                s, e = p
                r = e - s
                sign = -1 if s < e else 1
                return (s + r) + sign * np.sqrt(r**2 - np.square(y * r / h))
        raise InvalidParameterError(f"a {self.kind} term is not monotonic: no Tsukamoto inverse")

    @property
    def peak(self) -> float:
        """A point of largest membership (used by centre-average defuzzification)."""
        p, k = self.params, self.kind
        if k in ("Triangle", "Bell", "Gaussian", "Cosine", "Spike"):
            return p[1] if k == "Triangle" else p[0]
        if k in ("Trapezoid", "PiShape"):
            return 0.5 * (p[1] + p[2])
        if k in ("GaussianProduct",):
            return 0.5 * (p[0] + p[2])
        if k in ("SigmoidDifference", "SigmoidProduct", "Rectangle", "SemiEllipse"):
            return 0.5 * (p[0] + p[-1])
        if k == "Sigmoid":
            return p[0] + math.log(99.0) / p[1]
        if k == "Discrete":
            return p[0::2][int(np.argmax(p[1::2]))]
        if k in ("SShape", "Ramp", "Concave", "Arc"):
            return p[1]
        return p[0]  # ZShape (start), Binary (start), Constant (value)
