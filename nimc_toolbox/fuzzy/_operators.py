"""Fuzzy set operations (§2.2), t-norms and t-conorms (eq 2.13, 2.15), implications (eq 2.4-2.8).

All operators are vectorised numpy functions of membership arrays in [0, 1] and
broadcast like numpy. Choices are enums, so a typo is an error, not a silent default.

Which aggregation goes with which implication (eq 2.14): the *conjunctive* readings
(mini 2.4, product 2.5, "Mamdani" rules) are combined by a t-conorm (max by default),
the *implicative* ones (max-min 2.6, Boolean 2.7, arithmetic 2.8) by a t-norm (min by
default). Combining implicative rules with max is degenerate: every rule that does not
fire gives 1 - 0 = 1 everywhere, so the union is the whole output universe.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from .._validation import check_choice

__all__ = [
    "Implication",
    "TConorm",
    "TNorm",
    "complement",
    "default_aggregation",
    "fuzzy_and",
    "fuzzy_or",
    "implication",
    "t_conorm",
    "t_norm",
]


class TNorm(str, Enum):
    """Fuzzy intersections (eq 2.13)."""

    MIN = "min"
    """min(a, b), Zadeh's intersection."""
    PRODUCT = "product"
    """a b, the algebraic product."""
    BOUNDED = "bounded"
    """max(0, a + b - 1), the bounded product."""


class TConorm(str, Enum):
    """Fuzzy unions (eq 2.15)."""

    MAX = "max"
    """max(a, b), Zadeh's union."""
    ALGEBRAIC_SUM = "algebraic_sum"
    """a + b - a b."""
    BOUNDED = "bounded"
    """min(1, a + b), the bounded sum."""


class Implication(str, Enum):
    """Fuzzy implications, mu_{A -> B}(x, y) as a function of a = mu_A(x), b = mu_B(y)."""

    MINI = "mini"
    """min(a, b) (eq 2.4, Mamdani)."""
    PRODUCT = "product"
    """a b (eq 2.5, Larsen)."""
    MAX_MIN = "max_min"
    """max(min(a, b), 1 - a) (eq 2.6, Zadeh)."""
    BOOLEAN = "boolean"
    """max(b, 1 - a) (eq 2.7, Kleene-Dienes)."""
    ARITHMETIC = "arithmetic"
    """min(1, 1 - a + b) (eq 2.8, Lukasiewicz)."""

    @property
    def conjunctive(self) -> bool:
        """True for mini and product: rules are combined by a t-conorm."""
        return self in (Implication.MINI, Implication.PRODUCT)


def complement(a: np.ndarray) -> np.ndarray:
    """Zadeh's complement 1 - a (§2.2).

    Parameters
    ----------
    a : array_like of any shape
        Memberships in [0, 1].

    Returns
    -------
    numpy.ndarray of the shape of ``a``
    """
    return 1.0 - np.asarray(a, dtype=float)


def t_norm(a: np.ndarray, b: np.ndarray, kind: TNorm | str = TNorm.MIN) -> np.ndarray:
    """Intersection of memberships ``a`` and ``b`` (eq 2.13).

    Parameters
    ----------
    a, b : array_like
        Memberships in [0, 1]; they broadcast like numpy.
    kind : TNorm or str, default "min"
        The t-norm: "min", "product" or "bounded".

    Returns
    -------
    numpy.ndarray of the broadcast shape of ``a`` and ``b``

    Raises
    ------
    InvalidParameterError
        If ``kind`` is not one of the choices.
    """
    kind = check_choice(TNorm, kind, "kind")
    if kind is TNorm.MIN:
        return np.minimum(a, b)
    if kind is TNorm.PRODUCT:
        return np.multiply(a, b)
    return np.maximum(0.0, np.add(a, b) - 1.0)


def t_conorm(a: np.ndarray, b: np.ndarray, kind: TConorm | str = TConorm.MAX) -> np.ndarray:
    """Union of memberships ``a`` and ``b`` (eq 2.15).

    Parameters
    ----------
    a, b : array_like
        Memberships in [0, 1]; they broadcast like numpy.
    kind : TConorm or str, default "max"
        The t-conorm: "max", "algebraic_sum" or "bounded".

    Returns
    -------
    numpy.ndarray of the broadcast shape of ``a`` and ``b``

    Raises
    ------
    InvalidParameterError
        If ``kind`` is not one of the choices.
    """
    kind = check_choice(TConorm, kind, "kind")
    if kind is TConorm.MAX:
        return np.maximum(a, b)
    if kind is TConorm.ALGEBRAIC_SUM:
        return np.add(a, b) - np.multiply(a, b)
    return np.minimum(1.0, np.add(a, b))


