"""FBFRegressor on bad input: a clear typed error, and nothing lost.

scikit-learn's contract (``__init__`` stores, ``set_params``/``fit`` validate), NaN and
infinity refused with the first bad index, extrapolation exact for every finite input,
rule bases too large for memory refused up front, bools never taken for numbers.
"""

import inspect
import pickle
import time
import warnings

import numpy as np
import pytest

from nimc_toolbox.exceptions import (
    InvalidParameterError,
    NonFiniteError,
    NotFittedError,
    NumericalError,
    ShapeError,
)
from nimc_toolbox.fuzzy import FBFRegressor
from nimc_toolbox.fuzzy import _fbf as fbf_module

RANGE = [[-1.0, 1.0], [-2.0, 2.0]]


def fitted(seed=0, **kw):
    rng = np.random.default_rng(seed)
    X = rng.uniform([-1, -2], [1, 2], size=(80, 2))
    y = np.sin(2 * X[:, 0]) + 0.3 * X[:, 1]
    return FBFRegressor(input_range=RANGE, **kw).fit(X, y), X, y


def snapshot(model):
    """Everything the model holds, as bytes: equal snapshots mean an identical object."""
    return pickle.dumps(model.__dict__)


# ---------------------------------------------------------------------- parameters
def test_get_params_names_come_from_the_init_signature():
    names = [p for p in inspect.signature(FBFRegressor.__init__).parameters if p != "self"]
    model = FBFRegressor(n_mf=3)
    assert list(model.get_params()) == names
    clone = FBFRegressor(**model.get_params())
    assert all(clone.get_params()[k] is v for k, v in model.get_params().items())

    class Wider(FBFRegressor):
        def __init__(self, *, extra=1, **kw):
            super().__init__(**kw)
            self.extra = extra

    assert list(Wider().get_params()) == ["extra"]  # scikit-learn: the subclass's own init


def test_a_failed_set_params_leaves_the_model_exactly_as_it_was():
    model, _, _ = fitted(forgetting=0.99)
    before = snapshot(model)
    with pytest.raises(InvalidParameterError, match=r"forgetting must lie in \(0, 1\], got 2.0"):
        model.set_params(forgetting=2.0)
    assert snapshot(model) == before
    # one bad value among good ones: none is set
    with pytest.raises(InvalidParameterError, match="delta must be > 0"):
        model.set_params(forgetting=0.9, n_mf=3, delta=-1.0)
    assert snapshot(model) == before
    assert model.forgetting == 0.99 and model.n_mf == 5
    model.set_params(forgetting=0.5)
    assert model.forgetting == 0.5


def test_invalid_init_values_are_stored_and_refused_by_fit_and_partial_fit():
    model = FBFRegressor(forgetting=2.0, input_range=RANGE)
    assert model.forgetting == 2.0
    with pytest.raises(InvalidParameterError, match="forgetting"):
        model.fit(np.zeros((3, 2)), np.zeros(3))
    with pytest.raises(InvalidParameterError, match="forgetting"):
        model.partial_fit(np.zeros((3, 2)), np.zeros(3))
    assert not hasattr(model, "theta_") and not hasattr(model, "n_features_in_")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_mf": True}, "n_mf must be an integer"),
        ({"sigma": True}, r"sigma must be a real number, got True \(a bool\)"),
        ({"forgetting": True}, "forgetting must be a real number"),
        ({"delta": "1e-6"}, r"delta must be a real number, got '1e-6' \(str\)"),
        ({"margin": np.nan}, "margin must be finite"),
        ({"max_trace": False}, "max_trace must be a real number"),
        ({"max_rules": 1.5}, "max_rules must be an integer"),
        ({"domain": (False, 6.0)}, r"domain\[0\] must be a real number"),
        ({"domain": "ab"}, "domain must be a pair"),
        ({"input_range": [[True, False]]}, "input_range must hold real numbers"),
        ({"feature_names": "ab"}, "feature_names must be a sequence of str"),
        ({"feature_names": ["e", 3]}, r"feature_names\[1\] must be a non-empty str"),
        ({"feature_names": ["e", "e"]}, "feature_names must be distinct"),
        ({"target_name": 1}, "target_name must be a non-empty str"),
    ],
)
def test_bools_strings_and_other_wrong_types_are_refused(kwargs, match):
    with pytest.raises((InvalidParameterError, NonFiniteError), match=match):
        FBFRegressor().set_params(**kwargs)
    with pytest.raises((InvalidParameterError, NonFiniteError), match=match):
        FBFRegressor(**kwargs).fit(np.array([[0.0, 0.0], [1.0, 1.0]]), [0.0, 1.0])


def test_bool_data_and_flags_are_refused():
    model, _, _ = fitted()
    with pytest.raises(
        InvalidParameterError, match="X must hold real numbers, got an array of bools"
    ):
        model.predict(np.array([[True, False]]))
    with pytest.raises(InvalidParameterError, match="deep must be True or False"):
        model.get_params(deep=1)
    with pytest.raises(InvalidParameterError, match="precision must be an integer"):
        model.rules(precision=True)


