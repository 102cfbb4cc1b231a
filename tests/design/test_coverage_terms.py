"""The share of samples per term and the sparse-terms note (design._coverage)."""

from __future__ import annotations

import numpy as np

from nimc_toolbox.design._coverage import model_coverage, sparse_terms_note, term_shares
from nimc_toolbox.fuzzy import FBFRegressor


def _model_and_data():
    rng = np.random.default_rng(0)
    # input 0 fills [0, 1] evenly; input 1 sits near 0 (with its two ends) so its
    # other four terms hold 0 or 1 sample of 1000 (< 1 %)
    x0 = rng.uniform(0.0, 1.0, 1000)
    x1 = np.concatenate([rng.uniform(0.0, 0.05, 998), [0.5, 1.0]])
    X = np.column_stack([x0, x1])
    model = FBFRegressor(n_mf=5, margin=0.0).fit(X, x0 + x1)
    return model, X


def test_term_shares_by_hand():
    model, X = _model_and_data()
    shares = term_shares(model, X)
    assert shares.shape == (2, 5)
    np.testing.assert_allclose(shares.sum(axis=1), 1.0)
    # by hand: the nearest of 5 evenly spaced centres over each input's [min, max]
    for i in range(2):
        lo, hi = X[:, i].min(), X[:, i].max()
        centres = np.linspace(lo, hi, 5)
        nearest = np.abs(X[:, i, None] - centres[None, :]).argmin(axis=1)
        np.testing.assert_allclose(shares[i], np.bincount(nearest, minlength=5) / len(X))


def test_the_note_names_the_sparse_input_and_coverage_agrees():
    model, X = _model_and_data()
    note = sparse_terms_note(model, X, ["a", "b"])
    assert "feature 1 (b) has 4 of 5 terms" in note and "(a)" not in note
    cover = model_coverage(model, X, ["a", "b"])
    assert len([t for t in cover.sparse_terms if t.startswith("b:")]) == 4
    assert not [t for t in cover.sparse_terms if t.startswith("a:")]
    even = sparse_terms_note(model, X[:, [0, 0]], ["a", "a2"])
    assert even.startswith("every term of every feature has data")
