"""Least squares for linear-in-parameter models (§2.5): batch LS and RLS with forgetting.

Pure kernels on a regressor matrix ``P`` (rows ``p_t``) and targets ``y``; the FBF
model (:class:`~nimc_toolbox.fuzzy.FBFRegressor`) and the adaptive controller call
them.

* :func:`batch_least_squares` solves eq 2.40 through one QR factorisation of ``P``
  (or, ``solver="svd"``, its SVD; never by inverting ``P^T P``): the minimum-norm
  solution, which is eq 2.41 when ``P^T P`` is non-singular and eq 2.42 with the
  Moore-Penrose pseudo-inverse when it is not. ``solver="cholesky"``
  (:mod:`._gram_kernel`) factors ``P^T P + mu I`` instead, ``mu`` the SVD's rank
  threshold applied to ``P^T P``: the ridge solution, eq 2.41 where ``P^T P`` is well
  conditioned, not eq 2.42's where it is singular, at a fraction of the cost; the
  default ``"auto"`` takes it from :data:`AUTO_CHOLESKY_PARAMS` parameters on. It also
  returns ``Q = (P^T P + delta I)^-1``, the covariance that seeds RLS, from the same
  factor.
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
from ._gram_kernel import cholesky_kernel
from ._lstsq_kernels import qr_kernel, svd_kernel

__all__ = [
    "AUTO_CHOLESKY_PARAMS",
    "LSQ_SOLVERS",
    "SOLVERS",
    "LeastSquaresResult",
    "batch_least_squares",
    "batch_least_squares_shared",
    "deficient_note",
    "resolve_solver",
    "rls_update",
    "windup_message",
]


@dataclass(frozen=True)
class LeastSquaresResult:
    """Outcome of :func:`batch_least_squares`.

    Attributes
    ----------
    theta : numpy.ndarray of shape (n_params,)
        Least-squares parameters: minimum-norm ("qr", "svd"), or the ridge solution
        with the shift ``shift`` ("cholesky").
    Q : numpy.ndarray of shape (n_params, n_params)
        ``(P^T P + delta I)^-1``, symmetric positive definite ("cholesky":
        ``max(delta, shift)`` in place of ``delta``).
    rank : int
        Numerical rank of ``P``: singular values above ``max(P.shape) * eps * s_max``
        ("qr", "svd"); eigenvalues of ``P^T P`` above ``shift`` ("cholesky").
    cond : float
        Condition number of ``P^T P``, ``(s_max / s_min)**2`` (a 1-norm estimate for
        "cholesky"); ``inf`` when rank-deficient.
        Persistent excitation (a finite, moderate ``cond``) decides whether the fit means
        anything beyond the data it was fitted on.
    singular_values : numpy.ndarray of shape (min(n_samples, n_params),)
        Singular values of ``P`` in decreasing order; empty for "cholesky" (it computes
        none).
    residual_rms : float
        Root-mean-square of ``y - P @ theta``.
    solver : str
        The factorisation used ("auto" resolved, :func:`resolve_solver`).
    shift : float
        The ridge ``mu`` added to ``P^T P`` for theta ("cholesky"; 0 otherwise).
    """

    theta: np.ndarray
    Q: np.ndarray
    rank: int
    cond: float
    singular_values: np.ndarray
    residual_rms: float
    solver: str = "qr"
    shift: float = 0.0


SOLVERS = ("auto", "qr", "svd", "cholesky")
"""The factorisations :func:`batch_least_squares` can use (:mod:`._lstsq_kernels`,
:mod:`._gram_kernel`); "auto" is :func:`resolve_solver`'s choice."""

LSQ_SOLVERS = SOLVERS
"""The ``solver`` choices of the batch fits, ("auto", "qr", "svd", "cholesky") (the
package face's name of this module's :data:`SOLVERS`)."""

AUTO_CHOLESKY_PARAMS = 1000
"""From this many parameters on, ``solver="auto"`` is "cholesky" (below it "qr").

There the data are sparse per parameter (:func:`~nimc_toolbox.design.default_samples`
gives two samples per rule beyond 1000 rules) and the seed robot's 3125-rule fits are
rank-deficient, where "qr" pays the SVD of its square factor (21 s of a 28 s fit,
one BLAS thread) to keep eq 2.42's minimum-norm rule; "cholesky" costs a few seconds
(benchmarks/README.md). Below it the fits are cheap and keep eq 2.41-2.42 exactly."""


def deficient_note(result: LeastSquaresResult) -> str:
    """What a rank-deficient fit's parameters are, by its solver (for warnings).

    Parameters
    ----------
    result : LeastSquaresResult

    Returns
    -------
    str
    """
    if result.solver == "cholesky":
        return (
            f"ridge solution with shift {result.shift:.3g} (solver 'cholesky'): "
            "weakly excited directions damped"
        )
    return "minimum-norm solution (eq 2.42): exact on the data, arbitrary elsewhere"


