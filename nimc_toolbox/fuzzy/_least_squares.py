"""Least squares for linear-in-parameter models (§2.5): batch LS and RLS with forgetting.

Pure kernels on a regressor matrix ``P`` (rows ``p_t``) and targets ``y``; the FBF
model (:class:`~nimc_toolbox.fuzzy.FBFRegressor`) and the adaptive controller call
them.

* :func:`batch_least_squares` solves eq 2.40 through one QR factorisation of ``P``
  (or, ``solver="svd"``, its SVD; never by inverting ``P^T P``): the minimum-norm
  solution, which is eq 2.41 when ``P^T P`` is non-singular and eq 2.42 with the
  Moore-Penrose pseudo-inverse when it is not. It also returns
  ``Q = (P^T P + delta I)^-1``, the covariance that seeds RLS, from the same factor.
  :func:`batch_least_squares_shared` solves several target columns on one regressor
  against one factorisation.
* :func:`rls_update` is one step of eq 2.51 (eq 2.49 when ``lam == 1``), in place,
  with a wind-up safeguard on ``trace(Q)``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg.blas import ddot, dger

from ..exceptions import InvalidParameterError, NonFiniteError, NumericalError, RLSWindupWarning
from . import _rls_kernels
from ._lstsq_kernels import qr_kernel, svd_kernel

__all__ = [
    "SOLVERS",
    "LeastSquaresResult",
    "batch_least_squares",
    "batch_least_squares_shared",
    "rls_update",
    "windup_message",
]


@dataclass(frozen=True)
class LeastSquaresResult:
    """Outcome of :func:`batch_least_squares`.

    Attributes
    ----------
    theta : numpy.ndarray of shape (n_params,)
        Minimum-norm least-squares parameters.
    Q : numpy.ndarray of shape (n_params, n_params)
        ``(P^T P + delta I)^-1``, symmetric positive definite.
    rank : int
        Numerical rank of ``P`` (singular values above ``max(P.shape) * eps * s_max``).
    cond : float
        Condition number of ``P^T P``, ``(s_max / s_min)**2``; ``inf`` when rank-deficient.
        Persistent excitation (a finite, moderate ``cond``) decides whether the fit means
        anything beyond the data it was fitted on.
    singular_values : numpy.ndarray of shape (min(n_samples, n_params),)
        Singular values of ``P`` in decreasing order.
    residual_rms : float
        Root-mean-square of ``y - P @ theta``.
    """

    theta: np.ndarray
    Q: np.ndarray
    rank: int
    cond: float
    singular_values: np.ndarray
    residual_rms: float


SOLVERS = ("qr", "svd")
"""The factorisations :func:`batch_least_squares` can use (see :mod:`._lstsq_kernels`)."""


def _check_finite(name: str, arr: np.ndarray) -> None:
    if not np.isfinite(arr).all():
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise NonFiniteError(f"{name} must be finite; found {float(arr[idx])!r} at index {idx}")


def batch_least_squares_shared(
    P: np.ndarray, Y: np.ndarray, delta: float, *, solver: str = "qr"
) -> tuple[LeastSquaresResult, ...]:
    """Batch least squares of several target columns on one regressor, one factorisation.

    Outputs that share a regressor (the same ``P``) are solved against one factor of
    ``P``; each result is what :func:`batch_least_squares` gives for its column (its
    own copy of the common ``Q``, so updating one by RLS leaves the others alone).

    Parameters
    ----------
    P : numpy.ndarray of shape (n_samples, n_params)
        Regressor matrix (eq 2.36).
    Y : numpy.ndarray of shape (n_samples, n_outputs)
        One column of targets (eq 2.35) per output.
    delta : float
        Ridge added to ``P^T P`` for ``Q`` only.
    solver : {"qr", "svd"}, default "qr"
        "qr": one Householder QR of ``P``, then the square factor ``R`` only (its SVD
        where ``P`` is rank-deficient); "svd": the SVD of ``P`` itself (the first
        release). Both keep the minimum-norm solution with the same rank rule.

    Returns
    -------
    tuple of LeastSquaresResult
        One per column of ``Y``.

    Raises
    ------
    NonFiniteError
        If ``P`` or ``Y`` holds NaN or infinity (naming the first bad entry).
    InvalidParameterError
        For an unknown ``solver`` or a ``Y`` that does not match ``P``.
    NumericalError
        If a factorisation fails.
    """
    return shared_from_basis(lambda: P, Y, delta, solver=solver)[0]


def shared_from_basis(
    basis: Callable[[], np.ndarray],
    Y: np.ndarray,
    delta: float,
    *,
    solver: str = "qr",
    rebuild: bool = False,
) -> tuple[tuple[LeastSquaresResult, ...], np.ndarray]:
    """:func:`batch_least_squares_shared` on the regressor ``basis()`` returns, and that ``P``.

    ``rebuild`` (a ``basis`` that makes a fresh, identical ``P`` on each call, e.g. the
    FBF basis of a fit): the QR factors a Fortran copy of ``P`` in place and ``P``
    itself is dropped during the factorisation and made again for the residual, so
    no copy of ``P`` is held beside the factorisation's workspace (the robot's
    6250 x 3125 fit: 156 MB less at its peak). The same results bit for bit.

    Parameters
    ----------
    basis : callable
        ``basis()`` returns the regressor matrix, of shape (n_samples, n_params).
    Y : numpy.ndarray of shape (n_samples, n_outputs)
    delta : float
    solver : {"qr", "svd"}, default "qr"
    rebuild : bool, default False
        Drop ``P`` during the factorisation and call ``basis`` again after it.

    Raises
    ------
    NonFiniteError, InvalidParameterError, NumericalError
        As :func:`batch_least_squares_shared`.

    Returns
    -------
    (tuple of LeastSquaresResult, numpy.ndarray)
        The results, and ``P`` (of shape (n_samples, n_params)).
    """
    P = basis()
    if solver not in SOLVERS:
        raise InvalidParameterError(f"solver must be one of {list(SOLVERS)}, got {solver!r}")
    if Y.ndim != 2 or Y.shape[0] != P.shape[0]:
        raise InvalidParameterError(
            f"Y must have shape ({P.shape[0]}, n_outputs) to match P, got {Y.shape}"
        )
    _check_finite("P", P)
    _check_finite("y" if Y.shape[1] == 1 else "Y", Y)
    n, L = P.shape
    kernel = qr_kernel if solver == "qr" else svd_kernel
    try:
        if rebuild and solver == "qr" and n >= L:
            box = [np.asfortranarray(P, dtype=float)]
            del P  # only the Fortran copy lives on, factored in place; popped from the
            # box, the kernel holds its only reference and drops it after the QR
            theta, Q, s = qr_kernel(box.pop(), Y, delta, overwrite_p=True)
            P = basis()
        else:
            theta, Q, s = kernel(P, Y, delta)
    except np.linalg.LinAlgError as err:
        raise NumericalError(f"least squares failed ({solver}): {err}") from None
    tol = max(n, L) * np.finfo(float).eps * (s[0] if s.size else 0.0)
    rank = int((s > tol).sum())
    cond = float((s[0] / s[-1]) ** 2) if rank == L else math.inf
    resid = Y - P @ theta
    rms = np.sqrt(np.mean(resid * resid, axis=0)) if n else np.zeros(Y.shape[1])
    k = Y.shape[1]
    results = tuple(
        LeastSquaresResult(
            theta=np.ascontiguousarray(theta[:, j]),
            Q=Q if j == k - 1 else Q.copy(),
            rank=rank,
            cond=cond,
            singular_values=s,
            residual_rms=float(rms[j]),
        )
        for j in range(k)
    )
    return results, P


def batch_least_squares(
    P: np.ndarray, y: np.ndarray, delta: float, *, solver: str = "qr"
) -> LeastSquaresResult:
    """Batch least squares (eq 2.40-2.42), minimum-norm, with the RLS seed covariance.

    Parameters
    ----------
    P : numpy.ndarray of shape (n_samples, n_params)
        Regressor matrix (eq 2.36).
    y : numpy.ndarray of shape (n_samples,)
        Targets (eq 2.35).
    delta : float
        Ridge added to ``P^T P`` for ``Q`` only (``theta`` is not regularised); > 0 keeps
        ``Q`` finite when rules outnumber samples or some rules never fire.
    solver : {"qr", "svd"}, default "qr"
        The factorisation (see :func:`batch_least_squares_shared`).

    Returns
    -------
    LeastSquaresResult

    Raises
    ------
    NonFiniteError
        If ``P`` or ``y`` holds NaN or infinity (naming the first bad entry).
    InvalidParameterError
        For an unknown ``solver``.
    NumericalError
        If a factorisation fails.
    """
    (res,) = batch_least_squares_shared(P, y.reshape(-1, 1), delta, solver=solver)
    return res


_OUTER_MAX = 1024
"""Largest parameter count whose RLS downdate uses numpy's outer product (not BLAS)."""