# ---------------------------------------------------------------------- NaN and inf
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_update_refuses_a_non_finite_target_or_regressor_and_changes_nothing(bad):
    model, X, _ = fitted(forgetting=0.98)
    p = model.basis_row(X[0])
    before = snapshot(model)
    with pytest.raises(NonFiniteError, match="target must be finite"):
        model.update(p, bad)
    assert snapshot(model) == before
    q = p.copy()
    q[7] = bad
    with pytest.raises(NonFiniteError, match=r"p must be finite; found .* at index 7"):
        model.update(q, 1.0)
    assert snapshot(model) == before


def test_partial_fit_refuses_non_finite_data_before_any_update():
    model, X, y = fitted()
    before = snapshot(model)
    y_bad = y[:10].copy()
    y_bad[3] = np.nan
    with pytest.raises(NonFiniteError, match=r"y must be finite; found nan at index \(3,\)"):
        model.partial_fit(X[:10], y_bad)
    X_bad = X[:10].copy()
    X_bad[6, 1] = -np.inf
    with pytest.raises(NonFiniteError, match=r"X must be finite; found -inf at index \(6, 1\)"):
        model.partial_fit(X_bad, y[:10])
    assert snapshot(model) == before
    fresh = FBFRegressor(input_range=RANGE)
    with pytest.raises(NonFiniteError, match="X must be finite"):
        fresh.partial_fit(X_bad, y[:10])
    assert not hasattr(fresh, "theta_")


def test_a_fit_that_fails_in_least_squares_keeps_the_previous_fit(monkeypatch):
    model, X, y = fitted()
    before = snapshot(model)

    def broken(basis, Y, delta, *, solver, rebuild):
        raise NumericalError("least squares failed: the SVD of P did not converge")

    monkeypatch.setattr(fbf_module, "shared_from_basis", broken)
    with pytest.raises(NumericalError, match="did not converge"):
        model.set_params(n_mf=3).fit(X[:40] * 0.5, y[:40])
    model.set_params(n_mf=5)
    assert snapshot(model) == before


def test_a_failed_fit_keeps_the_previous_fit():
    model, X, y = fitted()
    before = snapshot(model)
    X_bad = X.copy()
    X_bad[11, 0] = np.nan
    with pytest.raises(NonFiniteError, match=r"X must be finite; found nan at index \(11, 0\)"):
        model.fit(X_bad, y)
    with pytest.raises(NonFiniteError, match=r"y must be finite; found inf at index \(0,\)"):
        model.fit(X, np.r_[np.inf, y[1:]])
    with pytest.raises(ShapeError, match="X has 80 samples but y has 79"):
        model.fit(X, y[1:])
    assert snapshot(model) == before
    model.set_params(n_mf=40)  # 1600 rules > max_rules=1000: refused, old fit kept
    model.set_params(max_rules=1000)
    with pytest.raises(InvalidParameterError, match="1600 rules > max_rules=1000"):
        model.fit(X, y)
    assert model.n_rules_ == 25 and model.predict(X[:3]).shape == (3,)


# ---------------------------------------------------------------------- far outside
MAX = np.finfo(float).max
FAR = [1e3, 1e17, 1e50, 1e99, 1e100, 1e200, 1e300, MAX]


@pytest.mark.parametrize("x0", FAR + [-v for v in FAR])
def test_far_outside_every_path_puts_all_weight_on_the_edge_rule(x0):
    model, _, _ = fitted(seed=3)
    model.theta_ = np.random.default_rng(4).standard_normal(25)
    x = np.array([x0, 0.3])
    # the edge term of input 0 takes all weight; input 1 keeps its ordinary memberships
    edge = 4 if x0 > 0 else 0
    inner = model.basis(np.array([[0.0, 0.3]]))[0].reshape(5, 5).sum(axis=0)
    want_p = np.zeros((5, 5))
    want_p[edge] = inner
    want_y = float(want_p.ravel() @ model.theta_)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow or 0/0 warnings on any path
        p_batch = model.basis(x[None])[0]
        p_row = model.basis_row(x.copy())
        y_batch = model.predict(np.vstack([x, x]))
        y_one = model.predict_one(x)
        y_row = model.predict_row(x)
    for p in (p_batch, p_row):
        np.testing.assert_allclose(p, want_p.ravel(), rtol=1e-12, atol=1e-280)
    np.testing.assert_allclose(y_batch, [want_y, want_y], rtol=1e-12, atol=1e-14)
    assert y_one == pytest.approx(want_y, rel=1e-12, abs=1e-14)
    assert y_row == pytest.approx(want_y, rel=1e-12, abs=1e-14)


