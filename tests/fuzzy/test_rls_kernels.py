"""The large-L RLS step (fuzzy/_rls_kernels.py) against eq 2.51 written out here.

The one-sweep path is taken above ``FUSED_MIN`` parameters (1024); the tests lower the
threshold (and the block size, so that several blocks and a ragged last one run) to
exercise it on a small covariance.
"""

import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

from nimc_toolbox.exceptions import NonFiniteError, NumericalError, RLSWindupWarning
from nimc_toolbox.fuzzy import _least_squares, _rls_kernels, rls_update

N = 53
ROWS = 5  # rows per block: 10 full blocks and a last one of 3


@pytest.fixture
def fused(monkeypatch):
    """Take the large-L path at N parameters; count the calls of the one-sweep pass."""
    monkeypatch.setattr(_rls_kernels, "FUSED_MIN", N - 1)
    monkeypatch.setattr(_rls_kernels, "BLOCK_BYTES", 8 * N * ROWS)
    calls = []
    inner = _rls_kernels.downdate_scaled

    def counted(Q, a, lam):
        calls.append(lam)
        inner(Q, a, lam)

    monkeypatch.setattr(_rls_kernels, "downdate_scaled", counted)
    return calls


def spd(rng, n):
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    return np.ascontiguousarray(A @ A.T + 0.5 * np.eye(n))


def reference_step(theta, Q, p, y, lam, max_trace):
    """Eq 2.51 in numpy, float64, with the constant-trace forgetting factor found by
    root bracketing (not the closed-form quadratic of rls_update)."""
    qp = Q @ p
    r = p @ qp

    def trace_after(lam_t):
        return (np.trace(Q) - qp @ qp / (lam_t + r)) / lam_t

    acted = lam < 1.0 and trace_after(lam) > max_trace
    if acted:
        lam = (
            1.0
            if trace_after(1.0) > max_trace
            else brentq(lambda x: trace_after(x) - max_trace, lam, 1.0, xtol=1e-15, rtol=1e-15)
        )
    K = qp / (lam + r)
    theta = theta + K * (y - p @ theta)
    Q = (Q - np.outer(K, qp)) / lam
    return theta, Q, acted


