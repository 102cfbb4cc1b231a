"""The two factorisations behind batch least squares (eq 2.40-2.42): SVD of ``P``, or QR.

Both kernels return the same quantities, for a right-hand side of one or several
columns (outputs that share a regressor share the factorisation):

* ``theta``: the minimum-norm least-squares solution with the SVD's truncation, the
  singular values ``s_i <= max(n, L) * eps * s_max`` dropped (eq 2.41 when ``P^T P`` is
  non-singular, eq 2.42 with the pseudo-inverse when it is not);
* ``Q = (P^T P + delta I)^-1``, the covariance that seeds RLS;
* the singular values of ``P`` (rank and ``cond(P^T P)`` come from them).

:func:`svd_kernel` is the first release's: the SVD of ``P`` itself, with ``U``
(n_samples x n_params) formed. :func:`qr_kernel` factors ``P = Q_r R`` once (Householder,
``Q_r`` never formed: its reflections are applied to ``Y``), then works on the square
``R``:

* well-posed (the singular values of ``R``, computed without vectors, all above the
  tolerance): ``theta = R^-1 Q_r^T Y`` by back substitution and ``Q`` from the
  Cholesky factor of ``R^T R + delta I``;
* rank-deficient (decided first by LAPACK's condition estimate of ``R`` where that
  already proves it, else by the singular values): the SVD of ``R`` (vectors of an
  ``L x L`` matrix only) and the same truncated solution as the SVD of ``P``. The SVD
  is LAPACK's ``gesdd`` on ``R`` in place (:func:`_gesdd_in_place`: numpy's ``svd``
  bit for bit, without its copies), so the robot's 3125-rule fit peaks at 591 MB
  (process RSS) instead of 964 MB, with ``P`` not held meanwhile
  (:func:`~nimc_toolbox.fuzzy._least_squares.shared_from_basis`).

Measured on the seed robot's 6250 x 3125 regressor (rank 3034; one BLAS thread): the
truncated solution through the SVD of ``R`` agrees with the SVD of ``P`` to 8e-13
(relative, theta of norm 2.8e10), whereas LAPACK's ``gelsd`` (bidiagonal
divide-and-conquer) differed by 1.3e-3 and ``gelsy`` (pivoted QR, another truncation)
by 98 %: which directions are dropped decides theta, so only the SVD's rule is kept.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import LinAlgError, blas, lapack, solve_triangular

from .._memory import release_free_memory

__all__ = ["qr_kernel", "svd_kernel"]

Kernel = tuple[np.ndarray, np.ndarray, np.ndarray]
"""(theta of shape (L, k), Q of shape (L, L), singular values in decreasing order)."""


def _tolerance(n: int, L: int, s_max: float) -> float:
    """The SVD's rank tolerance: ``max(n, L) * eps * s_max`` (numpy's ``matrix_rank``)."""
    return max(n, L) * np.finfo(float).eps * s_max


def _truncated(U: np.ndarray, s: np.ndarray, Vt: np.ndarray, Z: np.ndarray, tol: float):
    keep = s > tol
    return Vt[: s.size][keep].T @ ((U[:, keep].T @ Z) / s[keep][:, None])


def _svd_covariance(s: np.ndarray, Vt: np.ndarray, L: int, delta: float) -> np.ndarray:
    s2 = np.zeros(L)
    s2[: s.size] = s * s
    Q = (Vt.T * (1.0 / (s2 + delta))) @ Vt  # V diag(1/(s^2+delta)) V^T
    S = Q + Q.T
    del Q
    S *= 0.5  # = 0.5 * (Q + Q.T), one L x L temporary fewer
    return S


def _gesdd_in_place(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``U, s, Vt`` of the square Fortran-ordered ``A`` by LAPACK's ``gesdd``, ``A`` overwritten.

    The call ``np.linalg.svd(A)`` makes (``jobz="A"``, the optimal workspace), without
    numpy's copies: numpy's gufunc copies ``A`` into a buffer with its own ``U`` and
    ``Vt`` and then copies those out, about 5 ``L x L`` arrays beside LAPACK's
    ``3 L^2`` workspace; here ``A`` is the scratch and ``U``, ``Vt`` are LAPACK's own
    (the robot's 3125-rule fit: 390 MB less at its peak). Bit for bit what numpy gives
    on that fit (``tests/fuzzy/test_lstsq_memory.py``).
    """
    m, n = A.shape
    lwork = int(lapack.dgesdd_lwork(m, n, compute_uv=1, full_matrices=1)[0])
    U, s, Vt, info = lapack.dgesdd(A, compute_uv=1, full_matrices=1, lwork=lwork, overwrite_a=1)
    if info != 0:
        raise LinAlgError(f"SVD did not converge (dgesdd info {info})")
    return U, s, Vt


