"""The root-finding exact inverse as straight-line SX: a fixed number of Newton iterations.

For a plant whose residual is not affine in u, :class:`~nimc_toolbox.plants.PlantInverse`
solves f(y, ..., y^(n), u) = 0 with CasADi's Newton root-finder, for which CasADi writes
no C, so a loop with it stayed on the Python path. :func:`newton_inverse` unrolls the
same Newton iteration (full steps u <- u - (df/du)^-1 f, the root-finder's stopping
rule: no further step once max|f| <= 1e-12 or max|(df/du)^-1 f| <= 1e-12, CasADi's
defaults) :data:`INVERSE_ITERATIONS` times into one SX expression, as
:class:`~nimc_toolbox.plants.NewtonSeedStepper` does for the backward-difference step.

It starts where the Python path starts in a run: from the previous sample's root (the
loop hands it in). Where that start is singular or not finite (the first sample, whose
previous input is 0: singular for an input that enters squared) it starts from the
steady input at the point's outputs, itself an unrolled Newton on f(y, 0, ..., 0, u) = 0
from the first regular one of :func:`~nimc_toolbox.plants._roots.start_candidates`.
A fixed count cannot know whether it converged, and a warm start cannot know whether the
Python path's multi-start search would have picked another root: the loop checks the run
afterwards (:func:`inverse_agrees`) and replays it on the Python path where it fails.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ._roots import ROOT_RTOL, in_range, start_candidates

if TYPE_CHECKING:
    from ._inverse import PlantInverse
    from ._plant import Plant

__all__ = ["AGREEMENT_RTOL", "INVERSE_ITERATIONS", "inverse_agrees", "newton_inverse"]

INVERSE_ITERATIONS = 8
"""Newton iterations per sample (at most) of the unrolled inverse, and of its steady-input
start. From the previous sample's root the root-finder stops within 2-4 on the plants
of ``benchmarks/bench_compare.py`` (heater u^2, stage tanh u); the check catches the
rest."""

AGREEMENT_RTOL = 1e-10
"""A compiled sample agrees with the Python path where the root-finder, started from
the compiled previous root, lands within AGREEMENT_RTOL * (1 + |u|) of the compiled u."""

_ABSTOL = 1e-12
_ABSTOL_STEP = 1e-12
_REST_STARTS = 4


def _newton(f_of, u: ca.SX, args: list, iterations: int) -> ca.SX:
    """``iterations`` unrolled Newton steps on f_of(u, *args) = 0 from u (stopping rule)."""
    us = ca.SX.sym("us", u.numel())
    fs = f_of(us, *args)
    jac = ca.jacobian(fs, us)
    delta = fs / jac if us.numel() == 1 else ca.solve(jac, fs)
    step_of = ca.Function("newton_delta", [us, *args], [fs, delta])
    done = ca.SX(0)
    for _ in range(iterations):
        f_k, step = step_of(u, *args)
        small_f = ca.mmax(ca.fabs(f_k)) <= _ABSTOL
        small_step = ca.mmax(ca.fabs(step)) <= _ABSTOL_STEP
        done = ca.logic_or(done, ca.logic_or(small_f, small_step))
        u = ca.if_else(done, u, u - step)
    return u


def _regular(f_of, at: ca.SX, args: list) -> ca.SX:
    """1 where df/du at u = ``at`` is nonsingular and f finite (the root search's screen)."""
    us = ca.SX.sym("us", at.numel())
    fs = f_of(us, *args)
    det, f = ca.substitute([ca.fabs(ca.det(ca.jacobian(fs, us))), fs], [us], [at])
    ok = ca.logic_and(det > 0, det < ca.inf)
    for j in range(f.numel()):
        ok = ca.logic_and(ok, ca.fabs(f[j]) < ca.inf)
    return ok


def newton_inverse(plant: Plant, iterations: int = INVERSE_ITERATIONS) -> ca.Function:
    """The unrolled Newton inverse ``(d, u_start, p) -> (u, authority, accepted)``.

    Parameters
    ----------
    plant : Plant
        An input-output plant whose residual is not affine in u.
    iterations : int, default :data:`INVERSE_ITERATIONS`

    Returns
    -------
    casadi.Function
        d of shape (q (n + 1),) (level-major, as :class:`PlantInverse` takes it),
        u_start (q,) the previous root, p the parameters; u (q,), the authority
        |det df/du| / |det df/dy^(n)| at u, and accepted 1 where u is finite, a root
        by the Python path's test (|f| <= ROOT_RTOL (1 + max|d| + max|u|), the root
        search's, which is the looser of its two) and inside
        ``input_range`` (the authority is left to the caller's threshold).
    """
    q, n = plant.n_outputs, plant.order
    d = ca.SX.sym("d", q * (n + 1))
    u0 = ca.SX.sym("u0", q)
    p = ca.SX.sym("p", plant.parameter_symbol.numel())
    res = plant.residual_function

    def f_full(u: ca.SX, d_: ca.SX, p_: ca.SX) -> ca.SX:
        return res(d_, u, p_)

    def f_rest(u: ca.SX, y_: ca.SX, p_: ca.SX) -> ca.SX:
        return res(ca.vertcat(y_, ca.DM.zeros(q * n)), u, p_)

    y = d[:q]
    # the steady input's start: the first regular candidate (the root search's screen)
    starts = start_candidates(plant.input_range)[:_REST_STARTS]
    rest_start = ca.DM(starts[-1])
    for s in starts[::-1]:
        s = ca.DM(s)
        rest_start = ca.if_else(_regular(f_rest, s, [y, p]), s, rest_start)
    steady = _newton(f_rest, rest_start, [y, p], iterations)
    start = ca.if_else(_regular(f_full, u0, [d, p]), u0, steady)
    u = _newton(f_full, start, [d, p], iterations)
    f = f_full(u, d, p)
    us = ca.SX.sym("ua", q)
    fa = f_full(us, d, p)
    jtop = ca.jacobian(fa, d[q * n :])
    measure_f = ca.Function(
        "authority", [us, d, p], [ca.fabs(ca.det(ca.jacobian(fa, us))) / ca.fabs(ca.det(jtop))]
    )
    authority = measure_f(u, d, p)
    # the root search's test (its first start is the previous root, after the warm
    # call's stricter max(|D|, |u|) test): what the Python path accepts from that start
    accepted = ca.mmax(ca.fabs(f)) <= ROOT_RTOL * (1.0 + ca.mmax(ca.fabs(d)) + ca.mmax(ca.fabs(u)))
    for j, (lo, hi) in enumerate(plant.input_range):
        slack_lo = 1e-10 * (1.0 + (abs(lo) if np.isfinite(lo) else 0.0))
        slack_hi = 1e-10 * (1.0 + (abs(hi) if np.isfinite(hi) else 0.0))
        if np.isfinite(lo):
            accepted = ca.logic_and(accepted, u[j] >= lo - slack_lo)
        if np.isfinite(hi):
            accepted = ca.logic_and(accepted, u[j] <= hi + slack_hi)
    return ca.Function(
        f"{plant.casadi_name}_phi_newton",
        [d, u0, p],
        [u, authority, accepted],
        ["d", "u_start", "p"],
        ["u", "authority", "accepted"],
    )


def inverse_agrees(
    inverse: PlantInverse, D: np.ndarray, roots: np.ndarray
) -> tuple[int | None, float]:
    """Whether a compiled run's roots are the Python path's, sample by sample.

    The Python path (:meth:`PlantInverse.__call__`, one point at a time) starts each
    sample from its previous root. Sample 1 is solved by ``inverse`` itself (from
    whatever it starts, as the Python run would); from sample 2 on, CasADi's root-finder
    (the Python path's) starts, for all samples at once, from the compiled previous
    root, and its root must pass the Python path's acceptance (a root by ROOT_RTOL,
    inside ``input_range``, authority at the threshold) and lie within
    :data:`AGREEMENT_RTOL` of the compiled one. Where every sample agrees, a Python run
    takes the same roots to round-off. ``inverse``'s warm start is left at the last
    root, as a Python run leaves it.

    Parameters
    ----------
    inverse : PlantInverse
        The root-finding inverse (``affine`` False).
    D : numpy.ndarray of shape (m, q, n + 1)
        The derivative arrays the compiled run inverted, samples 1 ... m.
    roots : numpy.ndarray of shape (m, q)
        Its roots (unscaled).

    Returns
    -------
    (int or None, float)
        The first sample (1-based) that does not agree (None: all agree), and the
        largest relative difference found.
    """
    m = D.shape[0]
    if m == 0:
        return None, 0.0
    plant = inverse.plant
    worst = 0.0
    try:
        first = np.asarray(inverse(D[0]), dtype=float).ravel()
    except Exception:
        return 1, float("inf")
    diff = float(np.max(np.abs(first - roots[0]) / (1.0 + np.abs(roots[0]))))
    worst = max(worst, diff)
    if not diff <= AGREEMENT_RTOL:
        return 1, worst
    if m > 1:
        cols = D[1:].transpose(0, 2, 1).reshape(m - 1, -1).T
        us, fs, auth = inverse._newton.map(m - 1)(roots[:-1].T, cols, plant.p)
        us = np.asarray(us).reshape(plant.n_outputs, -1)
        fs = np.asarray(fs).reshape(plant.n_outputs, -1)
        auth = np.asarray(auth).ravel()
        scale = np.abs(cols).max(axis=0) + np.abs(us).max(axis=0)
        with np.errstate(invalid="ignore"):
            ok = (
                np.isfinite(us).all(axis=0)
                & (np.abs(fs).max(axis=0) <= ROOT_RTOL * (1.0 + scale))
                & (auth >= inverse.threshold)
                & in_range(us, plant.input_range)
            )
            rel = np.abs(us.T - roots[1:]) / (1.0 + np.abs(roots[1:]))
            rel_max = rel.max(axis=1)
        ok &= rel_max <= AGREEMENT_RTOL
        finite = rel_max[np.isfinite(rel_max)]
        if finite.size:
            worst = max(worst, float(finite.max()))
        if not ok.all():
            return int(np.flatnonzero(~ok)[0]) + 2, worst
    inverse._last = np.array(roots[-1], dtype=float)
    return None, worst
