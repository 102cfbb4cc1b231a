"""The QR least squares against the SVD one and independent references (numpy lstsq/pinv).

Full-rank, rank-deficient (an exact column dependence; an FBF basis with rules no
sample reaches) and under-determined regressors; several outputs on one factor.
"""

import warnings

import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError, NonFiniteError
from nimc_toolbox.fuzzy import (
    FBFRegressor,
    batch_least_squares,
    batch_least_squares_shared,
    fbf_basis,
    fit_shared,
    grid_centres,
)

DELTA = 1e-6


def _full_rank():
    rng = np.random.default_rng(10)
    P = rng.random((300, 30))
    return P, rng.standard_normal(300)


def _dependent():
    P, y = _full_rank()
    P = P.copy()
    P[:, 7] = P[:, 3] - 2.0 * P[:, 11]  # rank 29
    return P, y


def _barely_deficient():
    """One singular value just below the rank tolerance: no condition estimate proves it."""
    rng = np.random.default_rng(15)
    U, _ = np.linalg.qr(rng.standard_normal((200, 20)))
    V, _ = np.linalg.qr(rng.standard_normal((20, 20)))
    s = np.linspace(2.0, 1.0, 20)
    s[-1] = 0.5 * 200 * np.finfo(float).eps * s[0]
    return (U * s) @ V.T, rng.standard_normal(200)


def _unreached():
    """A 2-input, 7-term FBF basis on data in one corner: far rules get no weight."""
    rng = np.random.default_rng(11)
    centres = np.tile(grid_centres(7, (-6.0, 6.0)), (2, 1))
    z = rng.uniform(-6.0, -2.0, size=(400, 2))
    P = fbf_basis(z, centres, np.full(2, 1.0))
    y = np.sin(z[:, 0]) + 0.1 * z[:, 1] ** 2
    return P, y


def _covariance(P):
    return np.linalg.inv(P.T @ P + DELTA * np.eye(P.shape[1]))


@pytest.mark.parametrize("case", [_full_rank, _dependent, _barely_deficient, _unreached])
@pytest.mark.parametrize("solver", ["qr", "svd"])
def test_each_solver_gives_the_minimum_norm_solution_of_numpy(case, solver):
    P, y = case()
    res = batch_least_squares(P, y, DELTA, solver=solver)
    tol = max(P.shape) * np.finfo(float).eps
    want, *_ = np.linalg.lstsq(P, y, rcond=tol)  # independent: numpy's gelsd, same rule
    np.testing.assert_allclose(res.theta, want, rtol=1e-7, atol=1e-9 * np.abs(want).max())
    assert res.rank == np.linalg.matrix_rank(P)
    np.testing.assert_allclose(res.Q, _covariance(P), rtol=1e-6, atol=1e-9 / DELTA)
    resid = y - P @ want
    assert res.residual_rms == pytest.approx(np.sqrt(np.mean(resid**2)), rel=1e-9)


def test_the_cases_are_what_they_claim():
    assert np.linalg.matrix_rank(_full_rank()[0]) == 30
    assert np.linalg.matrix_rank(_dependent()[0]) == 29
    assert np.linalg.matrix_rank(_barely_deficient()[0]) == 19
    P, _ = _unreached()
    assert np.linalg.matrix_rank(P) < P.shape[1]
    assert (P.max(axis=0) < 1e-12).sum() >= 10  # rules no sample reaches


@pytest.mark.parametrize("case", [_full_rank, _dependent, _barely_deficient, _unreached])
def test_qr_and_svd_agree_to_round_off(case):
    P, y = case()
    a = batch_least_squares(P, y, DELTA, solver="qr")
    b = batch_least_squares(P, y, DELTA, solver="svd")
    np.testing.assert_allclose(a.theta, b.theta, rtol=1e-9, atol=1e-12 * np.abs(b.theta).max())
    np.testing.assert_allclose(a.Q, b.Q, rtol=1e-8, atol=1e-12 / DELTA)
    np.testing.assert_allclose(a.singular_values, b.singular_values, rtol=1e-9, atol=1e-15)
    assert a.rank == b.rank
    assert a.cond == pytest.approx(b.cond, rel=1e-6) or a.cond == b.cond == np.inf


def test_unreached_rules_keep_the_minimum_norm_answer_zero():
    """Rules no sample reaches get (almost) nothing, as the pseudo-inverse gives them."""
    P, y = _unreached()
    far = P.max(axis=0) < 1e-12
    res = batch_least_squares(P, y, DELTA, solver="qr")
    pinv = np.linalg.pinv(P, rcond=max(P.shape) * np.finfo(float).eps) @ y
    np.testing.assert_allclose(res.theta[far], pinv[far], atol=1e-9 * np.abs(pinv).max())
    assert np.abs(res.theta[far]).max() < 1e-3 * np.abs(res.theta[~far]).max()


