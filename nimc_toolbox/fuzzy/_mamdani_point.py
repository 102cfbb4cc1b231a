"""One point of a Mamdani system in Python floats: the premise degrees without numpy.

A controller evaluates its rule base at one point per sample. There the vectorised
path of :meth:`~nimc_toolbox.fuzzy.MamdaniSystem.firing` costs more in the calls of
a dozen small array operations than in arithmetic. For term sets of triangles and
trapezoids and the "min" or "product" premise the degrees are computed here with the
same floating-point operations in the same order (clip, the two slopes, min, clip to
[0, 1], the t-norm over the clauses, the rule weight), so they equal the vectorised
path's bit for bit; other term sets (Gaussians: numpy's ``exp`` need not round like
``math.exp``) and t-norms keep the vectorised path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._operators import TNorm

__all__ = ["PointPlan", "point_firing", "point_memberships", "point_plan"]


@dataclass(frozen=True)
class PointPlan:
    """What :func:`point_firing` needs, as Python lists.

    Attributes
    ----------
    terms : list of list of tuple
        Per input, per term, ``(a, b, c, d, s1, s2, step1, step2)`` of the packed
        linear memberships (see ``LinguisticVariable.memberships``).
    universes : list of (float, float)
        The inputs' universes (values are clipped to them first).
    flat_clauses : list of list of int
        Per rule, its clauses in input order (don't-care inputs left out) as indices
        into the memberships of every input laid end to end.
    weights : list of float
    product : bool
        True for the product t-norm, False for min.
    pairs : (numpy.ndarray, numpy.ndarray, numpy.ndarray) or None
        When every rule has exactly two clauses: the first and second clause's indices
        and the weights, one entry per rule (the t-norm then runs as one numpy call,
        which is the vectorised path's reduction of two degrees).
    """

    terms: list[list[tuple[float, float, float, float, float, float, bool, bool]]]
    universes: list[tuple[float, float]]
    flat_clauses: list[list[int]]
    weights: list[float]
    product: bool
    pairs: tuple[np.ndarray, np.ndarray, np.ndarray] | None


def point_plan(inputs: list[Any], term_idx: np.ndarray, weights: np.ndarray, and_method: TNorm):
    """The plan for one-point firing, or None where the vectorised path must run.

    Parameters
    ----------
    inputs : list of LinguisticVariable
    term_idx : numpy.ndarray of int, shape (n_rules, n_inputs)
        The term of each input in each rule's premise (-1: not in the premise).
    weights : numpy.ndarray of shape (n_rules,)
    and_method : TNorm

    Returns
    -------
    PointPlan or None
    """
    if and_method not in (TNorm.MIN, TNorm.PRODUCT):
        return None
    terms = []
    for var in inputs:
        p = var.linear_parameters()
        if p is None:
            return None
        a, b, c, d, s1, s2, step1, step2 = (np.asarray(v).tolist() for v in p)
        terms.append(list(zip(a, b, c, d, s1, s2, step1, step2, strict=True)))
    offsets = np.cumsum([0] + [len(t) for t in terms]).tolist()
    flat_clauses = [
        [offsets[i] + int(t) for i, t in enumerate(row) if t >= 0] for row in term_idx.tolist()
    ]
    w = np.asarray(weights, dtype=float).tolist()
    pairs = None
    if all(len(c) == 2 for c in flat_clauses):
        idx = np.array(flat_clauses, dtype=np.intp)
        pairs = (idx[:, 0].copy(), idx[:, 1].copy(), np.array(w))
    return PointPlan(
        terms=terms,
        universes=[(float(v.universe[0]), float(v.universe[1])) for v in inputs],
        flat_clauses=flat_clauses,
        weights=w,
        product=and_method is TNorm.PRODUCT,
        pairs=pairs,
    )


def point_firing(plan: PointPlan, x: list[float]) -> np.ndarray | list[float]:
    """Premise degrees times weights at one point (``MamdaniSystem.firing`` of one row).

    Parameters
    ----------
    plan : PointPlan
    x : list of float
        One finite value per input.

    Returns
    -------
    numpy.ndarray or list of float
        One degree per rule.
    """
    flat = point_memberships(plan, x)
    if plan.pairs is not None:  # every rule has two clauses (e.g. a PD table)
        m = np.array(flat)
        first, second, w = plan.pairs
        if plan.product:
            return m[first] * m[second] * w
        return np.minimum(m[first], m[second]) * w
    out = []
    for clauses, w in zip(plan.flat_clauses, plan.weights, strict=True):
        if not clauses:
            deg = 1.0
        elif plan.product:
            deg = 1.0
            for i in clauses:
                deg = deg * flat[i]
        else:
            deg = min([flat[i] for i in clauses])
        out.append(deg * w)
    return out


def point_memberships(plan: PointPlan, x: list[float]) -> list[float]:
    """Every input's memberships at one point, input after input (``memberships``).

    Parameters
    ----------
    plan : PointPlan
    x : list of float
        One finite value per input.

    Returns
    -------
    list of float
        The memberships of all inputs' terms laid end to end.
    """
    flat = []
    for xi, (lo, hi), terms in zip(x, plan.universes, plan.terms, strict=True):
        xc = lo if xi < lo else (hi if xi > hi else xi)  # np.clip
        for a, b, c, d, s1, s2, step1, step2 in terms:
            rise = (1.0 if xc >= b else 0.0) if step1 else (xc - a) * s1
            fall = (1.0 if xc <= c else 0.0) if step2 else (d - xc) * s2
            v = rise if rise < fall else fall  # np.minimum, then np.clip to [0, 1]
            flat.append(0.0 if v < 0.0 else (1.0 if v > 1.0 else v))
    return flat
