"""The ridge (Tikhonov) option of the FBF fit: closed form, GCV, priors, default off."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.fuzzy import FBFRegressor, batch_least_squares
from nimc_toolbox.fuzzy._basis import fbf_basis
from nimc_toolbox.fuzzy._ridge import GRID, affine_prior, ridge_fit, rule_centres


def _problem(n: int = 60, L: int = 9, seed: int = 0):
    rng = np.random.default_rng(seed)
    P = rng.random((n, L))
    P /= P.sum(axis=1, keepdims=True)
    Y = rng.standard_normal((n, 2))
    theta0 = rng.standard_normal((L, 2))
    return P, Y, theta0


def test_fixed_strength_is_the_normal_equations_solution():
    P, Y, theta0 = _problem()
    lam = 0.3
    theta, used = ridge_fit(P, Y, theta0, lam)
    A = P.T @ P + lam * np.eye(P.shape[1])
    expect = np.linalg.solve(A, P.T @ Y + lam * theta0)
    np.testing.assert_allclose(theta, expect, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(used, [lam, lam])


def test_gcv_picks_the_grid_minimum_of_the_explicit_hat_matrix():
    P, Y, theta0 = _problem(n=40, L=12, seed=3)
    Y = P @ theta0 + 0.3 * np.random.default_rng(4).standard_normal(Y.shape)
    _, lam = ridge_fit(P, Y, theta0 * 0, "gcv")
    n = P.shape[0]
    lams = GRID * np.linalg.svd(P, compute_uv=False)[0] ** 2
    for j in range(Y.shape[1]):
        scores = []
        for a in lams:
            H = P @ np.linalg.solve(P.T @ P + a * np.eye(P.shape[1]), P.T)
            r = Y[:, j] - H @ Y[:, j]
            scores.append(n * (r @ r) / (n - np.trace(H)) ** 2)
        assert lam[j] == pytest.approx(lams[int(np.argmin(scores))])
    # noise of sd 0.3 on a well-posed problem: GCV shrinks, but not to the prior
    assert (lam > lams[0]).all() and (lam < lams[-1]).all()


def test_rule_centres_are_in_rule_order():
    m = FBFRegressor(n_mf=3, input_range=[(0.0, 2.0), (-5.0, 5.0)])
    X = np.random.default_rng(0).uniform([0, -5], [2, 5], (50, 2))
    m.fit(X, X[:, 0])
    C = rule_centres(m.centres_, m.scale_, m.offset_)
    assert C.shape == (9, 2)
    np.testing.assert_allclose(C[[0, 1, 3, 8]], [[0, -5], [0, 0], [1, -5], [2, 5]])
    P = fbf_basis(m._scaled(C), m.centres_, m._sigmas)
    np.testing.assert_array_equal(P.argmax(axis=1), np.arange(9))


def test_affine_prior_fills_rules_the_data_leave_empty():
    rng = np.random.default_rng(1)
    X = rng.uniform(-1.0, -0.3, (200, 2))  # the data fill a corner of the grid
    y = 2.0 * X[:, 0] - X[:, 1] + 0.5
    rng_ = [(-1.0, 1.0), (-1.0, 1.0)]
    far = np.array([[0.9, 0.9]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = FBFRegressor(n_mf=5, input_range=rng_).fit(X, y)
    aff = FBFRegressor(n_mf=5, input_range=rng_).fit(X, y, ridge="gcv", prior="affine")
    zero = FBFRegressor(n_mf=5, input_range=rng_).fit(X, y, ridge="gcv", prior="zero")
    truth = 2.0 * 0.9 - 0.9 + 0.5
    assert abs(aff.predict(far)[0] - truth) < 0.15  # an FBF of affine rules is near-affine
    assert abs(zero.predict(far)[0]) < 0.5  # pulled toward zero, far from the trend
    assert abs(plain.predict(far)[0] - truth) > 0.5
    C = rule_centres(aff.centres_, aff.scale_, aff.offset_)
    np.testing.assert_allclose(aff.theta_[-1], affine_prior(X, y[:, None], C[-1:])[0, 0], atol=1e-3)
    assert aff.ridge_ > 0


def test_default_is_the_unregularised_fit():
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (80, 2))
    y = np.sin(3 * X[:, 0]) * X[:, 1]
    m = FBFRegressor(n_mf=4).fit(X, y)
    P = m.basis(X)
    np.testing.assert_array_equal(m.theta_, batch_least_squares(P, y, m.delta).theta)
    assert not hasattr(m, "ridge_")
    r = FBFRegressor(n_mf=4).fit(X, y, ridge=1e-3)
    assert r.ridge_ == 1e-3 and not np.allclose(r.theta_, m.theta_)


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        ({"ridge": -1.0}, "ridge"),
        ({"ridge": "loo"}, "ridge"),
        ({"ridge": 1.0, "prior": "x"}, "prior"),
    ],
)
def test_bad_ridge_arguments_are_refused(kw, word):
    X = np.random.default_rng(0).uniform(-1, 1, (30, 1))
    with pytest.raises(InvalidParameterError, match=word):
        FBFRegressor(n_mf=3).fit(X, X[:, 0], **kw)
