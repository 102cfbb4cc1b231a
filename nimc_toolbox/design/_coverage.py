"""How well identification data cover a fitted FBF model's rules and terms.

A rule's *support* is the sum over the samples of its normalised firing strength
(eq 2.31's basis p_l(x), which sums to one over the rules): the number of samples it
effectively holds. A term (one Gaussian of one feature) *lacks data* when it is the
nearest centre of fewer than ``min_share`` of the samples.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..fuzzy import FBFRegressor

__all__ = ["Coverage", "model_coverage", "sparse_terms_note", "term_shares"]


@dataclass(frozen=True)
class Coverage:
    """The data's coverage of one FBF model.

    Attributes
    ----------
    support : numpy.ndarray of shape (n_rules,)
        Effective samples per rule.
    min_support : float
        The support asked for.
    covered : float
        Fraction of the rules with ``support >= min_support``.
    sparse_terms : tuple of str
        The terms with fewer than ``min_share`` of the samples, e.g. ``"theta'': term 1 of 5"``.
    """

    support: np.ndarray
    min_support: float
    covered: float
    sparse_terms: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """Every rule holds ``min_support`` samples and no term lacks data."""
        return self.covered >= 1.0 and not self.sparse_terms


def model_coverage(
    model: FBFRegressor,
    X: np.ndarray,
    names: Sequence[str],
    *,
    min_support: float = 1.0,
    min_share: float = 0.01,
) -> Coverage:
    """The coverage of a fitted ``model`` by its training inputs ``X``.

    Parameters
    ----------
    model : FBFRegressor
        Fitted.
    X : numpy.ndarray of shape (n_samples, n_inputs)
    names : sequence of str
        One name per input (for :attr:`Coverage.sparse_terms`).
    min_support : float, default 1.0
    min_share : float, default 0.01

    Returns
    -------
    Coverage
    """
    support = np.asarray(model.basis(X), dtype=float).sum(axis=0)
    shares = term_shares(model, X)
    centres = model.centres_[0]
    sparse = []
    for i, name in enumerate(names):
        share = shares[i]
        sparse += [
            f"{name}: term {t + 1} of {centres.size} ({share[t]:.1%} of the samples)"
            for t in np.flatnonzero(share < min_share)
        ]
    covered = float(np.mean(support >= min_support))
    return Coverage(support, float(min_support), covered, tuple(sparse))


def term_shares(model: FBFRegressor, X: np.ndarray) -> np.ndarray:
    """The share of the samples whose nearest centre is each term, per input.

    Parameters
    ----------
    model : FBFRegressor
        Fitted.
    X : numpy.ndarray of shape (n_samples, n_inputs)

    Returns
    -------
    numpy.ndarray of shape (n_inputs, n_mf)
    """
    z = X * model.scale_ + model.offset_
    centres = model.centres_[0]
    nearest = np.abs(z[:, :, None] - centres[None, None, :]).argmin(axis=2)  # (N, n_in)
    return np.stack([np.bincount(col, minlength=centres.size) / len(z) for col in nearest.T])


def sparse_terms_note(model: FBFRegressor, X: np.ndarray, names: Sequence[str]) -> str:
    """Which inputs leave some of their terms with < 1 % of the samples (for a warning).

    Parameters
    ----------
    model : FBFRegressor
        Fitted.
    X : numpy.ndarray of shape (n_samples, n_inputs)
    names : sequence of str
        One name per input, e.g. ``"theta'"``.

    Returns
    -------
    str
    """
    notes = []
    for i, share in enumerate(term_shares(model, X)):
        empty = int((share < 0.01).sum())
        if empty:
            lo, hi = float(X[:, i].min()), float(X[:, i].max())
            notes.append(
                f"feature {i} ({names[i]}) has {empty} of {share.size} terms with < 1 % of the "
                f"samples (its data span [{lo:.3g}, {hi:.3g}] unevenly)"
            )
    if not notes:
        return "every term of every feature has data: the rules are excited only in combination"
    return "; ".join(notes) + ": widen IdentificationRecipe(region=...) or the excitation"