@pytest.mark.parametrize("lam", [0.9, 1.0])
def test_fused_step_matches_eq_2_51_including_the_windup_safeguard(fused, lam):
    rng = np.random.default_rng(7)
    Q = spd(rng, N)
    theta = rng.standard_normal(N)
    max_trace = 1.3 * float(np.trace(Q))
    Q_ref, theta_ref = Q.copy(), theta.copy()
    acted = acted_ref = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RLSWindupWarning)
        for k in range(300):
            p = np.zeros(N)
            excited = N if k % 50 == 0 else 20  # most steps leave 33 directions unexcited
            p[:excited] = rng.random(excited)
            p /= p.sum()
            y = float(rng.standard_normal())
            acted += rls_update(theta, Q, p, y, lam, max_trace)
            theta_ref, Q_ref, a = reference_step(theta_ref, Q_ref, p, y, lam, max_trace)
            acted_ref += a
    assert len(fused) == 300  # the one-sweep path ran every step
    assert acted == acted_ref
    if lam < 1.0:
        assert acted > 100  # the safeguard acted (and held the trace)
        assert float(np.trace(Q)) <= max_trace * (1 + 1e-12)
    np.testing.assert_allclose(Q, Q_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(theta, theta_ref, rtol=1e-9, atol=1e-12)
    # the full covariance, kept symmetric (dger may round the triangles an ulp apart)
    np.testing.assert_allclose(Q, Q.T, rtol=1e-12, atol=1e-15)


def test_fused_pass_is_bit_identical_to_the_whole_matrix_dger(monkeypatch):
    rng = np.random.default_rng(3)
    Q0 = spd(rng, N)
    runs = []
    for fused_min, rows in ((N - 1, ROWS), (N - 1, 1), (10**9, ROWS)):
        monkeypatch.setattr(_rls_kernels, "FUSED_MIN", fused_min)
        monkeypatch.setattr(_rls_kernels, "BLOCK_BYTES", 8 * N * rows)
        monkeypatch.setattr(_least_squares, "_OUTER_MAX", 0)  # whole-matrix dger otherwise
        Q, theta = Q0.copy(), np.zeros(N)
        steps = np.random.default_rng(4)
        for _ in range(40):
            p = steps.random(N)
            rls_update(theta, Q, p / p.sum(), float(steps.standard_normal()), 0.95)
        runs.append((Q, theta))
    for Q, theta in runs[1:]:
        np.testing.assert_array_equal(Q, runs[0][0])
        np.testing.assert_array_equal(theta, runs[0][1])


def test_fused_path_errors_leave_theta_and_q_unchanged(fused):
    rng = np.random.default_rng(5)
    Q = spd(rng, N)
    theta = rng.standard_normal(N)
    Q0, theta0 = Q.copy(), theta.copy()
    p = rng.random(N)
    p[17] = np.inf
    with pytest.raises(NonFiniteError, match="index 17"):
        rls_update(theta, Q, p, 0.0, 0.95)
    with pytest.raises(NonFiniteError, match="y must be finite"):
        rls_update(theta, Q, rng.random(N), float("nan"), 0.95)
    bad = Q - 10.0 * np.eye(N)  # not positive definite: p^T Q p < 0
    bad0 = bad.copy()
    with pytest.raises(NumericalError, match="positive definite"):
        rls_update(theta, bad, np.full(N, 1.0 / N), 0.0, 0.95)
    np.testing.assert_array_equal(bad, bad0)
    np.testing.assert_array_equal(Q, Q0)
    np.testing.assert_array_equal(theta, theta0)
    assert fused == []


def test_fortran_ordered_q_takes_the_whole_matrix_path_and_is_still_eq_2_51(fused):
    rng = np.random.default_rng(6)
    Q = np.asfortranarray(spd(rng, N))
    assert not _rls_kernels.fused_applies(Q)
    theta = np.zeros(N)
    Q_ref, theta_ref = Q.copy(), theta.copy()
    p = rng.random(N)
    rls_update(theta, Q, p, 0.3, 0.95)
    theta_ref, Q_ref, _ = reference_step(theta_ref, Q_ref, p, 0.3, 0.95, np.inf)
    np.testing.assert_allclose(Q, Q_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(theta, theta_ref, rtol=1e-12)
    assert fused == []


def test_half_read_reads_one_triangle_and_is_q_p(monkeypatch):
    monkeypatch.setattr(_rls_kernels, "FUSED_MIN", N - 1)
    monkeypatch.setattr(_rls_kernels, "HALF_READ", True)
    rng = np.random.default_rng(8)
    Q = spd(rng, N)
    p = rng.random(N)
    want = Q @ p
    np.testing.assert_allclose(_rls_kernels.covariance_times(Q, p), want, rtol=1e-12)
    Q[np.triu_indices(N, 1)] = np.nan  # dsymv never reads the strictly upper triangle of Q
    np.testing.assert_allclose(_rls_kernels.covariance_times(Q, p), want, rtol=1e-12)


def test_blocked_outer_product_is_bit_identical_and_eq_2_51(monkeypatch):
    """At and below FUSED_MIN a Q of more than two blocks takes the blocked numpy path."""
    rng = np.random.default_rng(9)
    Q0, theta0 = spd(rng, N), rng.standard_normal(N)
    steps = [(rng.random(N), float(rng.standard_normal())) for _ in range(60)]
    runs = []
    for block_bytes in (8 * N * ROWS, 8 * N * 1, 8 * N * N):  # blocked, rows of 1, whole
        monkeypatch.setattr(_rls_kernels, "BLOCK_BYTES", block_bytes)
        Q, theta = Q0.copy(), theta0.copy()
        for p, y in steps:
            rls_update(theta, Q, p / p.sum(), y, 0.93)
        runs.append((Q, theta))
    for Q, theta in runs[:2]:
        np.testing.assert_array_equal(Q, runs[2][0])
        np.testing.assert_array_equal(theta, runs[2][1])
    Q_ref, theta_ref = Q0.copy(), theta0.copy()
    for p, y in steps:
        theta_ref, Q_ref, _ = reference_step(theta_ref, Q_ref, p / p.sum(), y, 0.93, np.inf)
    np.testing.assert_allclose(runs[0][0], Q_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(runs[0][1], theta_ref, rtol=1e-9, atol=1e-12)
