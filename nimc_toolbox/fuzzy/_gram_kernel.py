"""Batch least squares through the Gram matrix (``solver="cholesky"``): one Cholesky.

The rule, for a regressor ``P`` (n x L) and targets ``Y``::

    G     = P^T P                                   (BLAS dsyrk)
    mu    = max(n, L) * eps * g_max                 (g_max: the largest eigenvalue of G)
    theta = (G + mu I)^-1 P^T Y                     (Cholesky of G + mu I, refined)
    Q     = (G + max(delta, mu) I)^-1               (Cholesky of G + delta I; the RLS seed)
    rank  = the eigenvalues of G above mu           (pivoted Cholesky of G, tolerance mu)

``mu`` is the SVD rule's threshold ``max(n, L) * eps * s_max`` (numpy's
``matrix_rank``, :mod:`._lstsq_kernels`) applied to the matrix this solver factors, ``G``,
whose eigenvalues are the squared singular values ``s_i^2`` of ``P``; it is also the
size of the rounding in the computed ``G`` (``n * eps * |P|^2``), below which ``G`` says
nothing. theta is the ridge (Tikhonov) solution with that shift: a direction of
singular value ``s`` is kept with the factor ``s^2 / (s^2 + mu)`` (1 to within
``mu / s^2`` for ``s^2 >> mu``, the well-determined directions untouched) and damped
to zero below ``sqrt(mu)``, where eq 2.42's minimum-norm solution (the SVD's rule)
truncates at ``s <= max(n, L) * eps * s_max``, about ``sqrt(max(n, L) * eps)`` times
lower. Where ``P^T P`` is non-singular and well conditioned this is eq 2.41's unique
solution to within ``mu / s_min^2`` (relative) plus round-off; where it is singular
it is not eq 2.42's pseudo-inverse solution: the directions the data excite between
the two thresholds are dropped (the seed robot's realistic fit: rank 2903 by the SVD's
rule, 1204 by this one, theta norm 7.3e4 against 2.0e10, the training residual 1.0e-3
of the targets' RMS against 7.2e-4). docs/differences.md compares the two rules on the
robot's rows of ``nimc reproduce``.

Cost: the Gram product (``n L^2`` flops), two Cholesky factorisations of ``L x L``
matrices (``L^3 / 3`` each), a pivoted one stopped at the rank (in ``G``'s own
storage, last), and the inverse by ``dpotri`` (``2 L^3 / 3``), all level-3 BLAS: no
bidiagonal reduction and no ``n x L`` orthogonal factor; besides ``P`` the fit holds
``G`` and one ``L x L`` factor at a time. On the robot's 6250 x 3125 fit this replaces
the QR (4.1 s) and the SVD of ``R`` (21 s) by a few seconds (benchmarks/README.md,
"Batch least-squares fit"). The exact count of eigenvalues above ``mu`` (the inertia
of ``G - mu I`` by ``dsytrf``, Sylvester's law) was measured and not used: 2.8-7.3 s
there against 0.9 s, for 1204 against the pivoted Cholesky's 1202.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import LinAlgError, blas, lapack

__all__ = ["GramFit", "cholesky_kernel", "gram_shift"]

POWER_STEPS = 30
"""Power-iteration steps for the largest eigenvalue of ``G`` (its Perron vector is
positive for a non-negative FBF basis, so the start ``(1, ..., 1)`` converges fast)."""

RETRIES = 3
"""Times the shift is raised tenfold when the Cholesky factorisation of ``G + mu I``
fails (the rounding of ``G`` beyond ``mu``; not seen on the seed's fits)."""

REFINE_STEPS = 3
"""Steps of iterative refinement of theta, the residual of the ridge system computed
from ``P`` (``P^T (Y - P theta) - mu theta``, no ``G``): each step multiplies the error
that the rounding ``dG`` of ``G`` leaves by about ``|dG| / mu`` (< 1 by the choice of
``mu``, typically ``1 / sqrt(n)``), at the cost of two products with ``P`` and two
triangular solves (the robot: hundredths of a second). Without it theta agreed with
the exact ridge solution to 3e-3 (relative) on a 20 x 35 regressor; with two steps to
4e-8, three 1e-10 (tests/fuzzy/test_gram_kernel.py)."""

GramFit = tuple[np.ndarray, np.ndarray, int, float, float]
"""(theta of shape (L, k), Q of shape (L, L), rank, cond(P^T P), the shift ``mu``)."""


MIRROR_BLOCK = 256
"""Rows per block of :func:`_mirror_upper`."""


def gram_shift(n: int, L: int, g_max: float) -> float:
    """The shift ``mu = max(n, L) * eps * g_max`` of :func:`cholesky_kernel`.

    Parameters
    ----------
    n, L : int
        Samples and parameters (the regressor's shape).
    g_max : float
        The largest eigenvalue of ``P^T P`` (the squared largest singular value of ``P``).

    Returns
    -------
    float
    """
    return max(n, L) * np.finfo(float).eps * g_max


def _gram(P: np.ndarray) -> np.ndarray:
    """The upper triangle of ``P^T P`` (Fortran-ordered L x L), ``P`` not copied."""
    if P.dtype == np.float64 and P.flags.c_contiguous:
        return blas.dsyrk(1.0, P.T, trans=0, lower=0)  # P^T is Fortran-ordered: no copy
    return blas.dsyrk(1.0, P, trans=1, lower=0)


def _largest_eigenvalue(G: np.ndarray) -> float:
    """The largest eigenvalue of the symmetric ``G`` (upper triangle), by power iteration.

    Never below the largest diagonal entry (a lower bound of it), so a start orthogonal
    to the top eigenvector cannot give a shift far too small.
    """
    L = G.shape[0]
    if L == 0:
        return 0.0
    v = np.full(L, 1.0 / math.sqrt(L))
    lam = 0.0
    for _ in range(POWER_STEPS):
        w = blas.dsymv(1.0, G, v, lower=0)
        lam = float(np.linalg.norm(w))
        if lam == 0.0:
            break
        v = w / lam
    return max(lam, float(G.diagonal().max()))


def _cholesky(G: np.ndarray, shift: float) -> np.ndarray | None:
    """``U`` (upper, Fortran-ordered) with ``U^T U = G + shift I``, or None if not definite.

    numpy's ``cholesky`` on the lower triangle of ``G^T`` (``G``'s upper triangle): its
    OpenBLAS ``dpotrf`` took 0.6 s on the robot's 3125 x 3125 Gram matrix, one thread,
    where scipy's took 1.1-2.6 s and scipy's pivoted ``dpstrf`` 1.4-1.8 s (same machine,
    load 8-9; the two libraries bundle different OpenBLAS builds). In exact arithmetic
    every pivot ``U_kk^2`` of ``G + shift I`` is at least ``shift`` (a Schur complement of
    a matrix >= shift I); a pivot below ``shift / 2`` means the rounding of ``G`` exceeds
    the shift, and None is returned, as for a factorisation that fails.
    """
    # G.T is C-ordered and its lower triangle holds G's upper one (the rest is unread);
    # the shift goes on G's diagonal for the factorisation and the diagonal is put back
    # exactly (no L x L copy of G: the fit's peak memory)
    diagonal = G.diagonal().copy()
    G[np.diag_indices(G.shape[0])] += shift
    try:
        C = np.linalg.cholesky(G.T)  # lower, C-ordered: G + shift I = C C^T
    except np.linalg.LinAlgError:
        return None
    finally:
        G[np.diag_indices(G.shape[0])] = diagonal
    if C.size and float(C.diagonal().min()) ** 2 < 0.5 * shift:
        return None
    return C.T  # upper and Fortran-ordered, a view: LAPACK reads it without a copy


def _rank_above(G: np.ndarray, mu: float) -> int:
    """The rank LAPACK's pivoted Cholesky of ``G`` finds at the tolerance ``mu``; G is spent.

    ``dpstrf`` stops when no diagonal entry of the remaining Schur complement exceeds
    ``mu``: a rank-revealing estimate of the number of eigenvalues of ``G`` above ``mu``
    (the seed robot's realistic fit: 1202; the exact count, by the inertia of
    ``G - mu I``, is 1204). It stops at that rank, so it costs a fraction of a full
    factorisation. It factors ``G`` in place (Fortran-ordered, as :func:`_gram` makes
    it): the caller's last use of ``G``, so the fit holds no copy of it.
    """
    A = G if G.flags.f_contiguous else np.array(G, order="F")
    _, _, rank, info = lapack.dpstrf(A, tol=mu, lower=0, overwrite_a=1)
    if info < 0:
        raise LinAlgError(f"pivoted Cholesky factorisation failed (dpstrf info {info})")
    return int(rank)


def _condition(U: np.ndarray, G: np.ndarray, shift: float) -> float:
    """cond(G + shift I) in the 1-norm: LAPACK's estimate from its upper Cholesky factor ``U``.

    The 1-norm of the symmetric ``G`` (upper triangle) is summed a block of columns at a
    time (no L x L temporary); ``inf`` where the estimate fails.
    """
    L = G.shape[0]
    if L == 0:
        return math.inf
    col = np.empty(L)
    for s in range(0, L, MIRROR_BLOCK):
        e = min(s + MIRROR_BLOCK, L)
        above = np.abs(np.triu(G[:e, s:e], k=-s)).sum(axis=0)  # rows i <= j of column j
        beside = np.abs(np.triu(G[s:e, s:e], k=1)).sum(axis=1)  # i > j in the block, by symmetry
        col[s:e] = above + beside + np.abs(G[s:e, e:]).sum(axis=1)  # and beyond it
    rcond, info = lapack.dpocon(U, float(col.max()) + shift)  # upper triangle (uplo "U")
    return 1.0 / float(rcond) if info == 0 and rcond > 0 else math.inf


def _solve(U: np.ndarray, B: np.ndarray) -> np.ndarray:
    z, info = lapack.dpotrs(U, B, lower=0)
    if info != 0:
        raise LinAlgError(f"solving with the Cholesky factor failed (dpotrs info {info})")
    return z


def _inverse(U: np.ndarray) -> np.ndarray:
    """``(U^T U)^-1`` from the upper Cholesky factor ``U``, exactly symmetric, in U's memory.

    LAPACK ``dpotri`` (``dtrtri``, then ``dlauum``'s triangular ``U^-1 U^-T``: about
    ``2 L^3 / 3`` flops), the upper triangle mirrored onto the lower one. On the robot's
    3125 x 3125 factor, one thread, 2026-12-24 (load 3.5): 0.90-1.04 s against 1.54-1.84 s
    for ``dtrtri`` and then the full ``X X^T`` (numpy's ``dsyrk``, ``L^3`` flops, which
    does not know ``X`` is triangular); the two agree to 1.5e-15 of the largest entry.
    """
    Qi, info = lapack.dpotri(U, lower=0, overwrite_c=1)  # U's memory: the caller's last use
    if info != 0:
        raise LinAlgError(f"inverting from the Cholesky factor failed (dpotri info {info})")
    return _mirror_upper(Qi).T  # symmetric: the transpose is the same matrix, C-ordered


def _mirror_upper(M: np.ndarray) -> np.ndarray:
    """``M``'s upper triangle copied onto its lower one, in place, a block of rows at a time.

    The same numbers as ``np.triu(M) + np.triu(M, 1).T`` without its two L x L
    temporaries (the robot's covariance is 78 MB; they were the fit's peak memory).
    """
    L = M.shape[0]
    for s in range(0, L, MIRROR_BLOCK):
        e = min(s + MIRROR_BLOCK, L)
        M[s:e, :s] = M[:s, s:e].T
        block = M[s:e, s:e]
        M[s:e, s:e] = np.triu(block) + np.triu(block, 1).T
    return M


def cholesky_kernel(P: np.ndarray, Y: np.ndarray, delta: float) -> GramFit:
    """Ridge least squares with the shift ``mu`` at the cost of one Gram product (module doc).

    Parameters
    ----------
    P : numpy.ndarray of shape (n_samples, n_params)
        Regressor, finite.
    Y : numpy.ndarray of shape (n_samples, n_outputs)
        Targets, finite; the columns share the factorisation.
    delta : float
        Ridge of the covariance ``Q`` (``max(delta, mu)`` is used).

    Returns
    -------
    theta : numpy.ndarray of shape (n_params, n_outputs)
    Q : numpy.ndarray of shape (n_params, n_params)
        ``(P^T P + max(delta, mu) I)^-1``, exactly symmetric.
    rank : int
        Eigenvalues of ``P^T P`` above ``mu``.
    cond : float
        cond(P^T P): LAPACK's 1-norm estimate from the Cholesky factor when
        ``rank == n_params``, else ``inf``.
    mu : float
        The shift of theta (:func:`gram_shift`, raised tenfold per failed
        factorisation, at most :data:`RETRIES` times).

    Raises
    ------
    numpy.linalg.LinAlgError
        If a factorisation fails even with the raised shift.
    """
    n, L = P.shape
    G = _gram(P)
    B = P.T @ Y
    g_max = _largest_eigenvalue(G) if L else 0.0
    mu = gram_shift(n, L, g_max)
    if mu == 0.0:  # P = 0: theta = 0, Q = I / delta
        mu = np.finfo(float).tiny
    C = None
    for _ in range(RETRIES + 1):
        C = _cholesky(G, mu)
        if C is not None:
            break
        mu *= 10.0
    if C is None:
        raise LinAlgError(f"P^T P + mu I is not positive definite even at mu = {mu / 10:.3g}")
    theta = _solve(C, B)
    for _ in range(REFINE_STEPS):  # the ridge system's residual from P, not from G
        theta += _solve(C, P.T @ (Y - P @ theta) - mu * theta)
    cond = _condition(C, G, mu)  # of theta's factor, before the covariance's replaces it
    q_shift = max(delta, mu)
    if q_shift != mu:
        C = None  # theta's factor freed before the covariance's is made
        C = _cholesky(G, q_shift)
        if C is None:
            raise LinAlgError(f"P^T P + delta I is not positive definite (delta = {q_shift:.3g})")
    rank = _rank_above(G, mu)  # last: it factors G in place
    del G
    return theta, _inverse(C), rank, cond if rank == L and L else math.inf, mu
