"""Weighted sums of a max of clipped rows, in Python floats, by inclusion-exclusion.

The centroid of a Mamdani system with the mini implication (eq 2.4) under max
aggregation, discretised by the trapezoidal rule (eq 2.21), is ``num / den`` with

    den = sum_r w_r B_r,   num = sum_r w_r y_r B_r,   B_r = max_{g in F} min(d_g, G_gr),

F the fired output terms, d_g their merged degrees and G_g their memberships on the
grid. By the max-min inclusion-exclusion identity

    max_{g in F} x_g = sum_{T subset F, T nonempty} (-1)^(|T|+1) min_{g in T} x_g,

and ``min_{g in T} min(d_g, G_gr) = min(d_T, H_Tr)`` with ``d_T = min_T d_g`` and
``H_T = min_T G_g`` (a row known before any input is), each sum is a sum of
``s_T(d_T) = sum_r w_r min(d_T, H_Tr)``. With the positive values of ``H_T`` sorted,
``s_T(d) = sum_{h < d} w h + d sum_{h >= d} w``: one bisection into prefix and suffix
sums prepared once. Only subsets whose rows overlap (``H_T`` not all zero) contribute;
for the output partitions of a controller these are single terms and neighbouring
pairs, so a point costs a handful of bisections instead of a dozen array operations.

The sums are the grid sums of the general path up to round-off (another summation
order, and the alternating signs): a few units in the last place of ``den``.
"""

from __future__ import annotations

from bisect import bisect_left
from dataclasses import dataclass

import numpy as np

__all__ = ["ClippedSums", "clipped_sums", "clipped_sums_plan"]

MAX_SUBSETS = 4096
"""More overlapping subsets of output terms than this: no plan (the array path runs)."""


@dataclass(frozen=True)
class ClippedSums:
    """The prepared sums of every overlapping subset of output terms.

    Attributes
    ----------
    singles : dict of int to tuple
        Term index -> the entry of the subset ``(g,)``; a term that is zero on the whole
        grid has none. An entry is ``(h, sums, kids)`` for an increasing tuple ``T`` of
        term indices whose rows' minimum ``H`` is positive somewhere: ``h`` the
        positive values of ``H`` sorted; ``sums[j] = (P, Q, Py, Qy)`` with ``P`` the
        sum of ``w h`` over the first ``j``, ``Q`` the sum of ``w`` over the rest,
        ``Py`` and ``Qy`` the same with ``w y``, all four times the sign
        ``(-1)^(|T|+1)``; ``kids`` the pairs ``(g, entry)`` of the overlapping
        subsets ``T + (g,)``, ``g > max T``.
    size : int
        The number of overlapping subsets.
    """

    singles: dict[int, tuple]
    size: int


def clipped_sums_plan(G: np.ndarray, w: np.ndarray, wy: np.ndarray) -> ClippedSums | None:
    """Prepare :func:`clipped_sums` for rows ``G`` and grid weights ``w``, ``wy``.

    Parameters
    ----------
    G : numpy.ndarray of shape (n_terms, resolution)
        Rows in [0, 1] (the output terms on the grid).
    w, wy : numpy.ndarray of shape (resolution,)
        The weights of ``den`` and of ``num``.

    Returns
    -------
    ClippedSums or None
        None where more than :data:`MAX_SUBSETS` subsets of rows overlap.
    """
    count = [0]

    def build(T: tuple[int, ...], H: np.ndarray) -> tuple | None:
        count[0] += 1
        if count[0] > MAX_SUBSETS:
            return None
        kids = []
        for g in range(T[-1] + 1, G.shape[0]):
            H2 = np.minimum(H, G[g])
            if (H2 > 0).any():
                kid = build((*T, g), H2)
                if kid is None:
                    return None
                kids.append((g, kid))
        return (*_sums(H, w, wy, 1.0 if len(T) % 2 else -1.0), tuple(kids))

    singles = {}
    for g, row in enumerate(G):
        if (row > 0).any():
            entry = build((g,), row)
            if entry is None:
                return None
            singles[g] = entry
    return ClippedSums(singles, count[0])


def _sums(H: np.ndarray, w: np.ndarray, wy: np.ndarray, sign: float) -> tuple[list, list]:
    pos = H > 0
    order = np.argsort(H[pos], kind="stable")
    h, wv, wyv = H[pos][order], w[pos][order], wy[pos][order]
    P = np.concatenate([[0.0], np.cumsum(wv * h)])
    Q = np.concatenate([np.cumsum(wv[::-1])[::-1], [0.0]])
    Py = np.concatenate([[0.0], np.cumsum(wyv * h)])
    Qy = np.concatenate([np.cumsum(wyv[::-1])[::-1], [0.0]])
    sums = np.column_stack([P, Q, Py, Qy]) * sign
    return h.tolist(), [tuple(r) for r in sums.tolist()]


def clipped_sums(plan: ClippedSums, fired: dict[int, float]) -> tuple[float, float]:
    """``(num, den)``: the weighted sums of ``max_g min(d_g, G_g)`` over the grid.

    Parameters
    ----------
    plan : ClippedSums
    fired : dict of int to float
        Term index -> its degree ``d_g > 0``.

    Returns
    -------
    (float, float)
        ``sum_r wy_r B_r`` and ``sum_r w_r B_r``.
    """
    singles = plan.singles
    num = den = 0.0
    stack = []
    for g, d in fired.items():  # single terms here, larger subsets on the stack
        entry = singles.get(g)
        if entry is None:  # a row of zeros adds nothing
            continue
        h, sums, kids = entry
        p, q, py, qy = sums[bisect_left(h, d)]  # h[:j] < d <= h[j:]
        den += p + d * q
        num += py + d * qy
        for g2, kid in kids:
            d2 = fired.get(g2)
            if d2 is not None:
                stack.append((d if d < d2 else d2, kid))
    while stack:
        d, (h, sums, kids) = stack.pop()
        p, q, py, qy = sums[bisect_left(h, d)]
        den += p + d * q
        num += py + d * qy
        for g, kid in kids:
            dg = fired.get(g)
            if dg is not None:
                stack.append((d if d < dg else dg, kid))
    return num, den
