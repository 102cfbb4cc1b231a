"""The memory-lean truncated-SVD fit gives what the reference SVD path gave, bit for bit.

The QR kernel's rank-deficient branch takes the SVD of ``R`` through LAPACK's ``gesdd``
in place (no numpy copies), and ``shared_from_basis(rebuild=True)`` factors a Fortran
copy of the basis in place with the basis itself dropped meanwhile. Neither may move a
bit of theta, Q or the singular values: the reproduction's robot rows depend on them.
"""

import gc
import weakref

import numpy as np
import pytest

from nimc_toolbox.fuzzy import batch_least_squares_shared
from nimc_toolbox.fuzzy._least_squares import shared_from_basis
from nimc_toolbox.fuzzy._lstsq_kernels import (
    _gesdd_in_place,
    _qr,
    _svd_covariance,
    _tolerance,
    qr_kernel,
)


def deficient(n=300, L=120, rank=97, seed=3):
    """A tall regressor of numerical rank ``rank`` < L, scaled as a fit's (rows ~ 1)."""
    rng = np.random.default_rng(seed)
    P = rng.standard_normal((n, rank)) @ rng.standard_normal((rank, L))
    P[:, 5] = 1e-14 * rng.standard_normal(n)  # a rule that (nearly) never fires
    Y = rng.standard_normal((n, 2))
    return P, Y


def reference(P, Y, delta):
    """The kernel as it was: numpy's svd of R, fancy-indexed truncation, 0.5 (Q + Q^T)."""
    n, L = P.shape
    R, Z = _qr(P, Y)
    U, s, Vt = np.linalg.svd(R)
    keep = s > _tolerance(n, L, s[0])
    theta = Vt[: s.size][keep].T @ ((U[:, keep].T @ Z) / s[keep][:, None])
    s2 = np.zeros(L)
    s2[: s.size] = s * s
    Q = (Vt.T * (1.0 / (s2 + 1e-6))) @ Vt
    return theta, 0.5 * (Q + Q.T), s


def test_the_case_is_rank_deficient():
    P, _ = deficient()
    s = np.linalg.svd(P, compute_uv=False)
    assert int((s > _tolerance(*P.shape, s[0])).sum()) < P.shape[1]


def test_gesdd_in_place_is_numpys_svd_bit_for_bit():
    P, Y = deficient()
    R, _ = _qr(P, Y)
    U, s, Vt = np.linalg.svd(R)
    A = np.asfortranarray(R)
    U2, s2, Vt2 = _gesdd_in_place(A)
    assert np.array_equal(U, U2) and np.array_equal(s, s2) and np.array_equal(Vt, Vt2)


def test_rank_deficient_qr_kernel_is_the_reference_bit_for_bit():
    P, Y = deficient()
    theta, Q, s = qr_kernel(P, Y, 1e-6)
    t_ref, Q_ref, s_ref = reference(P, Y, 1e-6)
    assert np.array_equal(theta, t_ref)
    assert np.array_equal(Q, Q_ref)
    assert np.array_equal(s, s_ref)
    # and the reference is the minimum-norm solution (numpy's pinv, same cut-off)
    pinv = np.linalg.pinv(P, rcond=max(P.shape) * np.finfo(float).eps)
    np.testing.assert_allclose(theta, pinv @ Y, rtol=1e-8, atol=1e-10)


def test_overwrite_p_factors_in_place_and_gives_the_same_bits():
    P, Y = deficient()
    A = np.asfortranarray(P)
    theta, Q, s = qr_kernel(A, Y, 1e-6, overwrite_p=True)
    t_ref, Q_ref, s_ref = qr_kernel(P, Y, 1e-6)
    assert np.array_equal(theta, t_ref) and np.array_equal(Q, Q_ref)
    assert np.array_equal(s, s_ref)
    assert not np.array_equal(A, P)  # factored in place: no copy was made
    B = P.copy()  # C-ordered: copied, the caller's matrix untouched
    qr_kernel(B, Y, 1e-6, overwrite_p=True)
    assert np.array_equal(B, P)


def test_rebuild_drops_the_basis_during_the_factorisation_and_keeps_every_bit():
    P, Y = deficient()
    made = []

    def basis():
        gc.collect()
        alive = [r() is not None for r in made]
        made.append(weakref.ref(out := P.copy()))
        basis.alive_at_call.append(alive)
        return out

    basis.alive_at_call = []
    got, P_back = shared_from_basis(basis, Y, 1e-6, rebuild=True)
    want = batch_least_squares_shared(P, Y, 1e-6)
    assert basis.alive_at_call == [[], [False]]  # the first P was freed before the second
    assert np.array_equal(P_back, P)
    for g, w in zip(got, want, strict=True):
        assert np.array_equal(g.theta, w.theta) and np.array_equal(g.Q, w.Q)
        assert g.rank == w.rank and g.residual_rms == w.residual_rms


@pytest.mark.parametrize("solver", ["qr", "svd"])
def test_rebuild_of_a_full_rank_fit_is_the_plain_fit(solver):
    rng = np.random.default_rng(1)
    P, Y = rng.standard_normal((80, 12)), rng.standard_normal((80, 1))
    got, _ = shared_from_basis(lambda: P.copy(), Y, 1e-6, solver=solver, rebuild=True)
    (want,) = batch_least_squares_shared(P, Y, 1e-6, solver=solver)
    assert np.array_equal(got[0].theta, want.theta) and np.array_equal(got[0].Q, want.Q)


def test_svd_covariance_is_symmetric_and_the_written_out_formula():
    P, _ = deficient()
    _, s, Vt = np.linalg.svd(P, full_matrices=False)
    Q = _svd_covariance(s, Vt, P.shape[1], 1e-6)
    s2 = np.zeros(P.shape[1])
    s2[: s.size] = s * s
    Q0 = (Vt.T * (1.0 / (s2 + 1e-6))) @ Vt
    assert np.array_equal(Q, 0.5 * (Q0 + Q0.T))
    assert np.array_equal(Q, Q.T)
