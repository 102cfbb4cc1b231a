import numpy as np
import pytest

from nimc_toolbox.exceptions import (
    FileFormatError,
    InvalidParameterError,
    NonFiniteError,
    NotFittedError,
    RLSWindupWarning,
    ShapeError,
)
from nimc_toolbox.fuzzy import FBFRegressor, batch_least_squares

RANGE = [[-1.0, 1.0], [-2.0, 2.0]]


def true_model(seed=0, **kw):
    """An FBF with known random consequents: the data it makes are exactly representable."""
    rng = np.random.default_rng(seed)
    model = FBFRegressor(input_range=RANGE, **kw)
    X = rng.uniform([-1, -2], [1, 2], size=(400, 2))
    model.fit(X, np.zeros(400))
    model.theta_ = rng.standard_normal(model.n_rules_)
    return model, X


def test_fit_recovers_the_consequents_of_an_fbf():
    truth, X = true_model()
    y = truth.predict(X)
    model = FBFRegressor(input_range=RANGE).fit(X, y)
    np.testing.assert_allclose(model.theta_, truth.theta_, rtol=1e-6, atol=1e-7)
    assert model.rank_ == 25
    assert np.isfinite(model.cond_) and model.cond_ > 1
    assert model.fit_residual_rms_ < 1e-10


