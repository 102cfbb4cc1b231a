"""One Mamdani evaluation at one point, fused: memberships to crisp output in one pass.

A controller calls :meth:`~nimc_toolbox.fuzzy.MamdaniSystem.evaluate` once per sample
with one point. Where :func:`~nimc_toolbox.fuzzy._mamdani_fast.point_output_set`
applies (triangles and trapezoids, min or product premise, mini or product implication
under max aggregation, centroid or maximum defuzzifier) this kernel takes its place,
with all of its set-up done once per system:

* the memberships of every input's terms are computed as in
  :func:`~nimc_toolbox.fuzzy._mamdani_point.point_memberships` (same operations, same
  order), only for the terms whose support holds the point (two bisections where the
  terms are in order), and only the non-zero ones are kept;
* for a table of two-clause rules only the pairs of non-zero memberships are looked
  up (a 7 x 7 PD table fires at most four of its 49 rules), the degrees merged by
  consequent (max, exact) into a dict of the fired output terms;
* mini + centroid (the PID-FLC's default): the two grid sums of eq 2.21 from the
  prepared per-subset sums of :mod:`~nimc_toolbox.fuzzy._clipped_sums`, no array at
  all; equal to the general path to round-off (another summation order);
* otherwise the aggregated set is built from the fired terms' rows only (``I(0, G) =
  0`` adds nothing to the max), and the centroid is the same two dot products of the
  full set as the general path's ``B @ w`` (same BLAS kernel, same rounding), the
  maximum the same comparisons: bit for bit.

Tests: tests/fuzzy/test_mamdani_scalar.py (against §2.3 written out in numpy) and
tests/fuzzy/test_mamdani_point.py, test_mamdani_fast.py (against the general path).
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from dataclasses import dataclass

import numpy as np

from ._clipped_sums import ClippedSums, clipped_sums, clipped_sums_plan
from ._mamdani_fast import PointSetPlan
from ._mamdani_point import PointPlan, point_firing

__all__ = ["ScalarPlan", "scalar_evaluate", "scalar_plan"]


@dataclass(frozen=True)
class ScalarPlan:
    """What :func:`scalar_evaluate` needs, as Python objects made once per system.

    Attributes
    ----------
    inputs : tuple of (float, float, tuple, list or None, list)
        Per input, its universe ``(lo, hi)``, its terms as ``(flat index, a, b, c, d,
        s1, s2, step1, step2)`` (see ``LinguisticVariable.linear_parameters``), the
        terms' left ends ``a`` where both ends are non-decreasing from term to term
        (else None: every term is evaluated) and their right ends ``d``. A term is
        zero outside ``[a, d]``, so for ordered terms only the slice between two
        bisections is evaluated.
    pairs : dict or None
        ``first -> {second -> ((weight, group), ...)}`` for a table of two-clause rules
        (``PointSetPlan.pairs`` keyed by the first clause, then the second); None for
        other rule bases (then the premise degrees come from
        :func:`~nimc_toolbox.fuzzy._mamdani_point.point_firing`).
    point : PointPlan
        The one-point premise plan (for rule bases other than two-clause tables).
    order, starts : numpy.ndarray of int
        The rules sorted by consequent and where each consequent's group starts.
    rows : tuple of numpy.ndarray
        The concluded output terms on the grid, one row per group.
    product_and, product_implication : bool
    centroid : bool
        True for the centroid (eq 2.21), False for the maximum (eq 2.19).
    trap_y, trap : numpy.ndarray of shape (resolution,)
        The trapezoidal-rule weights times the grid, and the weights.
    grid : numpy.ndarray of shape (resolution,)
    sums : ClippedSums or None
        For the mini implication and the centroid: the grid sums prepared by
        :func:`~nimc_toolbox.fuzzy._clipped_sums.clipped_sums_plan` (no array is built
        per call); None otherwise.
    """

    inputs: tuple[tuple[float, float, tuple[tuple, ...], list | None, list], ...]
    pairs: dict[int, dict[int, tuple[tuple[float, int], ...]]] | None
    point: PointPlan
    order: np.ndarray
    starts: np.ndarray
    rows: tuple[np.ndarray, ...]
    product_and: bool
    product_implication: bool
    centroid: bool
    trap_y: np.ndarray
    trap: np.ndarray
    grid: np.ndarray
    sums: ClippedSums | None


def scalar_plan(
    point: PointPlan,
    fused: PointSetPlan,
    centroid: bool,
    trap_y: np.ndarray,
    trap: np.ndarray,
    grid: np.ndarray,
) -> ScalarPlan:
    """The plan of :func:`scalar_evaluate` from the one-point plans of a system.

    Parameters
    ----------
    point : PointPlan
    fused : PointSetPlan
    centroid : bool
        True for the centroid defuzzifier, False for the maximum.
    trap_y, trap, grid : numpy.ndarray of shape (resolution,)

    Returns
    -------
    ScalarPlan
    """
    inputs, k = [], 0
    for (lo, hi), terms in zip(point.universes, point.terms, strict=True):
        tagged = []
        for t in terms:
            tagged.append((k, *t))
            k += 1
        a, d = [t[0] for t in terms], [t[3] for t in terms]
        ordered = a == sorted(a) and d == sorted(d)
        inputs.append((lo, hi, tuple(tagged), a if ordered else None, d))
    sums = None
    if centroid and not fused.product_implication:
        sums = clipped_sums_plan(fused.G, trap, trap_y)
    pairs = None
    if fused.pairs is not None:
        pairs = {}
        for (first, second), hits in fused.pairs.items():
            pairs.setdefault(first, {})[second] = tuple(hits)
    return ScalarPlan(
        inputs=tuple(inputs),
        pairs=pairs,
        point=point,
        order=fused.order,
        starts=fused.starts,
        rows=fused.rows,
        product_and=fused.product_and,
        product_implication=fused.product_implication,
        centroid=centroid,
        trap_y=trap_y,
        trap=trap,
        grid=grid,
        sums=sums,
    )


def scalar_evaluate(plan: ScalarPlan, x: list[float]) -> float | None:
    """The crisp output at one finite point, or None where no rule fires.

    Parameters
    ----------
    plan : ScalarPlan
    x : list of float
        One finite value per input.

    Returns
    -------
    float or None
        None where the aggregated set is empty (the caller raises or fills in its
        default, as the general path does).
    """
    if plan.pairs is not None:
        fired = _pair_degrees(plan, x)
    else:
        a = np.asarray(point_firing(plan.point, x), dtype=float)[plan.order]
        merged = np.maximum.reduceat(a, plan.starts).tolist()
        fired = {g: d for g, d in enumerate(merged) if d > 0.0}
    if not fired:
        return None
    if plan.sums is not None:  # mini + centroid: no array at all
        num, den = clipped_sums(plan.sums, fired)
        return num / den if den > 0.0 else None
    op = np.multiply if plan.product_implication else np.minimum
    rows = plan.rows
    B = None
    for g, d in fired.items():
        part = op(d, rows[g])
        B = part if B is None else np.maximum(B, part, out=part)
    if plan.centroid:
        den = B.dot(plan.trap)
        if not den > 0.0:
            return None
        return float(B.dot(plan.trap_y)) / float(den)
    top = B.max()
    if not top > 0.0:
        return None
    at_max = B >= top - 1e-12 * max(top, 1e-300)
    return float(plan.grid[B.size - 1 - int(np.argmax(at_max[::-1]))])  # largest of maxima


def _pair_degrees(plan: ScalarPlan, x: list[float]) -> dict[int, float]:
    """The merged degree of each fired output term, for a table of two-clause rules."""
    pairs, product = plan.pairs, plan.product_and
    fired: dict[int, float] = {}
    if len(x) == 2:  # a PD table: the first clause on input 0, the second on input 1
        second = _nonzero(plan.inputs[1], x[1])
        for p, mp in _nonzero(plan.inputs[0], x[0]):
            row = pairs.get(p)
            if row is not None:
                for q, mq in second:
                    hits = row.get(q)
                    if hits is not None:
                        base = mp * mq if product else (mp if mp < mq else mq)
                        for w, g in hits:
                            deg = base * w
                            if deg > fired.get(g, 0.0):
                                fired[g] = deg
        return fired
    nz = []
    for xi, spec in zip(x, plan.inputs, strict=True):
        nz += _nonzero(spec, xi)
    for i, (p, mp) in enumerate(nz):
        row = pairs.get(p)
        if row is None:
            continue
        for q, mq in nz[i + 1 :]:
            hits = row.get(q)
            if hits is None:
                continue
            base = mp * mq if product else (mp if mp < mq else mq)
            for w, g in hits:
                deg = base * w
                if deg > fired.get(g, 0.0):
                    fired[g] = deg
    return fired


def _nonzero(spec: tuple, xi: float) -> list[tuple[int, float]]:
    """``(flat index, membership)`` of one input's positive memberships at ``xi``."""
    lo, hi, terms, starts, ends = spec
    xc = lo if xi < lo else (hi if xi > hi else xi)  # np.clip
    if starts is not None:  # terms in order: only those with a <= xc <= d can be > 0
        terms = terms[bisect_left(ends, xc) : bisect_right(starts, xc)]
    out = []
    for k, a, b, c, d, s1, s2, step1, step2 in terms:
        rise = (1.0 if xc >= b else 0.0) if step1 else (xc - a) * s1
        fall = (1.0 if xc <= c else 0.0) if step2 else (d - xc) * s2
        v = rise if rise < fall else fall  # np.minimum, then np.clip to [0, 1]
        if v > 0.0:
            out.append((k, 1.0 if v > 1.0 else v))
    return out
