import warnings

import numpy as np
import pytest

from nimc_toolbox.exceptions import NumericalError, RLSWindupWarning
from nimc_toolbox.fuzzy import batch_least_squares, rls_update


def test_batch_matches_normal_equations_when_well_posed():
    rng = np.random.default_rng(0)
    P = rng.random((200, 12))
    y = rng.standard_normal(200)
    res = batch_least_squares(P, y, delta=1e-9)
    want = np.linalg.solve(P.T @ P, P.T @ y)  # eq 2.41, independent route
    np.testing.assert_allclose(res.theta, want, rtol=1e-9)
    assert res.rank == 12
    np.testing.assert_allclose(res.cond, np.linalg.cond(P.T @ P), rtol=1e-6)
    np.testing.assert_allclose(res.Q, np.linalg.inv(P.T @ P + 1e-9 * np.eye(12)), rtol=1e-7)


def test_rank_deficient_fit_is_the_pseudo_inverse_solution():
    rng = np.random.default_rng(1)
    P = rng.random((8, 20))  # more parameters than samples: P^T P singular (eq 2.42)
    y = rng.standard_normal(8)
    res = batch_least_squares(P, y, delta=1e-3)
    np.testing.assert_allclose(res.theta, np.linalg.pinv(P) @ y, rtol=1e-9, atol=1e-12)
    assert res.rank == 8
    assert res.cond == np.inf
    np.testing.assert_allclose(res.Q, np.linalg.inv(P.T @ P + 1e-3 * np.eye(20)), rtol=1e-8)
    np.testing.assert_allclose(P @ res.theta, y, atol=1e-10)  # interpolates the data


def test_rls_with_unit_forgetting_continues_a_batch_fit_exactly():
    rng = np.random.default_rng(2)
    P = rng.random((500, 25))
    y = P @ rng.standard_normal(25) + 0.1 * rng.standard_normal(500)
    first = batch_least_squares(P[:60], y[:60], delta=1e-12)
    theta, Q = first.theta.copy(), first.Q.copy()
    for p, target in zip(P[60:], y[60:], strict=True):
        rls_update(theta, Q, p, target, 1.0)
    full = batch_least_squares(P, y, delta=1e-12)
    np.testing.assert_allclose(theta, full.theta, rtol=1e-8)
    np.testing.assert_allclose(Q, np.linalg.inv(P.T @ P), rtol=1e-6)


def test_rls_update_matches_eq_2_51_written_out():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((6, 6))
    Q0 = A @ A.T + np.eye(6)
    theta0 = rng.standard_normal(6)
    p, y, lam = rng.random(6), 0.7, 0.9
    Qp = Q0 @ p
    Q_want = (Q0 - np.outer(Qp, Qp) / (lam + p @ Qp)) / lam
    theta_want = theta0 + Q_want @ p * (y - p @ theta0)
    theta, Q = theta0.copy(), Q0.copy()
    assert rls_update(theta, Q, p, y, lam) is False
    np.testing.assert_allclose(Q, Q_want, rtol=1e-12)
    np.testing.assert_allclose(theta, theta_want, rtol=1e-12)


def test_windup_guard_bounds_trace_keeps_symmetry_and_warns():
    L = 25
    p = np.zeros(L)
    p[3] = 0.6
    p[4] = 0.4  # one fixed regressor: 23 directions never excited
    theta, Q = np.zeros(L), np.eye(L)
    limit = 1e4
    acted = 0
    with pytest.warns(RLSWindupWarning, match="wind-up safeguard"):
        for _ in range(100_000):
            acted += rls_update(theta, Q, p, 1.0, 0.95, limit)
    assert acted > 90_000
    assert np.trace(Q) <= limit * (1 + 1e-12)
    assert np.abs(Q - Q.T).max() <= 1e-12 * np.abs(Q).max()  # round-off only
    assert np.all(np.linalg.eigvalsh(Q) > 0)
    assert p @ theta == pytest.approx(1.0, abs=1e-6)  # still fits the one direction it sees
    # unexcited directions stay where the bound put them: nothing was rescaled
    np.testing.assert_allclose(np.diag(Q)[10:], np.diag(Q)[10], rtol=1e-12)


def test_no_warning_without_windup():
    rng = np.random.default_rng(4)
    theta, Q = np.zeros(5), np.eye(5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(500):
            rls_update(theta, Q, rng.random(5), 1.0, 0.98, 1e6)


def test_rls_raises_when_covariance_is_not_positive_definite():
    with pytest.raises(NumericalError, match="positive definite"):
        rls_update(np.zeros(2), -np.eye(2) * 10, np.ones(2), 1.0, 1.0)
    with pytest.raises(NumericalError, match="positive definite"):
        rls_update(np.zeros(2), np.full((2, 2), np.nan), np.ones(2), 1.0, 1.0)