def rls_update(
    theta: np.ndarray,
    Q: np.ndarray,
    p: np.ndarray,
    y: float,
    lam: float = 1.0,
    max_trace: float = math.inf,
) -> bool:
    """One recursive-least-squares step with forgetting factor (eq 2.51), in place.

    ::

        eps   = y - p^T theta
        Q    <- (Q - Q p p^T Q / (lam + p^T Q p)) / lam
        K     = Q p                       (= Q_old p / (lam + p^T Q_old p))
        theta <- theta + K eps

    The rank-one downdate is numpy's outer product ``a a^T`` (exactly symmetric, and
    single-threaded) up to :data:`_OUTER_MAX` parameters, a BLAS ``dger`` beyond. On an
    idle machine ``dger`` is faster (numpy costs 1.8x of it at 125 parameters), but
    OpenBLAS runs a 125 x 125 ``dger`` on all its threads: on a loaded 2-core machine
    that took 1-28 ms a step instead of 6 us (measured, OpenBLAS 0.3.31), so 1e5 RLS
    steps took tens of minutes. (``dger`` may also round the two triangles differently
    by about one ulp per step.) Beyond
    :data:`~nimc_toolbox.fuzzy._rls_kernels.FUSED_MIN` parameters (where ``Q`` no longer
    fits in the caches and the step is memory-bound) the ``dger`` and the ``1 / lam``
    scaling run together a block of rows at a time
    (:func:`~nimc_toolbox.fuzzy._rls_kernels.downdate_scaled`): ``Q`` streams through
    memory twice a step (read for ``Q p``, then read and written once) instead of three
    times, with the same bits. The numpy form, above 512 parameters, also goes by
    blocks (:func:`~nimc_toolbox.fuzzy._rls_kernels.outer_downdate_scaled`: one
    block-sized temporary instead of an ``L x L`` one; the same bits).

    Wind-up safeguard (a constant-trace variable forgetting factor): with ``lam < 1``
    and a regressor that does not excite every direction, eq 2.51 makes ``Q`` grow like
    ``lam**-t`` in the unexcited directions. When this step would take ``trace(Q)``
    above ``max_trace``, the step uses instead the forgetting factor
    ``lam_t`` in ``[lam, 1]`` that lands exactly on ``trace(Q) = max_trace`` (a
    quadratic in ``lam_t``; ``lam_t = 1`` if even no forgetting cannot), and
    :class:`RLSWindupWarning` is emitted. The step is still an exact eq 2.51 step with
    factor ``lam_t``: no direction is rescaled and what the data say is kept, so
    ``trace(Q)`` never exceeds ``max(max_trace, trace(Q_0))``.

    Parameters
    ----------
    theta : numpy.ndarray of shape (n_params,)
        Parameters, updated in place.
    Q : numpy.ndarray of shape (n_params, n_params)
        Covariance, C-contiguous float64, symmetric positive definite; updated in place.
    p : numpy.ndarray of shape (n_params,)
        Regressor of this sample.
    y : float
        Target of this sample.
    lam : float, default 1.0
        Forgetting factor, 0 < lam <= 1.
    max_trace : float, default inf
        Wind-up limit on ``trace(Q)``.

    Returns
    -------
    bool
        True if the wind-up safeguard acted on this step.

    Raises
    ------
    NonFiniteError
        If ``y`` or an entry of ``p`` is NaN or infinite (naming the first bad entry);
        ``theta`` and ``Q`` are unchanged. (``p`` is only scanned when ``p^T Q p`` is
        not finite, so the check costs nothing on good rows.)
    InvalidParameterError
        If ``lam`` is not in (0, 1].
    NumericalError
        If ``p^T Q p`` is negative or not finite for a finite ``p`` (``Q`` lost positive
        definiteness); ``theta`` and ``Q`` are unchanged.
    """
    if not math.isfinite(y):
        raise NonFiniteError(f"y must be finite, got {y!r}")
    if not 0.0 < lam <= 1.0:
        raise InvalidParameterError(f"lam must lie in (0, 1], got {lam!r}")
    # Q p and p^T Q p by BLAS through scipy (same kernels and bits as Q @ p and p @ qp):
    # numpy's matmul would warn on the NaN that an infinite entry of p makes, before
    # the check below can name it
    qp = _rls_kernels.covariance_times(Q, p)
    r = float(ddot(p, qp))
    if not (r >= 0.0 and math.isfinite(r)):
        bad = np.flatnonzero(~np.isfinite(p))
        if bad.size:
            i = int(bad[0])
            raise NonFiniteError(f"p must be finite; found {p[i]!r} at index {i}")
        raise NumericalError(
            f"RLS breakdown: p^T Q p = {r!r} (Q is no longer positive definite); reset Q"
        )
    acted = False
    if lam < 1.0:
        tr = float(Q.diagonal().sum())
        qq = float(qp @ qp)
        if (tr - qq / (lam + r)) / lam > max_trace:
            # trace after the step, (tr - qq / (l + r)) / l = T, is the quadratic
            # T l^2 + (T r - tr) l + (qq - tr r) = 0 in l; take its larger root.
            T = max_trace
            b = T * r - tr
            disc = b * b - 4.0 * T * (qq - tr * r)
            root = (-b + math.sqrt(max(disc, 0.0))) / (2.0 * T)
            lam = min(1.0, max(lam, root))
            acted = True
    den = lam + r
    err = y - float(p @ theta)
    theta += qp * (err / den)
    a = qp * (1.0 / math.sqrt(den))
    if _rls_kernels.fused_applies(Q):  # one sweep of Q through memory, same bits
        _rls_kernels.downdate_scaled(Q, a, lam)
    elif a.size <= _OUTER_MAX:  # numpy's outer product: no BLAS threads (see Notes)
        _rls_kernels.outer_downdate_scaled(Q, a, lam)
    else:
        Qt = Q.T  # Fortran-ordered view of the C-ordered Q, so BLAS updates it in place
        out = dger(-1.0, a, a, a=Qt, overwrite_a=True)
        if out is not Qt:  # f2py copied (Q not C-contiguous float64): write it back
            Q[...] = out.T
        if lam != 1.0:
            Q *= 1.0 / lam
    if acted:
        warnings.warn(windup_message(max_trace), RLSWindupWarning, stacklevel=2)
    return acted


def windup_message(max_trace: float) -> str:
    """The text of :class:`RLSWindupWarning` for a wind-up limit ``max_trace``.

    One fixed text per limit, so the default warning filter shows it once, not every step.

    Parameters
    ----------
    max_trace : float
        The limit on trace(Q) the safeguard holds.

    Returns
    -------
    str
    """
    return (
        f"RLS wind-up safeguard acted: trace(Q) is held at max_trace = {max_trace:.6g} "
        "by raising the forgetting factor towards 1 (poor excitation)"
    )