def test_single_row_fast_path_equals_batch_path():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, size=(200, 3))
    model = FBFRegressor().fit(X, np.sin(X).sum(axis=1))
    batch = model.predict(X)
    rows = np.array([model.predict_one(x) for x in X])
    np.testing.assert_allclose(rows, batch, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(model.predict(X[:1]), batch[:1], rtol=1e-12)


def test_rls_continuing_a_fit_on_the_first_rows_equals_the_fit_on_all_rows():
    rng = np.random.default_rng(1)
    X = rng.uniform([-1, -2], [1, 2], size=(600, 2))
    y = np.sin(3 * X[:, 0]) + X[:, 0] * X[:, 1] + 0.05 * rng.standard_normal(600)
    n0 = 100
    rls = FBFRegressor(input_range=RANGE, delta=1e-12).fit(X[:n0], y[:n0])
    assert rls.rank_ == rls.n_rules_  # the seed fit must be well posed for exactness
    rls.partial_fit(X[n0:], y[n0:])
    batch = FBFRegressor(input_range=RANGE, delta=1e-12).fit(X, y)
    np.testing.assert_allclose(rls.theta_, batch.theta_, rtol=1e-8)
    assert rls.n_updates_ == 500


def test_partial_fit_from_scratch_is_ridge_regression():
    rng = np.random.default_rng(2)
    X = rng.uniform([-1, -2], [1, 2], size=(50, 2))
    y = np.cos(2 * X[:, 1]) * X[:, 0]
    model = FBFRegressor(input_range=RANGE, delta=1e-3).partial_fit(X, y)
    P = model.basis(X)
    ridge = np.linalg.solve(P.T @ P + 1e-3 * np.eye(25), P.T @ y)
    np.testing.assert_allclose(model.theta_, ridge, rtol=1e-8, atol=1e-10)


def test_forgetting_recovers_from_a_parameter_jump():
    before, X = true_model(seed=4)
    after, _ = true_model(seed=5)
    rng = np.random.default_rng(6)
    model = FBFRegressor(input_range=RANGE, forgetting=0.98).fit(X, before.predict(X))
    np.testing.assert_allclose(model.theta_, before.theta_, rtol=1e-5, atol=1e-6)
    stream = rng.uniform([-1, -2], [1, 2], size=(800, 2))
    target = after.predict(stream)
    scale = np.abs(after.theta_).max()
    recovered_at = None
    for k in range(stream.shape[0]):
        model.partial_fit(stream[k : k + 1], target[k : k + 1])
        if np.abs(model.theta_ - after.theta_).max() <= 0.01 * scale:
            recovered_at = k + 1
            break
    # Forgetting 0.98 weighs the 400 old samples by 0.98^k against ~1/(1 - 0.98) = 50
    # new ones: they fall to 1 % of the new information after k = 331 samples. Measured:
    # 452 (rules at the edges of the range are excited less than the central ones).
    assert recovered_at is not None and 331 <= recovered_at <= 500, recovered_at
    no_forgetting = FBFRegressor(input_range=RANGE).fit(X, before.predict(X))
    no_forgetting.partial_fit(stream[:recovered_at], target[:recovered_at])
    assert np.abs(no_forgetting.theta_ - after.theta_).max() > 0.1 * scale


def test_windup_guard_in_the_regressor():
    model = FBFRegressor(input_range=RANGE, forgetting=0.95, max_trace=1e5)
    model.fit(np.array([[0.0, 0.0], [0.5, 1.0], [-0.5, -1.0]]), np.zeros(3))
    X = np.tile([[0.2, 0.3]], (3000, 1))  # the same point, again and again
    with pytest.warns(RLSWindupWarning):
        model.partial_fit(X, np.ones(3000))
    assert model.n_windup_ > 2000
    trace0 = np.trace(batch_least_squares(model.basis(X[:1]), np.zeros(1), model.delta).Q)
    assert np.trace(model.Q_) <= max(1e5, trace0) * (1 + 1e-9)
    assert np.abs(model.Q_ - model.Q_.T).max() <= 1e-12 * np.abs(model.Q_).max()  # round-off only
    assert model.predict(X[:1])[0] == pytest.approx(1.0, abs=1e-6)


def test_input_range_from_data_has_the_documented_margin():
    X = np.array([[0.0, 5.0], [10.0, 5.0]])
    model = FBFRegressor(margin=0.1).fit(X, [0.0, 1.0])
    np.testing.assert_allclose(model.input_range_, [[-1.0, 11.0], [4.0, 6.0]])


def test_partial_fit_never_rescales():
    model = FBFRegressor().fit(np.array([[0.0], [1.0], [2.0]]), [0.0, 1.0, 2.0])
    before = model.input_range_.copy()
    model.partial_fit(np.array([[50.0]]), [50.0])
    np.testing.assert_array_equal(model.input_range_, before)


def test_outside_the_range_the_output_is_finite_and_flat():
    rng = np.random.default_rng(7)
    X = rng.uniform(-1, 1, size=(300, 1))
    model = FBFRegressor(input_range=[[-1, 1]]).fit(X, X[:, 0] ** 3)
    far = model.predict(np.array([[10.0], [1e5], [1e300]]))
    assert np.all(np.isfinite(far))
    edge_rule = model.theta_[-1]
    np.testing.assert_allclose(far[1:], edge_rule, rtol=1e-12)
    assert model.predict_one([-1e300]) == pytest.approx(model.theta_[0], rel=1e-12)


def test_rules_print_as_linguistic_rules():
    model = FBFRegressor(
        n_mf=3, input_range=[[0, 1], [0, 1]], feature_names=["theta", "dtheta"], target_name="u"
    )
    model.fit(np.array([[0.0, 0.0], [1.0, 1.0]]), [0.0, 1.0])
    model.theta_ = np.arange(9) / 4
    rules = model.rules(precision=2)
    assert len(rules) == 9
    assert rules[0] == "IF theta is N and dtheta is N THEN u = 0"
    assert rules[5] == "IF theta is ZE and dtheta is P THEN u = 1.2"
    assert rules[8] == "IF theta is P and dtheta is P THEN u = 2"


def test_save_and_load_round_trip_exactly(tmp_path):
    rng = np.random.default_rng(8)
    X = rng.uniform(-1, 1, size=(100, 3))
    model = FBFRegressor(n_mf=4, sigma=2.5, forgetting=0.99, feature_names=["a", "b", "c"])
    model.fit(X, X.sum(axis=1)).partial_fit(X[:10], X[:10].sum(axis=1) + 1)
    path = model.save(tmp_path / "model")
    assert path.name == "model.npz"
    loaded = FBFRegressor.load(path)
    np.testing.assert_array_equal(loaded.theta_, model.theta_)
    np.testing.assert_array_equal(loaded.Q_, model.Q_)
    np.testing.assert_array_equal(loaded.input_range_, model.input_range_)
    assert loaded.get_params() == {**model.get_params(), "domain": (-6.0, 6.0)}
    assert (loaded.rank_, loaded.cond_, loaded.n_updates_) == (model.rank_, model.cond_, 10)
    Xt = rng.uniform(-2, 2, size=(50, 3))
    np.testing.assert_array_equal(loaded.predict(Xt), model.predict(Xt))


def test_load_rejects_other_npz_files(tmp_path):
    np.savez(tmp_path / "other.npz", meta=np.array('{"format": "x"}'))
    with pytest.raises(FileFormatError, match="not a saved FBFRegressor"):
        FBFRegressor.load(tmp_path / "other.npz")


def test_default_sigma_is_the_centre_spacing():
    model = FBFRegressor().fit(np.array([[0.0], [1.0]]), [0.0, 1.0])
    assert model.sigma_ == 3.0
    np.testing.assert_array_equal(model.centres_[0], [-6, -3, 0, 3, 6])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_mf": 0}, "n_mf must be an integer >= 1"),
        ({"n_mf": 2.5}, "n_mf must be an integer"),
        ({"domain": (1, -1)}, "low < high"),
        ({"sigma": 0.0}, "sigma must be > 0"),
        ({"forgetting": 0.0}, r"forgetting must lie in \(0, 1\]"),
        ({"forgetting": 1.5}, r"forgetting must lie in \(0, 1\]"),
        ({"delta": -1.0}, "delta must be > 0"),
        ({"input_range": [[1.0, 0.0]]}, "row 0 must have low < high"),
        ({"margin": -0.1}, "margin must be >= 0"),
    ],
)
def test_invalid_hyper_parameters_raise_at_fit_and_set_params(kwargs, match):
    model = FBFRegressor(**kwargs)  # scikit-learn: __init__ only stores
    assert model.get_params()[next(iter(kwargs))] is next(iter(kwargs.values()))
    with pytest.raises(InvalidParameterError, match=match):
        model.fit(np.zeros((3, 1)), np.zeros(3))
    assert not hasattr(model, "theta_")
    with pytest.raises(InvalidParameterError, match=match):
        FBFRegressor().set_params(**kwargs)


