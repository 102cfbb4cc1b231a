"""The plant's order from data: Lipschitz quotients and cross-validated fits (§5 future work).

The fuzzy inverse of a plant of order n is u = phi(y, y', ..., y^(n)) (eq 3.8). The
dissertation assumes n known; its future work asks for a way to find it. He and Asada's
method (1993) does it without fitting anything: for the candidate order m, every pair of
samples (i, j) gives a Lipschitz quotient

    q_ij(m) = |u_i - u_j| / ||x_i(m) - x_j(m)||,   x(m) = (y, y', ..., y^(m)) standardised,

and the index Q(m) = (prod of the p largest sqrt(m + 1) q_ij(m))^(1/p) (p a small share
of the samples) stays large while a needed derivative is missing (two samples with
nearly equal x but different u) and falls to a plateau once x holds everything u
depends on: the order is where the fall stops. With noisy derivatives the quotients of
near pairs are noise over noise and the knee blurs, so :func:`select_order` also
cross-validates an FBF fit of u on x(m) for each candidate (:func:`blocked_cv`) and by
default takes the smallest order whose held-out error is within :data:`CV_TOLERANCE`
of the best; both kinds of evidence are returned, so a user can disagree
(:meth:`OrderSelection.plot`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import IllConditionedWarning, InvalidParameterError
from ..fuzzy import FBFRegressor

__all__ = [
    "CV_TOLERANCE",
    "KNEE_RATIO",
    "OrderSelection",
    "blocked_cv",
    "fewest_within",
    "lipschitz_index",
    "select_order",
]

KNEE_RATIO = 3.0
"""Q(m - 1) / Q(m) above which adding the m-th derivative still explains u markedly."""

CV_TOLERANCE = 0.1
"""The cross-validated choice is the smallest order whose held-out error is within this
share above the best candidate's (parsimony: a needless derivative adds noise and rules).
The same share picks the terms per feature of ``identify_from_data(n_mf="auto")``."""


def fewest_within(errors: Sequence[float], tolerance: float = CV_TOLERANCE) -> int:
    """Index of the first (simplest) candidate within ``tolerance`` above the best error.

    Parameters
    ----------
    errors : sequence of float, length >= 1
        Held-out errors of candidates ordered from the simplest (finite, >= 0).
    tolerance : float, default CV_TOLERANCE
        Share above the smallest error still accepted.

    Returns
    -------
    int
        The smallest i with ``errors[i] <= (1 + tolerance) * min(errors)``.

    Examples
    --------
    >>> fewest_within([0.0276, 0.0264, 0.0361])  # 3 terms: 4.5 % above the best
    0
    >>> fewest_within([0.05, 0.0264, 0.0361])
    1
    """
    best = min(errors)
    return next(i for i, v in enumerate(errors) if v <= (1.0 + tolerance) * best)


def lipschitz_index(
    X: np.ndarray, u: np.ndarray, *, share: float = 0.02, max_pairs: int = 4_000_000, seed: int = 0
) -> float:
    """He and Asada's index of u over the regressors X (module docstring).

    Parameters
    ----------
    X : numpy.ndarray of shape (n_samples, n_regressors)
        Standardised regressors.
    u : numpy.ndarray of shape (n_samples,)
        Target.
    share : float, default 0.02
        The share of samples p / n_samples whose largest quotients enter the index.
    max_pairs : int, default 4,000,000
        Pairs evaluated at most (a random subset of the samples beyond that).
    seed : int, default 0
        Seed of that subset.

    Returns
    -------
    float
    """
    n = X.shape[0]
    limit = int(math.sqrt(2 * max_pairs))
    if n > limit:
        idx = np.sort(np.random.default_rng(seed).choice(n, limit, replace=False))
        X, u, n = X[idx], u[idx], limit
    p = max(10, int(share * n))
    top = np.empty(0)
    for start in range(0, n, 512):  # chunks of rows: the quotients of (row, later rows)
        a = slice(start, min(n, start + 512))
        dx = np.sqrt(((X[a, None, :] - X[None, :, :]) ** 2).sum(axis=2))
        du = np.abs(u[a, None] - u[None, :])
        rows = np.arange(a.start, a.stop)[:, None]
        keep = (np.arange(n)[None, :] > rows) & (dx > 0)
        q = du[keep] / dx[keep]
        top = np.concatenate([top, q])
        if top.size > 4 * p:
            top = np.partition(top, top.size - p)[-p:]
    top = np.sort(top)[-p:]
    dim = X.shape[1]
    return float(np.exp(np.mean(np.log(math.sqrt(dim) * top + 1e-300))))


def blocked_cv(
    X: np.ndarray,
    u: np.ndarray,
    *,
    block: int,
    folds: int = 5,
    n_mf: int = 3,
    ridge: float | None = None,
    prior: str = "zero",
) -> float:
    """Held-out relative RMS error of an FBF fit of u on X, by interleaved blocks.

    The samples are cut into blocks of ``block`` consecutive samples (at least a
    smoothing window: neighbours share noise through the smoother), dealt round-robin
    to ``folds`` folds; each fold is predicted by a model fitted on the others.

    Parameters
    ----------
    X : numpy.ndarray of shape (n_samples, n_regressors)
    u : numpy.ndarray of shape (n_samples,)
    block : int
        Block length, >= 1.
    folds : int, default 5
    n_mf : int, default 3
        Terms per regressor of the FBF model.
    ridge : float > 0 or None, default None
        Ridge of the fit toward ``prior`` (:meth:`FBFRegressor.fit`); None: unregularised.
    prior : {"zero", "affine"}, default "zero"

    Returns
    -------
    float
        RMS of the held-out error over the standard deviation of u.
    """
    n = X.shape[0]
    fold = (np.arange(n) // max(1, int(block))) % folds
    sq = 0.0
    with warnings.catch_warnings():  # rank-deficient folds are expected at high orders
        warnings.simplefilter("ignore", IllConditionedWarning)
        for f in range(folds):
            tr, te = fold != f, fold == f
            if not te.any():  # fewer blocks than folds
                continue
            model = FBFRegressor(n_mf=n_mf).fit(X[tr], u[tr], ridge=ridge, prior=prior)
            sq += float(np.sum((model.predict(X[te]) - u[te]) ** 2))
    return math.sqrt(sq / n) / max(float(u.std()), 1e-300)


@dataclass(frozen=True)
class OrderSelection:
    """The evidence behind the order :func:`select_order` chose.

    Attributes
    ----------
    order : int
        The chosen order.
    candidates : tuple of int
    lipschitz : list of float
        He and Asada's index Q(m) per candidate.
    validation_rms : list of float
        Held-out relative RMS error of an FBF fit of u per candidate
        (:func:`blocked_cv`).
    lipschitz_order, cv_order : int
        What each method alone gives.
    method : {"cv", "lipschitz"}
        Which of them chose.
    rule : str
        How the order was chosen, in words, from the numbers.
    """

    order: int
    candidates: tuple[int, ...]
    lipschitz: list[float]
    validation_rms: list[float]
    lipschitz_order: int
    cv_order: int
    method: str
    rule: str

    def plot(self, ax: Any = None) -> Any:
        """Q(m) and the held-out fit error against m (log scale), the choice marked.

        Parameters
        ----------
        ax : matplotlib Axes, optional

        Returns
        -------
        matplotlib Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5, 3.2))
        ax.semilogy(self.candidates, self.lipschitz, "o-", label="Lipschitz index Q(m)")
        ax.semilogy(self.candidates, self.validation_rms, "s--", label="held-out fit, rel. rms")
        ax.axvline(self.order, color="k", lw=0.8, ls=":")
        ax.set_xlabel("candidate order m")
        ax.set_xticks(list(self.candidates))
        ax.set_title(f"order {self.order}")
        ax.legend(fontsize=8)
        return ax