def fuzzy_and(memberships: np.ndarray, axis: int, kind: TNorm | str = TNorm.MIN) -> np.ndarray:
    """Reduce along ``axis`` with a t-norm (premise "and", eq 2.9 for min, 2.10 for product).

    Parameters
    ----------
    memberships : array_like
        Memberships in [0, 1].
    axis : int
        The axis combined by "and".
    kind : TNorm or str, default "min"
        The t-norm: "min", "product" or "bounded".

    Returns
    -------
    numpy.ndarray
        The shape of ``memberships`` without ``axis``.

    Raises
    ------
    InvalidParameterError
        If ``kind`` is not one of the choices.
    """
    kind = check_choice(TNorm, kind, "kind")
    m = np.asarray(memberships, dtype=float)
    if kind is TNorm.MIN:
        return m.min(axis=axis)
    if kind is TNorm.PRODUCT:
        return m.prod(axis=axis)
    # bounded product is associative: max(0, sum - (k - 1))
    return np.maximum(0.0, m.sum(axis=axis) - (m.shape[axis] - 1))


def fuzzy_or(memberships: np.ndarray, axis: int, kind: TConorm | str = TConorm.MAX) -> np.ndarray:
    """Reduce along ``axis`` with a t-conorm (rule aggregation, eq 2.14).

    Parameters
    ----------
    memberships : array_like
        Memberships in [0, 1].
    axis : int
        The axis combined by "or".
    kind : TConorm or str, default "max"
        The t-conorm: "max", "algebraic_sum" or "bounded".

    Returns
    -------
    numpy.ndarray
        The shape of ``memberships`` without ``axis``.

    Raises
    ------
    InvalidParameterError
        If ``kind`` is not one of the choices.
    """
    kind = check_choice(TConorm, kind, "kind")
    m = np.asarray(memberships, dtype=float)
    if kind is TConorm.MAX:
        return m.max(axis=axis)
    if kind is TConorm.ALGEBRAIC_SUM:
        return 1.0 - np.prod(1.0 - m, axis=axis)
    return np.minimum(1.0, m.sum(axis=axis))


def implication(a: np.ndarray, b: np.ndarray, kind: Implication | str) -> np.ndarray:
    """Compute mu_{A -> B} from premise degree ``a`` and consequent membership ``b`` (eq 2.4-2.8).

    Parameters
    ----------
    a : array_like
        Degree of the premise, in [0, 1].
    b : array_like
        Membership of the consequent, in [0, 1]; broadcasts with ``a``.
    kind : Implication or str
        "mini", "product", "max_min", "boolean" or "arithmetic".

    Returns
    -------
    numpy.ndarray of the broadcast shape of ``a`` and ``b``

    Raises
    ------
    InvalidParameterError
        If ``kind`` is not one of the choices.
    """
    kind = check_choice(Implication, kind, "kind")
    if kind is Implication.MINI:
        return np.minimum(a, b)
    if kind is Implication.PRODUCT:
        return np.multiply(a, b)
    if kind is Implication.MAX_MIN:
        return np.maximum(np.minimum(a, b), 1.0 - np.asarray(a))
    if kind is Implication.BOOLEAN:
        return np.maximum(b, 1.0 - np.asarray(a))
    return np.minimum(1.0, 1.0 - np.asarray(a) + b)


def default_aggregation(kind: Implication | str) -> TConorm | TNorm:
    """Max for the conjunctive implications (2.4, 2.5), min for the implicative ones (2.6-2.8).

    Parameters
    ----------
    kind : Implication or str
        The implication of the rules.

    Returns
    -------
    TConorm or TNorm
        ``TConorm.MAX`` or ``TNorm.MIN``.

    Raises
    ------
    InvalidParameterError
        If ``kind`` is not one of the choices.
    """
    return TConorm.MAX if check_choice(Implication, kind, "kind").conjunctive else TNorm.MIN