def test_bad_data_raise_clear_errors():
    model = FBFRegressor()
    with pytest.raises(NotFittedError, match="before predict"):
        model.predict([[0.0, 1.0]])
    with pytest.raises(NotFittedError, match="needs input_range"):
        model.partial_fit([[0.0]], [1.0])
    with pytest.raises(ShapeError, match="X must be a 2-D array"):
        model.fit([0.0, 1.0], [0.0, 1.0])
    with pytest.raises(ShapeError, match="X has 2 samples but y has 3"):
        model.fit([[0.0], [1.0]], [0.0, 1.0, 2.0])
    with pytest.raises(NonFiniteError, match="X must be finite"):
        model.fit([[0.0], [np.nan]], [0.0, 1.0])
    with pytest.raises(NonFiniteError, match="y must be finite"):
        model.fit([[0.0], [1.0]], [0.0, np.inf])
    model.fit([[0.0, 0.0], [1.0, 1.0]], [0.0, 1.0])
    with pytest.raises(ShapeError, match="X has 3 features"):
        model.predict([[0.0, 1.0, 2.0]])
    with pytest.raises(ShapeError, match=r"x must have shape \(2,\)"):
        model.predict_one([0.0])
    with pytest.raises(NonFiniteError, match=r"X must be finite; found nan at index \(0, 0\)"):
        model.predict([[np.nan, 0.0]])
    with pytest.raises(NonFiniteError, match="X must be finite"):
        model.predict([[np.nan, 0.0], [0.0, 0.0]])
    with pytest.raises(InvalidParameterError, match="max_rules"):
        FBFRegressor(n_mf=5, max_rules=100).fit(np.zeros((2, 3)), [0.0, 1.0])
    with pytest.raises(InvalidParameterError, match="unknown parameter 'nmf'"):
        model.set_params(nmf=3)


def test_repr_and_params_follow_scikit_learn():
    model = FBFRegressor(n_mf=7, forgetting=0.99)
    assert repr(model) == "FBFRegressor(n_mf=7, forgetting=0.99)"
    assert model.get_params()["n_mf"] == 7
    assert model.set_params(n_mf=3).n_mf == 3


def test_plots_draw_the_terms_and_the_surface():
    rng = np.random.default_rng(9)
    X = rng.uniform([-1, -2], [1, 2], size=(100, 2))
    model = FBFRegressor(input_range=RANGE, feature_names=["theta", "omega"]).fit(X, X[:, 0])
    ax = model.plot_membership(1)
    assert [line.get_label() for line in ax.get_lines()] == ["NB", "NS", "ZE", "PS", "PB"]
    assert ax.get_xlabel() == "omega"
    peak_x = ax.get_lines()[2].get_xdata()[np.argmax(ax.get_lines()[2].get_ydata())]
    assert peak_x == pytest.approx(0.0, abs=0.01)  # ZE sits at the middle of [-2, 2]
    ax3 = model.plot_surface((0, 1))
    assert ax3.get_zlabel() == "y"
    with pytest.raises(InvalidParameterError, match="input_index"):
        model.plot_membership(2)


def test_single_row_far_outside_in_several_inputs_is_finite():
    rng = np.random.default_rng(11)
    X = rng.uniform(-1, 1, size=(400, 5))
    model = FBFRegressor(input_range=[[-1, 1]] * 5).fit(X, X.sum(axis=1))
    x = np.array([40.0, -40.0, 40.0, 40.0, -40.0])  # each input's memberships ~1e-100
    assert np.isfinite(model.predict_one(x))
    assert model.predict_one(x) == pytest.approx(model.predict(np.tile(x, (2, 1)))[0], rel=1e-12)


def test_basis_row_equals_the_batch_basis():
    rng = np.random.default_rng(12)
    X = rng.uniform(-2, 2, size=(50, 3))
    model = FBFRegressor(input_range=[[-1, 1]] * 3).fit(X, X[:, 0])
    for x in X[:5]:
        np.testing.assert_allclose(model.basis_row(x), model.basis(x[None])[0], rtol=1e-12)
    far = np.array([1e6, 0.0, -1e300])
    np.testing.assert_allclose(model.basis_row(far), model.basis(far[None])[0], rtol=1e-12)