def test_full_rank_cond_is_that_of_the_gram_matrix():
    P, y = _full_rank()
    res = batch_least_squares(P, y, DELTA)
    assert res.cond == pytest.approx(np.linalg.cond(P.T @ P), rel=1e-6)


def test_fewer_samples_than_parameters_interpolate_with_the_pseudo_inverse():
    rng = np.random.default_rng(12)
    P, y = rng.random((8, 20)), rng.standard_normal(8)
    res = batch_least_squares(P, y, 1e-3, solver="qr")
    np.testing.assert_allclose(res.theta, np.linalg.pinv(P) @ y, rtol=1e-9, atol=1e-12)
    assert res.rank == 8 and res.cond == np.inf


@pytest.mark.parametrize("case", [_full_rank, _unreached])
def test_shared_outputs_equal_separate_fits_with_their_own_covariance(case):
    P, y = case()
    Y = np.column_stack([y, np.cos(3 * y), y**2])
    shared = batch_least_squares_shared(P, Y, DELTA)
    assert len(shared) == 3
    for j, res in enumerate(shared):
        alone = batch_least_squares(P, Y[:, j], DELTA)
        np.testing.assert_allclose(res.theta, alone.theta, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(res.Q, alone.Q, rtol=1e-9, atol=1e-12 / DELTA)
        assert res.residual_rms == pytest.approx(alone.residual_rms, rel=1e-10)
    shared[0].Q[0, 0] += 1.0  # one model's RLS leaves the others' covariance alone
    assert shared[1].Q[0, 0] != shared[0].Q[0, 0]
    assert shared[2].Q[0, 0] != shared[0].Q[0, 0]


def test_bad_solver_and_shapes_are_refused():
    P, y = _full_rank()
    with pytest.raises(InvalidParameterError, match=r"solver must be one of \['auto', 'qr', "):
        batch_least_squares(P, y, DELTA, solver="lu")
    with pytest.raises(InvalidParameterError, match=r"Y must have shape \(300, n_outputs\)"):
        batch_least_squares_shared(P, y[:10, None], DELTA)
    Y = np.column_stack([y, y])
    Y[4, 1] = np.nan
    with pytest.raises(NonFiniteError, match=r"Y must be finite; found nan at index \(4, 1\)"):
        batch_least_squares_shared(P, Y, DELTA)


def _models(n=2, **kw):
    return [FBFRegressor(n_mf=4, input_range=[[-1, 1]] * 3, **kw) for _ in range(n)]


def test_fit_shared_equals_one_fit_per_model():
    rng = np.random.default_rng(13)
    X = rng.uniform(-1, 1, size=(200, 3))
    Y = np.column_stack([np.sin(2 * X[:, 0]) * X[:, 1], X[:, 2] ** 2 - X[:, 0]])
    shared = fit_shared(_models(), X, Y)
    for j, model in enumerate(shared):
        alone = _models(1)[0].fit(X, Y[:, j], solver="svd")
        np.testing.assert_allclose(model.theta_, alone.theta_, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(model.Q_, alone.Q_, rtol=1e-7, atol=1e-6)
        assert model.rank_ == alone.rank_ == 64
        assert model.cond_ == pytest.approx(alone.cond_, rel=1e-6)
        np.testing.assert_allclose(model.predict(X), alone.predict(X), atol=1e-10)
    assert shared[0].Q_ is not shared[1].Q_
    assert shared[0].input_range_ is not shared[1].input_range_


def test_fit_shared_refuses_models_that_differ_and_keeps_their_fits():
    rng = np.random.default_rng(14)
    X = rng.uniform(-1, 1, size=(100, 3))
    Y = np.column_stack([X[:, 0], X[:, 1]])
    a, b = _models()
    a.fit(X, Y[:, 0])
    theta = a.theta_.copy()
    b.set_params(delta=1e-3)
    with pytest.raises(InvalidParameterError, match="equal hyper-parameters; model 1"):
        fit_shared([a, b], X, Y)
    with pytest.raises(InvalidParameterError, match="solver must be one of"):
        fit_shared([a], X, Y[:, :1], solver="lu")
    c = _models(1)[0]
    with pytest.raises(Exception, match=r"Y must have shape \(n_samples, 2\)"):
        fit_shared([a, c], X, Y[:, 0])
    np.testing.assert_array_equal(a.theta_, theta)
    labelled = _models(1, target_name="other")[0]  # a label is not a hyper-parameter
    fit_shared([a, labelled], X, Y)
    assert labelled.target_name == "other"


def test_fit_warns_once_for_a_rank_deficient_shared_fit():
    X = np.linspace(-1, 1, 20)[:, None].repeat(3, axis=1)  # all three inputs equal
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit_shared(_models(), X, np.column_stack([X[:, 0], -X[:, 0]]))
        _models(1)[0].fit(X, X[:, 0])
    rank = [w for w in caught if "excite only rank" in str(w.message)]
    assert len(rank) == 2  # once for the shared fit, once for the single one
    assert {w.filename for w in rank} == {__file__}  # both point at the caller
