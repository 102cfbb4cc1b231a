"""Smoothing window and terms per feature chosen by a closed loop on the log's own model.

The held-out error of u does not rank candidate inverses by how the NIMC built from
them tracks (docs/identification_from_data.md). This module scores a candidate the way
it will be used: a forward FBF model of the log, y^(n) = h(y, ..., y^(n-1), u), fitted
on the derivatives at the default smoothing window, is run as a plant under the NIMC
with the candidate inverse on steps over the logged output range, and the normalised
MSE of that run is the score. The model is wrong in its own ways, but it is wrong in
the same way for every candidate, so the ranking, not the value, is what is used.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from ..controllers import NIMC, FuzzyInverse
from ..exceptions import NimcError
from ..filters import FilterSpec, design_filter
from ..fuzzy import FBFRegressor
from ..plants import Plant
from ..references import initial_state
from ..simulation import simulate
from ._check import normalised_mse
from ._scales import alternating_steps, filter_settling_time

__all__ = ["WINDOW_MULTIPLES", "forward_model", "loop_score", "select_by_loop"]

WINDOW_MULTIPLES = (0.7, 1.0, 1.5, 2.0, 3.0)
"""Candidate smoothing windows, as multiples of the one chosen from the data."""


def forward_model(D: np.ndarray, U: np.ndarray, n_mf: int = 3) -> Plant:
    """A forward FBF plant y^(n) = h(y, ..., y^(n-1), u) fitted to one output's features.

    Parameters
    ----------
    D : numpy.ndarray of shape (N, n + 1)
        The output and its derivatives up to the order n.
    U : numpy.ndarray of shape (N,)
        The input of each interval.
    n_mf : int, default 3
        Terms per feature of the forward expansion.

    Returns
    -------
    Plant
        Order n, one output, one input; operating range the logged output's, input range
        the logged input's widened by its span on either side.
    """
    n = D.shape[1] - 1
    h = FBFRegressor(n_mf=n_mf).fit(np.column_stack([D[:, :n], U]), D[:, n])
    lo, hi = float(D[:, 0].min()), float(D[:, 0].max())
    ulo, uhi = float(U.min()), float(U.max())
    pad = uhi - ulo
    return Plant(
        lambda d, u, p: d[n] - h.predict_symbolic(ca.vertcat(*[d[i] for i in range(n)], u[0])),
        order=n, outputs=["y"], inputs=["u"], parameters={},
        operating_range=[(lo, hi)], input_range=[(ulo - pad, uhi + pad)], name="log model",
    )  # fmt: skip


def _order(filter: FilterSpec) -> int:
    filters = filter if isinstance(filter, list | tuple) else [filter]
    return max(len(np.atleast_1d(np.squeeze(f.den[0][0]))) - 1 for f in filters)


def loop_score(model: Plant, filter: FilterSpec, inverse: FuzzyInverse, dt: float) -> float:
    """Normalised MSE of the NIMC with ``inverse`` on ``model`` (``inf`` if it diverged).

    The filter: ``filter`` if its order is the model's, else one of that order with
    its settling time (damping 0.9). The reference: steps over the model's operating
    range held a third to 4/3 of the filter's settling time, 16 settling times long
    (fixed seed), as
    :func:`~nimc_toolbox.design._check.validate_inverse` runs them.

    Parameters
    ----------
    model : Plant
    filter : control.TransferFunction or sequence of them
    inverse : FuzzyInverse
    dt : float

    Returns
    -------
    float
    """
    ts = filter_settling_time(filter, 1)
    n_samples = max(int(16 * ts / dt), 20)
    lo, hi = model.operating_range[0]
    mid, half = np.array([0.5 * (lo + hi)]), np.array([0.5 * (hi - lo)])
    r = alternating_steps(mid, half, n_samples, (ts / 3, 4 * ts / 3), dt, 0)
    bound = float(np.abs(mid[0]) + half[0] + 10 * (hi - lo))
    if _order(filter) != model.order:  # NIMC needs equal orders (§3.7): same settling time
        filter = design_filter(ts, None if model.order == 1 else 0.9, order=model.order)
    try:
        res = simulate(
            model, NIMC(filter, inverse, formulation="robust"), r, dt, n_samples * dt, "rk",
            x0=initial_state(model, r[0]), bound=bound,
        )  # fmt: skip
    except NimcError:
        return float("inf")
    return normalised_mse(res, np.array([hi - lo]))


def select_by_loop(
    build: Callable[[int, int], object],
    base_window: int,
    n_mf: Sequence[int],
    model: Plant,
    filter: FilterSpec,
    dt: float,
) -> tuple[object | None, list[tuple[int, int, float]]]:
    """The candidate (window, terms) whose inverse tracks ``model`` best.

    Parameters
    ----------
    build : callable (window, n_mf) -> result with ``.inverse``, or raising NimcError
    base_window : int
        The window chosen from the data; candidates are :data:`WINDOW_MULTIPLES` of it.
    n_mf : sequence of int
    model : Plant
        :func:`forward_model`.
    filter : control.TransferFunction or sequence of them
    dt : float

    Returns
    -------
    best : the result of ``build`` with the smallest finite score, or None
    scores : list of (window, n_mf, score)
    """
    best, best_score, scores = None, float("inf"), []
    windows = sorted({max(round(m * base_window), 4) for m in WINDOW_MULTIPLES})
    for w in windows:
        for k in n_mf:
            try:
                res = build(w, int(k))
            except NimcError:
                continue
            s = loop_score(model, filter, res.inverse, dt)  # type: ignore[attr-defined]
            scores.append((w, int(k), s))
            if s < best_score:
                best, best_score = res, s
    return best, scores