def test_far_outside_in_every_input_at_once():
    model, _, _ = fitted(seed=5)
    for x in ([MAX, -MAX], [-1e17, 1e99], [1e300, -1e3]):
        x = np.array(x)
        corner = (4 if x[0] > 0 else 0) * 5 + (4 if x[1] > 0 else 0)
        assert model.predict_row(x) == pytest.approx(model.theta_[corner], rel=1e-12)
        assert model.basis_row(x)[corner] == 1.0


# ---------------------------------------------------------------------- rule count
def test_ten_thousand_rules_are_refused_up_front_with_the_cost():
    X = np.random.default_rng(0).uniform(-1, 1, size=(60, 2))
    start = time.perf_counter()
    with pytest.raises(InvalidParameterError) as err:
        FBFRegressor(n_mf=100).fit(X, X[:, 0])
    elapsed = time.perf_counter() - start
    text = str(err.value)
    assert "n_mf=100 with 2 inputs makes 10000 rules > max_rules=4096" in text
    assert "Q_ alone would take 800 MB" in text
    assert "fit on these 60 samples would need about 3.2 GB" in text
    assert elapsed < 0.5, elapsed  # measured ~0.1 ms: nothing is allocated
    with pytest.raises(InvalidParameterError, match="makes 10000 rules"):
        FBFRegressor(n_mf=100, input_range=[[-1, 1]] * 2).partial_fit(X, X[:, 0])


def test_the_default_limit_admits_the_robot_model_and_huge_counts_do_not_overflow():
    assert inspect.signature(FBFRegressor.__init__).parameters["max_rules"].default == 4096
    assert 5**5 <= 4096  # the robot's 5-input, 5-term model of eq 4.12
    X = np.zeros((3, 200)) + np.arange(3)[:, None]
    with pytest.raises(InvalidParameterError, match=f"makes {100**200} rules"):
        FBFRegressor(n_mf=100).fit(X, np.zeros(3))


def test_fit_memory_budget_is_checked_before_the_basis_is_built(monkeypatch):
    monkeypatch.setattr(fbf_module, "MAX_FIT_BYTES", 500_000)
    X = np.random.default_rng(1).uniform(-1, 1, size=(2000, 2))
    model, _, _ = fitted()
    before = snapshot(model)
    with pytest.raises(
        InvalidParameterError, match=r"fit of 2000 samples on 25 rules .* > MAX_FIT_BYTES = 500 kB"
    ):
        model.fit(X, X[:, 0])
    assert snapshot(model) == before
    model.fit(X[:500], X[:500, 0])  # 500 x 25 fits the budget


# ---------------------------------------------------------------------- public seams
def test_scale_and_offset_map_the_input_range_onto_the_domain():
    model, X, _ = fitted()
    assert model.scale_.shape == model.offset_.shape == (2,)
    z = model.input_range_ * model.scale_[:, None] + model.offset_[:, None]
    np.testing.assert_allclose(z, [[-6.0, 6.0], [-6.0, 6.0]], rtol=1e-14, atol=1e-14)
    manual = np.array([model.predict_row(x) for x in X])
    np.testing.assert_allclose(manual, model.predict(X), rtol=1e-12, atol=1e-14)
    assert model._predict_row(X[0]) == model.predict_row(X[0])


def test_predict_row_still_refuses_nan():
    model, _, _ = fitted()
    with pytest.raises(NonFiniteError, match="x must be finite"):
        model.predict_row(np.array([np.nan, 0.0]))
    with pytest.raises(NotFittedError, match="before update"):
        FBFRegressor().update(np.zeros(25), 1.0)


def test_update_checks_lam_and_the_row_length():
    model, X, _ = fitted()
    p = model.basis_row(X[0])
    with pytest.raises(InvalidParameterError, match=r"lam \(forgetting\) must lie in \(0, 1\]"):
        model.update(p, 1.0, lam=1.5)
    with pytest.raises(ShapeError, match=r"p must have shape \(25,\)"):
        model.update(p[:-1], 1.0)


def test_feature_names_must_match_the_inputs():
    model = FBFRegressor(feature_names=["a", "b", "c"])
    with pytest.raises(InvalidParameterError, match="feature_names has 3 names for 2 inputs"):
        model.fit(np.array([[0.0, 0.0], [1.0, 1.0]]), [0.0, 1.0])


def test_plot_grid_sizes_refuse_bools():
    model, _, _ = fitted()
    with pytest.raises(InvalidParameterError, match="n must be an integer >= 2"):
        model.plot_surface((0, 1), n=True)
    with pytest.raises(InvalidParameterError, match="dims must be two different inputs"):
        model.plot_surface((0, True))
    with pytest.raises(InvalidParameterError, match="input_index must be in"):
        model.plot_membership(True)
    with pytest.raises(InvalidParameterError, match="fixed must hold real numbers"):
        model.plot_surface((0, 1), fixed=[True, False])
