"""Mamdani inference with fewer and smaller array operations, the same floats.

Two kernels behind :class:`~nimc_toolbox.fuzzy.MamdaniSystem` (eq 2.9-2.14), each
taking the place of a step of the general path only where it gives the same floats:

* :func:`batch_firing`, the premise degrees of many points (eq 2.9 min, eq 2.10
  product): each input's memberships gathered once per rule and combined input by
  input, instead of a ``(n, rules, inputs)`` array of ones filled in and reduced. Min
  is exact in any order; the product is taken for at most two inputs, where the
  general path's reduction is the same single multiplication (``1 * m`` for a
  don't-care input is exact too).
* :func:`merged_max_set`, the aggregated output set ``B(y) = max_l I(a_l, G_l(y))``
  for the mini (eq 2.4) and product (eq 2.5) implications under max aggregation, with
  the rules that share a consequent merged first (as the general path does). A
  consequent is zero outside its support and ``I(a, 0) = 0`` for both implications,
  so only the support of each output term is visited, in blocks of rows that stay in
  cache, instead of an ``(n, terms, grid)`` array. Each grid value is the same single
  ``min`` or product of the same operands and max is exact, so ``B`` is the general
  path's bit for bit, and the defuzzifier (same array shapes, same BLAS calls) gives
  the same outputs.

Measured on the 7 x 7 PD table (``benchmarks/bench_mamdani.py``, 10,000 points, mini
and centroid): see ``benchmarks/README.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._mamdani_point import PointPlan, point_firing, point_memberships
from ._operators import TNorm

__all__ = [
    "FiringPlan",
    "MaxSetPlan",
    "PointSetPlan",
    "batch_firing",
    "firing_plan",
    "max_set_plan",
    "merged_degrees",
    "merged_max_set",
    "point_output_set",
    "point_set_plan",
    "supports",
]

_ROWS = 512
"""Rows of ``B`` built at once (512 x 201 floats: 0.8 MB)."""


@dataclass(frozen=True)
class FiringPlan:
    """What :func:`batch_firing` needs.

    Attributes
    ----------
    columns : list of (numpy.ndarray of int or None)
        Per input, the membership column of each rule's clause (``n_terms`` of that
        input, a column of ones, for a don't-care); None for an input in no premise.
    padded : list of bool
        Per input: whether a column of ones is appended (some rule leaves it out).
    weights : numpy.ndarray of shape (n_rules,)
    product : bool
        True for the product t-norm, False for min.
    """

    columns: list[np.ndarray | None]
    padded: list[bool]
    weights: np.ndarray
    product: bool


def firing_plan(term_idx: np.ndarray, n_terms: list[int], weights: np.ndarray, and_method: TNorm):
    """The plan of :func:`batch_firing`, or None where the general path must run.

    Parameters
    ----------
    term_idx : numpy.ndarray of int, shape (n_rules, n_inputs)
        The term of each input in each rule's premise (-1: not in the premise).
    n_terms : list of int
        The number of terms of each input.
    weights : numpy.ndarray of shape (n_rules,)
    and_method : TNorm

    Returns
    -------
    FiringPlan or None
        None for the bounded t-norm, and for the product over more than two inputs
        (a longer reduction need not multiply in input order).
    """
    if and_method is TNorm.MIN:
        product = False
    elif and_method is TNorm.PRODUCT and term_idx.shape[1] <= 2:
        product = True
    else:
        return None
    columns: list[np.ndarray | None] = []
    padded = []
    for i, n in enumerate(n_terms):
        col = term_idx[:, i]
        if (col < 0).all():
            columns.append(None)
            padded.append(False)
            continue
        padded.append(bool((col < 0).any()))
        columns.append(np.where(col < 0, n, col).astype(np.intp))
    return FiringPlan(columns, padded, np.asarray(weights, dtype=float), product)


def batch_firing(plan: FiringPlan, memberships: list, X: np.ndarray) -> np.ndarray:
    """Premise degrees times rule weights of many points (``MamdaniSystem.firing``).

    Parameters
    ----------
    plan : FiringPlan
    memberships : list of callable
        Per input, ``x (n,) -> (n, n_terms)`` (``LinguisticVariable.memberships``).
    X : numpy.ndarray of shape (n_samples, n_inputs)
        Finite input points.

    Returns
    -------
    numpy.ndarray of shape (n_samples, n_rules)
    """
    n = X.shape[0]
    deg = None
    for i, (cols, pad, mf) in enumerate(zip(plan.columns, plan.padded, memberships, strict=True)):
        if cols is None:
            continue
        m = mf(X[:, i])
        if pad:
            m = np.concatenate([m, np.ones((n, 1))], axis=1)
        g = m[:, cols]
        if deg is None:
            deg = g
        elif plan.product:
            deg = np.multiply(deg, g, out=deg)
        else:
            deg = np.minimum(deg, g, out=deg)
    if deg is None:  # every rule without a clause: degree one
        deg = np.ones((n, plan.weights.size))
    return deg * plan.weights


def supports(G: np.ndarray) -> list[tuple[int, int]]:
    """Per output term, the grid slice ``[lo, hi)`` outside which its membership is zero.

    Parameters
    ----------
    G : numpy.ndarray of shape (n_terms, resolution)
        The terms' memberships on the output grid.

    Returns
    -------
    list of (int, int)
        ``(0, 0)`` for a term that is zero on the whole grid.
    """
    out = []
    for row in G:
        nz = np.flatnonzero(row)
        out.append((int(nz[0]), int(nz[-1]) + 1) if nz.size else (0, 0))
    return out


@dataclass(frozen=True)
class MaxSetPlan:
    """What :func:`merged_degrees` and :func:`merged_max_set` need.

    Attributes
    ----------
    groups : list of numpy.ndarray of int
        Per concluded output term (in the order of ``G``), the rules concluding it.
    G : numpy.ndarray of shape (n_terms, resolution)
        Those terms' memberships on the output grid.
    spans : list of (int, int)
        :func:`supports` of ``G``.
    product : bool
        True for the product implication (eq 2.5), False for mini (eq 2.4).
    """

    groups: list[np.ndarray]
    G: np.ndarray
    spans: list[tuple[int, int]]
    product: bool


def max_set_plan(order: np.ndarray, starts: np.ndarray, G: np.ndarray, product: bool):
    """The :class:`MaxSetPlan` of rules sorted by consequent (``order``, group ``starts``)."""
    groups = np.split(np.asarray(order, dtype=np.intp), np.asarray(starts)[1:])
    return MaxSetPlan(groups, G, supports(G), product)


def merged_degrees(a: np.ndarray, groups: list[np.ndarray]) -> np.ndarray:
    """The max of the degrees of the rules sharing a consequent, column by column.

    The values of ``np.maximum.reduceat(a[:, order], starts, axis=1)`` (max is exact),
    without its slow reduction across a row.

    Parameters
    ----------
    a : numpy.ndarray of shape (n_samples, n_rules)
    groups : list of numpy.ndarray of int

    Returns
    -------
    numpy.ndarray of shape (n_samples, len(groups))
    """
    out = np.empty((a.shape[0], len(groups)))
    for g, rules in enumerate(groups):
        col = a[:, rules[0]].copy()
        for r in rules[1:]:
            np.maximum(col, a[:, r], out=col)
        out[:, g] = col
    return out


def merged_max_set(
    merged: np.ndarray, G: np.ndarray, spans: list[tuple[int, int]], product: bool
) -> np.ndarray:
    """``B(y) = max_k I(a_k, G_k(y))`` for the mini or product implication, on the grid.

    Parameters
    ----------
    merged : numpy.ndarray of shape (n_samples, n_terms)
        Degrees in [0, 1] of the output terms that some rule concludes (rules sharing
        a consequent merged by max).
    G : numpy.ndarray of shape (n_terms, resolution)
        Those terms' memberships on the grid.
    spans : list of (int, int)
        :func:`supports` of ``G``.
    product : bool
        True for the product implication (eq 2.5), False for mini (eq 2.4).

    Returns
    -------
    numpy.ndarray of shape (n_samples, resolution)
    """
    n = merged.shape[0]
    B = np.zeros((n, G.shape[1]))
    op = np.multiply if product else np.minimum
    for s in range(0, n, _ROWS):
        a, Bs = merged[s : s + _ROWS], B[s : s + _ROWS]
        for k, (lo, hi) in enumerate(spans):
            if hi > lo:
                part = op(a[:, k : k + 1], G[k, lo:hi])
                np.maximum(Bs[:, lo:hi], part, out=Bs[:, lo:hi])
    return B


@dataclass(frozen=True)
class PointSetPlan:
    """What :func:`point_output_set` needs (rules in the order of their consequents).

    Attributes
    ----------
    pairs : dict or None
        For a table of two-clause rules: ``(first, second) -> [(weight, group), ...]``,
        the rules with those two clauses (flat membership indices, ``first <
        second``) and the position of their consequent in ``G``; None for other rule
        bases.
    order : numpy.ndarray of int
        The rules sorted by consequent.
    starts : numpy.ndarray of int
        Where each consequent's rules start in that order.
    G : numpy.ndarray of shape (n_terms, resolution)
        The concluded terms on the output grid.
    product_and : bool
    product_implication : bool
    rows : tuple of numpy.ndarray
        The rows of ``G`` (views made once, not per call).
    """

    pairs: dict[tuple[int, int], list[tuple[float, int]]] | None
    order: np.ndarray
    starts: np.ndarray
    G: np.ndarray
    product_and: bool
    product_implication: bool
    rows: tuple[np.ndarray, ...]


def point_set_plan(
    point: PointPlan, order: np.ndarray, starts: np.ndarray, G: np.ndarray, product_imp: bool
) -> PointSetPlan:
    """The plan of :func:`point_output_set` from the one-point premise plan.

    Parameters
    ----------
    point : PointPlan
    order, starts : numpy.ndarray of int
        The rules sorted by consequent and where each consequent's group starts.
    G : numpy.ndarray of shape (n_terms, resolution)
    product_imp : bool
        True for the product implication, False for mini.

    Returns
    -------
    PointSetPlan
    """
    pairs = None
    if point.pairs is not None:
        group = np.zeros(len(order), dtype=int)
        group[order] = np.searchsorted(starts, np.arange(len(order)), side="right") - 1
        pairs = {}
        for f, s, w, g in zip(*point.pairs, group, strict=True):
            pairs.setdefault((int(f), int(s)), []).append((float(w), int(g)))
    return PointSetPlan(pairs, order, starts, G, point.product, product_imp, tuple(G))


def point_output_set(point: PointPlan, plan: PointSetPlan, x: list[float]) -> np.ndarray:
    """The aggregated output set at one point (``MamdaniSystem.output_set`` of one row).

    The premise degrees of :func:`~nimc_toolbox.fuzzy._mamdani_point.point_firing`
    (the same floats), merged by consequent and aggregated by max in whole-array calls
    of the concluded terms (the general path's operations on the same operands).

    Parameters
    ----------
    point : PointPlan
    plan : PointSetPlan
    x : list of float
        One finite value per input.

    Returns
    -------
    numpy.ndarray of shape (1, resolution)
    """
    if plan.pairs is not None:  # only rules with two non-zero clauses can fire
        m = point_memberships(point, x)
        nz = [i for i, v in enumerate(m) if v > 0.0]
        deg = [0.0] * plan.G.shape[0]
        for k, p in enumerate(nz):
            for q in nz[k + 1 :]:
                for w, g in plan.pairs.get((p, q), ()):
                    d = (m[p] * m[q] if plan.product_and else min(m[p], m[q])) * w
                    if d > deg[g]:
                        deg[g] = d
    else:
        a = np.asarray(point_firing(point, x), dtype=float)[plan.order]
        deg = np.maximum.reduceat(a, plan.starts).tolist()
    op = np.multiply if plan.product_implication else np.minimum
    B = None
    for d, g in zip(deg, plan.rows, strict=True):
        if d > 0.0:  # I(0, G) = 0 adds nothing to the max
            part = op(d, g)
            B = part if B is None else np.maximum(B, part, out=part)
    return (np.zeros(plan.G.shape[1]) if B is None else B)[None, :]
