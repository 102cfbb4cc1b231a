"""fuzzylite's t-norms, s-norms and hedges, by their fuzzylite names (vectorised numpy).

The formulas are fuzzylite 8's. MATLAB's names map onto them: ``min``, ``prod``
(t-norms), ``max``, ``probor`` (AlgebraicSum), ``sum`` (UnboundedSum: MATLAB adds the
rule outputs without a bound).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["HEDGES", "SNORMS", "TNORMS"]

Norm = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _hamacher_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    s = a + b
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s != 0.0, a * b / (s - a * b), 0.0)


def _hamacher_sum(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    p = a * b
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p != 1.0, (a + b - 2.0 * p) / (1.0 - p), 1.0)


#: fuzzylite t-norm name -> function.
TNORMS: dict[str, Norm] = {
    "Minimum": np.minimum,
    "AlgebraicProduct": np.multiply,
    "BoundedDifference": lambda a, b: np.maximum(0.0, a + b - 1.0),
    "DrasticProduct": lambda a, b: np.where(np.maximum(a, b) == 1.0, np.minimum(a, b), 0.0),
    "EinsteinProduct": lambda a, b: a * b / (2.0 - (a + b - a * b)),
    "HamacherProduct": _hamacher_product,
    "NilpotentMinimum": lambda a, b: np.where(a + b > 1.0, np.minimum(a, b), 0.0),
}

#: fuzzylite s-norm name -> function.
SNORMS: dict[str, Norm] = {
    "Maximum": np.maximum,
    "AlgebraicSum": lambda a, b: a + b - a * b,
    "BoundedSum": lambda a, b: np.minimum(1.0, a + b),
    "DrasticSum": lambda a, b: np.where(np.minimum(a, b) == 0.0, np.maximum(a, b), 1.0),
    "EinsteinSum": lambda a, b: (a + b) / (1.0 + a * b),
    "HamacherSum": _hamacher_sum,
    "NilpotentMaximum": lambda a, b: np.where(a + b < 1.0, np.maximum(a, b), 1.0),
    "NormalizedSum": lambda a, b: (a + b) / np.maximum(1.0, a + b),
    "UnboundedSum": np.add,
}


def _seldom(x: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.where(x <= 0.5, np.sqrt(0.5 * x), 1.0 - np.sqrt(0.5 * (1.0 - x)))


#: fuzzylite hedge name -> function of a membership (``any`` is one everywhere).
HEDGES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "not": lambda x: 1.0 - x,
    "very": lambda x: x**2,
    "somewhat": np.sqrt,
    "seldom": _seldom,
    "extremely": lambda x: np.where(x <= 0.5, 2.0 * x**2, 1.0 - 2.0 * (1.0 - x) ** 2),
    "any": lambda x: np.ones_like(x),
}
