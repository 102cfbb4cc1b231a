"""Window and terms chosen by the NIMC run on a forward model of the log."""

from __future__ import annotations

import numpy as np
import pytest

from nimc_toolbox.controllers import FuzzyInverse
from nimc_toolbox.design import identify_from_data
from nimc_toolbox.design._loop_selection import forward_model, loop_score, select_by_loop
from nimc_toolbox.exceptions import InvalidParameterError, NimcError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.fuzzy import FBFRegressor

from .test_closed_loop_data import closed_loop_log


def _features(n: int = 600, seed: int = 0):
    """Samples of y' = -y - 0.3 sin y + 2u over y in [-1, 1] (order 1)."""
    rng = np.random.default_rng(seed)
    y = rng.uniform(-1, 1, n)
    u = rng.uniform(-1.5, 1.5, n)
    return np.column_stack([y, -y - 0.3 * np.sin(y) + 2 * u]), u


def _inverse(D: np.ndarray, u: np.ndarray) -> FuzzyInverse:
    return FuzzyInverse([FBFRegressor(n_mf=4).fit(D, u)], 1, 1)


def test_the_score_ranks_a_good_inverse_above_a_wrong_gain():
    D, u = _features()
    model = forward_model(D, u)
    assert model.order == 1 and model.operating_range[0][0] == pytest.approx(D[:, 0].min())
    F = design_filter(2.0, None, order=1)
    good = loop_score(model, F, _inverse(D, u), 0.05)
    half = loop_score(model, F, _inverse(D, 0.25 * u), 0.05)  # a quarter of the gain
    wrong = loop_score(model, F, _inverse(D, -u), 0.05)  # the gain's sign wrong
    assert good < 1e-4 and half > 10 * good
    assert wrong == float("inf") or wrong > 100 * good


def test_select_by_loop_keeps_the_smallest_score_and_skips_refused_candidates():
    D, u = _features()
    model = forward_model(D, u)
    F = design_filter(2.0, None, order=1)

    class R:
        def __init__(self, inv):
            self.inverse = inv

    gains = {4: 1.0, 6: 0.5, 8: 0.25}

    def build(w, k):
        if k == 5:
            raise NimcError("refused")
        return R(_inverse(D, gains.get(w, 0.1) * u))

    best, scores = select_by_loop(build, 6, (3, 5), model, F, 0.05)
    assert {s[1] for s in scores} == {3}  # n_mf=5 refused, left out
    assert sorted({s[0] for s in scores}) == [4, 6, 9, 12, 18]
    w_best = min(scores, key=lambda s: s[2])[0]
    assert w_best == 4 and best is not None
    assert loop_score(model, F, best.inverse, 0.05) == min(s[2] for s in scores)


def test_select_loop_refuses_what_it_cannot_choose():
    data = closed_loop_log(1, n=400)
    F = design_filter(2.0, None, order=1)
    with pytest.raises(InvalidParameterError, match="select"):
        identify_from_data(data, F, order=1, select="best")
    with pytest.raises(InvalidParameterError, match="window"):
        identify_from_data(data, F, order=1, closed_loop=True, select="loop", window=20)


@pytest.mark.slow
def test_identify_from_data_by_the_loop_picks_the_smallest_score():
    data = closed_loop_log(1)
    res = identify_from_data(
        data, design_filter(2.0, None, order=1), order=1, closed_loop=True, select="loop"
    )
    assert len(res.loop_scores) >= 10
    w, k, s = min(res.loop_scores, key=lambda t: t[2])
    assert np.isfinite(s)
    assert res.window[0] == w and res.inverse.models[0].n_mf == k
    assert "by the loop" in res.notes[-1]
