"""The covariance pass of a large RLS step: ``Q <- (Q - a a^T) / lam`` in one sweep.

A step of eq 2.51 on an ``L x L`` covariance is memory-bound once ``Q`` leaves the
caches (``L = 3125``: 78 MB, the cylindrical robot's inverse). Done as a whole-matrix
BLAS ``dger`` followed by ``Q *= 1 / lam`` it streams ``Q`` through memory twice (read
and write each time), on top of the read of ``Q p``. :func:`downdate_scaled` does the
same arithmetic a block of rows at a time, small enough to stay in the caches: the
block's ``dger`` and its scaling both run on cached data, so ``Q`` goes through memory
once. Each entry gets the same two operations, in the same order, with the same
kernels, as the whole-matrix form: the result is bit for bit the same (checked in
``tests/fuzzy/test_rls_kernels.py``), only the memory traffic differs.
:func:`outer_downdate_scaled` is the numpy form (no BLAS threads) used at and below
:data:`FUSED_MIN`, by blocks above 512 parameters; :func:`covariance_times` is ``Q p``
(``dgemv``, or ``dsymv`` on one triangle when :data:`HALF_READ` is set).

Measured (``benchmarks/bench_rls.py``, one BLAS thread): see ``benchmarks/README.md``.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.blas import dgemv, dger, dsymv

__all__ = [
    "BLOCK_BYTES",
    "FUSED_MIN",
    "HALF_READ",
    "covariance_times",
    "downdate_scaled",
    "fused_applies",
    "outer_downdate_scaled",
]

FUSED_MIN = 1024
""":func:`~nimc_toolbox.fuzzy.rls_update` takes the one-sweep pass above this many
parameters (at and below it ``Q`` fits in the caches, where the blocks gain nothing
and numpy's outer product keeps BLAS threads out; measured at 125 and 1024). A module
constant, so a test can lower it and run the large-``L`` path on a small ``Q``."""

BLOCK_BYTES = 1024 * 1024
"""Bytes of ``Q`` per block: this machine's L2 (1 MiB a core; at ``L = 3125`` 41 rows),
and what does not stay there the 16 MiB L3 catches. Measured at ``L = 3125`` under load
7, one pass: 64 KiB 51 ms, 256 KiB 25-27 ms, 1 MiB 23.9 ms, 2 MiB 23-24 ms, 4 MiB
26-27 ms (smaller blocks pay a ``dger`` call each)."""


HALF_READ = False
"""Whether :func:`covariance_times` reads one triangle of a large ``Q`` (BLAS ``dsymv``,
half the memory of ``dgemv``) instead of all of it. Off: ``dsymv`` sums ``Q p`` in
another order, which rounds differently from ``dgemv`` and moves the robot's adaptive
runs (measured, ``benchmarks/README.md``)."""


def covariance_times(Q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``Q p`` by BLAS: ``dgemv`` on all of ``Q``, or ``dsymv`` on one triangle.

    ``dsymv`` (upper triangle of the Fortran-ordered view ``Q.T``, i.e. the lower
    triangle of ``Q``) when :data:`HALF_READ` is set and :func:`fused_applies`.

    Parameters
    ----------
    Q : numpy.ndarray of shape (L, L)
    p : numpy.ndarray of shape (L,)

    Returns
    -------
    numpy.ndarray of shape (L,)
    """
    if HALF_READ and fused_applies(Q):
        return dsymv(1.0, Q.T, p)
    # Q.T is the Fortran-ordered view: dgemv with trans=1 is Q @ p, same kernel and bits
    return dgemv(1.0, Q.T, p, trans=1)


def fused_applies(Q: np.ndarray) -> bool:
    """Whether :func:`downdate_scaled` can update ``Q`` in place (and should).

    Parameters
    ----------
    Q : numpy.ndarray of shape (L, L)

    Returns
    -------
    bool
        True for a C-contiguous float64 ``Q`` with more than :data:`FUSED_MIN` rows.
    """
    return Q.shape[0] > FUSED_MIN and Q.dtype == np.float64 and Q.flags.c_contiguous


def downdate_scaled(Q: np.ndarray, a: np.ndarray, lam: float) -> None:
    """``Q <- (Q - a a^T) / lam`` in place, one block of rows at a time.

    Row block ``i:j`` of the C-ordered ``Q`` is columns ``i:j`` of its Fortran-ordered
    transpose view, which is contiguous, so ``dger`` updates it in place
    (``Q[k, :] -= a[k] * a`` for each row ``k``, as the whole-matrix ``dger`` does);
    then the block, still in cache, is multiplied by ``1 / lam``. At ``lam == 1`` there
    is no second pass to fuse, and one whole-matrix ``dger`` runs (the same bits).

    Parameters
    ----------
    Q : numpy.ndarray of shape (L, L)
        C-contiguous float64 (see :func:`fused_applies`); updated in place.
    a : numpy.ndarray of shape (L,)
        float64.
    lam : float
        Forgetting factor in (0, 1].
    """
    n = Q.shape[0]
    Qt = Q.T
    if lam == 1.0:  # nothing to fuse: one whole-matrix dger (the same bits as the blocks)
        dger(-1.0, a, a, a=Qt, overwrite_a=True)
        return
    rows = max(1, BLOCK_BYTES // (8 * n))
    inv = 1.0 / lam
    for i in range(0, n, rows):
        j = min(n, i + rows)
        dger(-1.0, a, a[i:j], a=Qt[:, i:j], overwrite_a=True)
        Q[i:j] *= inv


def outer_downdate_scaled(Q: np.ndarray, a: np.ndarray, lam: float) -> None:
    """``Q -= np.multiply.outer(a, a)``, then ``Q *= 1 / lam``: numpy, no BLAS threads.

    The small-``L`` form of :func:`downdate_scaled` (at most
    :data:`~nimc_toolbox.fuzzy._least_squares._OUTER_MAX` parameters). Once ``Q`` is
    larger than two blocks (:data:`BLOCK_BYTES`; ``L > 512``) the outer product, the
    subtraction and the scaling run a block of rows at a time, through one block-sized
    temporary instead of an ``L x L`` one (8 MB at 1024): the same operations on every
    entry, so the same bits (``tests/fuzzy/test_rls_kernels.py``). Smaller ``Q``: the
    whole-matrix form, unchanged.

    Parameters
    ----------
    Q : numpy.ndarray of shape (L, L)
        float64; updated in place.
    a : numpy.ndarray of shape (L,)
    lam : float
        Forgetting factor in (0, 1].
    """
    n = Q.shape[0]
    inv = 1.0 / lam
    if 8 * n * n <= 2 * BLOCK_BYTES:
        Q -= np.multiply.outer(a, a)
        if lam != 1.0:
            Q *= inv
        return
    rows = max(1, BLOCK_BYTES // (8 * n))
    buf = np.empty((rows, n))
    col = a[:, None]
    for i in range(0, n, rows):
        j = min(n, i + rows)
        tmp = np.multiply(col[i:j], a, out=buf[: j - i])
        block = Q[i:j]
        block -= tmp
        if lam != 1.0:
            block *= inv
