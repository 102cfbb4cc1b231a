"""FBFRegressor's public state: get_state / from_state round trips, from_parameters."""

import json
import math

import numpy as np
import pytest

from nimc_toolbox._files import write_npz
from nimc_toolbox.exceptions import (
    FileFormatError,
    InvalidParameterError,
    NonFiniteError,
    NotFittedError,
    ShapeError,
)
from nimc_toolbox.fuzzy import FBFRegressor

XT = np.array([[-1.5, 0.3], [0.0, 0.0], [0.7, -1.9], [3.0, 5.0]])


def model(seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform([-1, -2], [1, 2], size=(60, 2))
    m = FBFRegressor(n_mf=3, forgetting=0.99, sigma=2.5, feature_names=["e", "de"])
    return m.fit(X, np.sin(X[:, 0]) + X[:, 1]).partial_fit(X[:5], X[:5, 0])


def assert_same(a, b):
    for name in ("theta_", "Q_", "input_range_", "scale_", "offset_", "centres_"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for name in ("rank_", "n_updates_", "n_windup_", "n_rules_", "sigma_", "n_features_in_"):
        assert getattr(a, name) == getattr(b, name)
    for name in ("cond_", "fit_residual_rms_"):
        x, y = getattr(a, name), getattr(b, name)
        assert x == y or (math.isnan(x) and math.isnan(y))
    X = XT[:, : a.n_features_in_]
    np.testing.assert_array_equal(a.predict(X), b.predict(X))
    for x in X:
        assert a.predict_row(x) == b.predict_row(x)


def restore(m, cls=FBFRegressor):
    meta, arrays = m.get_state()
    return cls.from_state(meta["params"], arrays, {**meta, **arrays})


# ---------------------------------------------------------------- get_state
def test_get_state_is_the_version_2_layout_and_json_able():
    m = model()
    meta, arrays = m.get_state()
    assert sorted(meta) == ["n_updates_", "n_windup_", "params", "rank_"]
    assert (meta["rank_"], meta["n_updates_"]) == (m.rank_, 5)
    assert meta["params"]["domain"] == [-6.0, 6.0] and meta["params"]["sigma"] == 2.5
    assert meta["params"]["feature_names"] == ["e", "de"]
    json.dumps(meta, allow_nan=False)  # plain JSON: no arrays, no NaN tokens
    assert sorted(arrays) == ["Q_", "cond_", "fit_residual_rms_", "input_range_", "theta_"]
    assert arrays["theta_"].shape == (9,) and arrays["Q_"].shape == (9, 9)
    assert arrays["input_range_"].shape == (2, 2)
    assert arrays["cond_"].shape == () and arrays["fit_residual_rms_"].shape == ()
    assert all(a.dtype == np.float64 for a in arrays.values())


def test_get_state_returns_copies():
    m = model()
    theta = m.theta_.copy()
    _, arrays = m.get_state()
    arrays["theta_"][:] = 0.0
    arrays["Q_"][:] = 0.0
    np.testing.assert_array_equal(m.theta_, theta)
    assert m.Q_.any()


def test_get_state_refuses_unfitted_and_stale_models():
    with pytest.raises(NotFittedError, match="before save or get_state"):
        FBFRegressor().get_state()
    m = model()
    m.set_params(n_mf=4)
    with pytest.raises(InvalidParameterError, match="changed after fitting"):
        m.get_state()
    m.set_params(n_mf=3, target_name="u")  # a change that keeps the grid is fine
    assert m.get_state()[0]["params"]["target_name"] == "u"


# ---------------------------------------------------------------- from_state
def test_state_round_trip_is_exact_and_independent():
    m = model()
    back = restore(m)
    assert type(back) is FBFRegressor
    assert_same(back, m)
    assert back.get_params() == {**m.get_params(), "domain": (-6.0, 6.0)}
    back.partial_fit(XT[:2], [0.1, 0.2])  # RLS on the copy leaves the original alone
    assert back.n_updates_ == m.n_updates_ + 2
    assert not np.array_equal(back.theta_, m.theta_)


def test_state_round_trip_keeps_inf_and_nan_statistics():
    rls = FBFRegressor(n_mf=3, input_range=[[-1, 1]], delta=1e-3)
    rls.partial_fit(np.array([[0.1], [0.5]]), [1.0, 2.0])
    back = restore(rls)
    assert back.cond_ == math.inf and math.isnan(back.fit_residual_rms_)
    assert_same(back, rls)


def test_from_state_builds_the_class_it_is_called_on():
    class Mine(FBFRegressor):
        pass

    back = restore(model(), Mine)
    assert type(back) is Mine
    assert_same(back, model())


def test_from_state_copies_its_arrays():
    meta, arrays = model().get_state()
    back = FBFRegressor.from_state(meta["params"], arrays, {**meta, **arrays})
    for name in ("theta_", "Q_", "input_range_"):
        assert not np.shares_memory(getattr(back, name), arrays[name])


def test_from_state_accepts_plain_numbers_and_lists():
    m = model()
    meta, arrays = m.get_state()
    stats = {**meta, "cond_": float(m.cond_), "fit_residual_rms_": float(m.fit_residual_rms_)}
    plain = {k: arrays[k].tolist() for k in ("input_range_", "theta_", "Q_")}
    assert_same(FBFRegressor.from_state(meta["params"], plain, stats), m)


def _damage(kind):
    meta, arrays = model().get_state()
    params, stats = dict(meta["params"]), {**meta, **arrays}
    if kind == "unknown param":
        params["colour"] = "red"
    elif kind == "bad param":
        params["n_mf"] = "five"
    elif kind == "missing Q_":
        del arrays["Q_"]
    elif kind == "nan theta_":
        arrays["theta_"][4] = np.nan
    elif kind == "inf Q_":
        arrays["Q_"][2, 7] = np.inf
    elif kind == "bool theta_":
        arrays["theta_"] = arrays["theta_"] > 0
    elif kind == "short theta_":
        arrays["theta_"] = arrays["theta_"][:5]
    elif kind == "flat input_range_":
        arrays["input_range_"] = arrays["input_range_"].ravel()
    elif kind == "reversed input_range_":
        arrays["input_range_"] = arrays["input_range_"][:, ::-1].copy()
    elif kind == "three inputs":
        arrays["input_range_"] = np.vstack([arrays["input_range_"], [[0.0, 1.0]]])
    elif kind == "missing rank_":
        del stats["rank_"]
    elif kind == "negative count":
        stats["n_updates_"] = -1
    elif kind == "bool count":
        stats["n_windup_"] = True
    elif kind == "text cond_":
        stats["cond_"] = "big"
    return params, arrays, stats


DAMAGE = [
    ("unknown param", InvalidParameterError, "saved hyper-parameters are invalid"),
    ("bad param", InvalidParameterError, "saved hyper-parameters are invalid .*n_mf"),
    ("missing Q_", InvalidParameterError, r"without the arrays \['Q_'\]"),
    ("nan theta_", NonFiniteError, r"theta_ holds nan at index \(4,\)"),
    ("inf Q_", NonFiniteError, r"Q_ holds inf at index \(2, 7\)"),
    ("bool theta_", InvalidParameterError, "theta_ has dtype bool, not float"),
    ("short theta_", ShapeError, r"theta_ \(5,\) and Q_ \(9, 9\) do not fit the 9 rules"),
    ("flat input_range_", ShapeError, r"input_range_ has shape \(4,\)"),
    ("reversed input_range_", InvalidParameterError, "rule grid is invalid .*low < high"),
    ("three inputs", InvalidParameterError, "rule grid is invalid .*feature_names has 2"),
    ("missing rank_", InvalidParameterError, "fit statistics are damaged .*rank_"),
    ("negative count", InvalidParameterError, "fit statistics are damaged .*count"),
    ("bool count", InvalidParameterError, "fit statistics are damaged .*count"),
    ("text cond_", InvalidParameterError, "fit statistics are damaged .*number"),
]


@pytest.mark.parametrize(("kind", "error", "match"), DAMAGE, ids=[d[0] for d in DAMAGE])
def test_from_state_refuses_damaged_states_with_typed_errors(kind, error, match):
    with pytest.raises(error, match=match):
        FBFRegressor.from_state(*_damage(kind))


def test_from_state_needs_mappings():
    meta, arrays = model().get_state()
    with pytest.raises(InvalidParameterError, match="stats must be a dict"):
        FBFRegressor.from_state(meta["params"], arrays, [1, 2])


def test_a_file_with_a_reversed_range_is_a_file_format_error(tmp_path):
    params, arrays, stats = _damage("reversed input_range_")
    meta = {k: stats[k] for k in ("rank_", "n_updates_", "n_windup_")} | {"params": params}
    path = write_npz(tmp_path / "m.npz", "FBFRegressor", 2, meta, arrays)
    with pytest.raises(FileFormatError, match=r"m\.npz': the saved rule grid is invalid"):
        FBFRegressor.load(path)


# ---------------------------------------------------------------- from_parameters
def test_from_parameters_predicts_like_the_model_with_that_grid():
    m = model()
    built = FBFRegressor.from_parameters(
        theta=m.theta_,
        n_mf=3,
        domain=(-6.0, 6.0),
        sigma=2.5,
        input_range=m.input_range_,
        feature_names=["e", "de"],
    )
    np.testing.assert_array_equal(built.predict(XT), m.predict(XT))
    assert built.rules() == m.rules()
    assert not np.shares_memory(built.theta_, m.theta_)
    np.testing.assert_array_equal(built.Q_, np.eye(9) / built.delta)
    assert (built.rank_, built.n_updates_, built.n_windup_) == (0, 0, 0)
    assert built.cond_ == math.inf and math.isnan(built.fit_residual_rms_)
    assert built.get_params()["max_rules"] == 4096 and built.target_name == "y"
    built.partial_fit(XT[:2], [0.0, 1.0])  # RLS starts from it
    assert built.n_updates_ == 2


def test_from_parameters_round_trips_through_get_state():
    built = FBFRegressor.from_parameters(
        theta=np.arange(4.0), n_mf=2, input_range=[[0, 1], [2, 5]], target_name="u"
    )
    assert_same(restore(built), built)


@pytest.mark.parametrize(
    ("change", "error", "match"),
    [
        (dict(theta=np.zeros(5)), ShapeError, r"theta must have shape \(9,\)"),
        (dict(theta=np.full(9, np.nan)), NonFiniteError, "theta must be finite"),
        (dict(max_rules=8), InvalidParameterError, "9 rules > max_rules=8"),
        (dict(input_range=[[1.0, 0.0], [0, 1]]), InvalidParameterError, "low < high"),
        (dict(input_range=None), InvalidParameterError, "needs the input_range"),
        (dict(n_mf=0), InvalidParameterError, "n_mf must be an integer >= 1"),
        (dict(feature_names=["a"]), InvalidParameterError, "feature_names has 1 names"),
    ],
)
def test_from_parameters_checks_everything(change, error, match):
    kwargs = dict(theta=np.zeros(9), n_mf=3, input_range=[[0, 1], [0, 1]]) | change
    with pytest.raises(error, match=match):
        FBFRegressor.from_parameters(**kwargs)