def svd_kernel(P: np.ndarray, Y: np.ndarray, delta: float) -> Kernel:
    """Truncated-SVD least squares through the SVD of ``P`` (the first release's kernel).

    Parameters
    ----------
    P : numpy.ndarray of shape (n_samples, n_params)
    Y : numpy.ndarray of shape (n_samples, n_outputs)
    delta : float
        Ridge of the covariance only.

    Returns
    -------
    theta : numpy.ndarray of shape (n_params, n_outputs)
    Q : numpy.ndarray of shape (n_params, n_params)
    s : numpy.ndarray of shape (min(n_samples, n_params),)

    Raises
    ------
    numpy.linalg.LinAlgError
        If the SVD does not converge.
    """
    n, L = P.shape
    # With fewer samples than parameters the thin SVD lacks the null space of P, which
    # Q needs (there it is 1/delta); the full SVD supplies it without the cancellation
    # of forming I/delta - (...) explicitly.
    U, s, Vt = np.linalg.svd(P, full_matrices=n < L)
    U = U[:, : s.size]
    tol = _tolerance(n, L, s[0] if s.size else 0.0)
    return _truncated(U, s, Vt, Y, tol), _svd_covariance(s, Vt, L, delta), s


def _qr(P: np.ndarray, Y: np.ndarray, overwrite_p: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``R`` (L x L, upper triangular) and ``(Q_r^T Y)[:L]`` of ``P = Q_r R``.

    ``P`` alone is factored, as the SVD of :func:`svd_kernel` factors it first (LAPACK's
    ``gesdd`` on a tall matrix): a QR of ``[P, Y]`` gives the same ``R`` in exact
    arithmetic but rounds differently, and on the robot's rank-deficient fit that moved
    theta by 7e-9 (relative) against 8e-13 this way. ``Q_r`` is never formed: its
    reflections are applied to ``Y``. ``overwrite_p``: a Fortran-ordered float64 ``P``
    is factored in place (no copy; ``P`` is destroyed).
    """
    n, L = P.shape
    lwork = int(lapack.dgeqrf_lwork(n, L)[0])  # the blocked (level-3) algorithm needs it
    own = overwrite_p and P.dtype == np.float64 and P.flags.f_contiguous
    qr, tau, _, info = lapack.dgeqrf(P if own else np.array(P, dtype=float, order="F"), lwork, 1)
    if info != 0:
        raise LinAlgError(f"QR factorisation failed (dgeqrf info {info})")
    Yf = np.array(Y, dtype=float, order="F")
    lwork = int(lapack.dormqr("L", "T", qr, tau, Yf, -1)[1][0])
    QtY, _, info = lapack.dormqr("L", "T", qr, tau, Yf, lwork, overwrite_c=1)
    if info != 0:
        raise LinAlgError(f"applying the QR factor failed (dormqr info {info})")
    return np.triu(qr[:L]), QtY[:L]


def _cholesky_covariance(R: np.ndarray, delta: float) -> np.ndarray:
    """``(R^T R + delta I)^-1`` through the Cholesky factor of ``R^T R + delta I``."""
    L = R.shape[0]
    G = blas.dsyrk(1.0, R, trans=1, lower=0)  # upper triangle of R^T R
    G[np.diag_indices(L)] += delta
    C, info = lapack.dpotrf(G, lower=0, overwrite_a=1)
    if info != 0:
        raise LinAlgError(f"R^T R + delta I is not positive definite (dpotrf info {info})")
    Q, info = lapack.dpotri(C, lower=0, overwrite_c=1)
    if info != 0:
        raise LinAlgError(f"inverting the Cholesky factor failed (dpotri info {info})")
    upper = np.triu(Q)
    return upper + np.triu(upper, 1).T  # exactly symmetric


def qr_kernel(P: np.ndarray, Y: np.ndarray, delta: float, *, overwrite_p: bool = False) -> Kernel:
    """Truncated-SVD least squares at the cost of one QR factorisation of ``P``.

    Same parameters, returns and truncation rule as :func:`svd_kernel`; with fewer
    samples than parameters (``R`` would not be square) it is :func:`svd_kernel`.
    ``overwrite_p``: factor a Fortran-ordered float64 ``P`` in place (``P`` is
    destroyed; the caller that drops its own ``P`` saves one copy of it).

    Raises
    ------
    numpy.linalg.LinAlgError
        If a factorisation fails.
    """
    n, L = P.shape
    if n < L:
        return svd_kernel(P, Y, delta)
    R, Z = _qr(P, Y, overwrite_p)
    del P  # a factored-in-place P is the caller's to drop
    # 1-norm condition estimate: rcond_2 <= L * rcond_1 <= L * estimate, so a small
    # estimate proves rank deficiency without any singular value (the robot's fit)
    rcond1 = float(lapack.dtrcon(R, norm="1")[0])
    deficient = L * rcond1 <= max(n, L) * np.finfo(float).eps
    if not deficient:
        s = np.linalg.svd(R, compute_uv=False)
        tol = _tolerance(n, L, s[0])
        if s[-1] > tol:  # full rank: unique solution, no truncation
            theta = solve_triangular(R, Z, check_finite=False)
            return theta, _cholesky_covariance(R, delta), s
    R = np.asfortranarray(R)  # gesdd's own layout: R is its scratch (the C-ordered R freed)
    release_free_memory()  # the heap's freed pieces (basis, masks) before the SVD's peak
    U, s, Vt = _gesdd_in_place(R)  # what numpy's svd (gesdd), as svd_kernel's, gives
    del R
    tol = _tolerance(n, L, s[0])
    theta = _truncated(U, s, Vt, Z, tol)
    del U
    return theta, _svd_covariance(s, Vt, L, delta), s