def _standardised(D: np.ndarray) -> np.ndarray:
    """Regressors of shape (N, q (m + 1)) from features D (N, q, m + 1), unit std each."""
    X = D.reshape(D.shape[0], -1)
    sd = X.std(axis=0)
    return X / np.where(sd > 0, sd, 1.0)


def select_order(
    features: Mapping[int, np.ndarray],
    u: np.ndarray,
    *,
    knee_ratio: float = KNEE_RATIO,
    block: int = 50,
    method: str = "cv",
    ridge: float | None = None,
    prior: str = "zero",
) -> OrderSelection:
    """Choose the order of u = phi(y, ..., y^(m)) from the features of each candidate.

    Parameters
    ----------
    features : mapping of int to numpy.ndarray of shape (N, q, m + 1)
        For each candidate order m (increasing, >= 1), the features of every hold
        interval (as :func:`~nimc_toolbox.controllers.interval_features` builds them).
    u : numpy.ndarray of shape (N,) or (N, q)
        The applied inputs (the first column is used for the choice).
    knee_ratio : float, default :data:`KNEE_RATIO`
    block : int, default 50
        Block length of the cross-validation (give the smoothing window).
    method : {"cv", "lipschitz"}, default "cv"
        Which evidence chooses; both are computed and returned.
    ridge : float > 0 or None, default None
        Ridge of the cross-validated fits toward ``prior`` (:func:`blocked_cv`);
        ``identify_from_data`` passes its own fit's (0.1 toward the affine prior). None:
        unregularised. On an open-loop log of a slow third-order chain the unregularised
        fits held out 0.333 at m = 2 and 0.330 at m = 3 (order 2 chosen) while an affine
        fit fell from 0.284 to 0.132; with the ridge toward the affine prior the FBF fits
        gave 0.283 and 0.146 (order 3).
    prior : {"zero", "affine"}, default "zero"

    Returns
    -------
    OrderSelection

    Raises
    ------
    InvalidParameterError
        For candidates that are not increasing positive integers, or features that do
        not match them.
    """
    cands = tuple(sorted(features))
    if not cands or cands[0] < 1:
        raise InvalidParameterError(f"candidate orders must be >= 1, got {cands}")
    for m in cands:
        if features[m].ndim != 3 or features[m].shape[2] != m + 1:
            raise InvalidParameterError(
                f"features of order {m} must have shape (N, q, {m + 1}), got {features[m].shape}"
            )
    if method not in ("cv", "lipschitz"):
        raise InvalidParameterError(f"method must be 'cv' or 'lipschitz', got {method!r}")
    n = features[cands[0]].shape[0]
    target = np.asarray(u, dtype=float).reshape(n, -1)[:, 0]
    lip = [lipschitz_index(_standardised(features[m]), target) for m in cands]
    val = [
        blocked_cv(features[m].reshape(n, -1), target, block=block, ridge=ridge, prior=prior)
        for m in cands
    ]
    best = min(val)
    cv_i = fewest_within(val)
    cv_rule = (
        f"held-out error {val[cv_i]:.3g} at m = {cands[cv_i]}, within {CV_TOLERANCE:.0%} of "
        f"the best {best:.3g} (errors {', '.join(f'{v:.3g}' for v in val)})"
    )
    lip_i = len(cands) - 1
    lip_rule = f"Q fell by more than {knee_ratio:g}x at every step up to {cands[-1]}"
    for i in range(len(cands) - 1):
        drop = lip[i] / lip[i + 1]
        if drop < knee_ratio:
            lip_i = i
            lip_rule = (
                f"Q({cands[i + 1]}) = Q({cands[i]}) / {drop:.3g}: less than {knee_ratio:g}x, "
                f"so Lipschitz quotients give order {cands[i]}"
            )
            break
    order = cands[cv_i] if method == "cv" else cands[lip_i]
    agree = "agree" if cv_i == lip_i else "disagree"
    rule = (
        f"order {order} by {'cross-validation' if method == 'cv' else 'Lipschitz quotients'}: "
        f"{cv_rule if method == 'cv' else lip_rule}; the two methods {agree} "
        f"({lip_rule if method == 'cv' else cv_rule})"
    )
    return OrderSelection(order, cands, lip, val, cands[lip_i], cands[cv_i], method, rule)