def resolve_solver(solver: str, n_params: int) -> str:
    """The factorisation ``solver`` names for ``n_params`` parameters ("auto" resolved).

    Parameters
    ----------
    solver : {"auto", "qr", "svd", "cholesky"}
    n_params : int

    Returns
    -------
    str
        "cholesky" for "auto" with ``n_params >= AUTO_CHOLESKY_PARAMS``, "qr" for
        "auto" below it, else ``solver``.

    Raises
    ------
    InvalidParameterError
        For a ``solver`` not in :data:`SOLVERS`.
    """
    if solver not in SOLVERS:
        raise InvalidParameterError(f"solver must be one of {list(SOLVERS)}, got {solver!r}")
    if solver == "auto":
        return "cholesky" if n_params >= AUTO_CHOLESKY_PARAMS else "qr"
    return solver


def _check_finite(name: str, arr: np.ndarray) -> None:
    if not np.isfinite(arr).all():
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise NonFiniteError(f"{name} must be finite; found {float(arr[idx])!r} at index {idx}")


def batch_least_squares_shared(
    P: np.ndarray, Y: np.ndarray, delta: float, *, solver: str = "auto"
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
    solver : {"auto", "qr", "svd", "cholesky"}, default "auto"
        "qr": one Householder QR of ``P``, then the square factor ``R`` only (its SVD
        where ``P`` is rank-deficient); "svd": the SVD of ``P`` itself (the first
        release). Both keep the minimum-norm solution with the same rank rule (eq
        2.41-2.42). "cholesky": the Cholesky factor of ``P^T P + mu I``, theta the
        ridge solution with the shift ``mu = max(n, L) * eps * s_max^2``
        (:mod:`~nimc_toolbox.fuzzy._gram_kernel`: eq 2.41 to within ``mu / s_min^2``
        where ``P^T P`` is well conditioned; where it is singular the directions of
        ``P`` with ``s^2`` below about ``mu`` are damped rather than kept). "auto":
        "cholesky" from :data:`AUTO_CHOLESKY_PARAMS` parameters on, else "qr".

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
    solver: str = "auto",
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
    solver : {"auto", "qr", "svd", "cholesky"}, default "auto"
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
    solver = resolve_solver(solver, P.shape[1] if P.ndim == 2 else 0)
    if Y.ndim != 2 or Y.shape[0] != P.shape[0]:
        raise InvalidParameterError(
            f"Y must have shape ({P.shape[0]}, n_outputs) to match P, got {Y.shape}"
        )
    _check_finite("P", P)
    _check_finite("y" if Y.shape[1] == 1 else "Y", Y)
    n, L = P.shape
    if solver == "cholesky":
        return _cholesky_results(P, Y, delta), P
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
            solver=solver,
        )
        for j in range(k)
    )
    return results, P


def _cholesky_results(P: np.ndarray, Y: np.ndarray, delta: float) -> tuple[LeastSquaresResult, ...]:
    """:func:`shared_from_basis`'s results by :func:`~._gram_kernel.cholesky_kernel`."""
    try:
        theta, Q, rank, cond, mu = cholesky_kernel(P, Y, delta)
    except np.linalg.LinAlgError as err:
        raise NumericalError(f"least squares failed (cholesky): {err}") from None
    resid = Y - P @ theta
    rms = np.sqrt(np.mean(resid * resid, axis=0)) if P.shape[0] else np.zeros(Y.shape[1])
    k = Y.shape[1]
    return tuple(
        LeastSquaresResult(
            theta=np.ascontiguousarray(theta[:, j]),
            Q=Q if j == k - 1 else Q.copy(),
            rank=rank,
            cond=cond,
            singular_values=np.empty(0),
            residual_rms=float(rms[j]),
            solver="cholesky",
            shift=mu,
        )
        for j in range(k)
    )


def batch_least_squares(
    P: np.ndarray, y: np.ndarray, delta: float, *, solver: str = "auto"
) -> LeastSquaresResult:
    """Batch least squares (eq 2.40-2.42), with the RLS seed covariance.

    Parameters
    ----------
    P : numpy.ndarray of shape (n_samples, n_params)
        Regressor matrix (eq 2.36).
    y : numpy.ndarray of shape (n_samples,)
        Targets (eq 2.35).
    delta : float
        Ridge added to ``P^T P`` for ``Q`` only (``theta`` is not regularised); > 0 keeps
        ``Q`` finite when rules outnumber samples or some rules never fire.
    solver : {"auto", "qr", "svd", "cholesky"}, default "auto"
        The factorisation and its rank rule (see :func:`batch_least_squares_shared`).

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
