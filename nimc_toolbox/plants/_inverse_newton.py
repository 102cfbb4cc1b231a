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
from the first regular one of :func:`~nimc_toolbox.plants._roots.start_candidates`; where
the warm start reaches no accepted root it runs once more from that steady input.
A fixed count cannot know whether it converged, and a warm start cannot know whether the
Python path's multi-start search would have picked another root: the loop checks the run
afterwards (:func:`inverse_agrees`) and replays it on the Python path where it fails.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..exceptions import NotInvertibleError
from ._roots import ROOT_RTOL, in_range, start_candidates
from ._unrolled_newton import unrolled_newton

if TYPE_CHECKING:
    from ._inverse import PlantInverse
    from ._plant import Plant

__all__ = ["AGREEMENT_RTOL", "INVERSE_ITERATIONS", "inverse_agrees", "newton_inverse"]

INVERSE_ITERATIONS = 8
"""Newton iterations per sample (at most) of the unrolled inverse, and of its steady-input
start. From the previous sample's root the root-finder stops within 2-4 on the plants
of ``benchmarks/bench_compare.py`` (heater u^2, stage tanh u); the check catches the
rest."""

COLD_FACTOR = 3
"""The second attempt, from the steady input (which may lie far from the root: on the
heater after a lost sample, u = 1.28 for a root at 0.028), runs COLD_FACTOR times as many
iterations."""

AGREEMENT_RTOL = 1e-10
"""A compiled sample agrees with the Python path where the root-finder, started from
the compiled previous root, lands within AGREEMENT_RTOL * (1 + |u|) of the compiled u."""

_REST_STARTS = 4


def _newton(f_of, u: ca.SX, args: list, iterations: int) -> ca.SX:
    """``iterations`` unrolled Newton steps on f_of(u, *args) = 0 from u (stopping rule)."""
    us = ca.SX.sym("us", u.numel())
    fs = f_of(us, *args)
    jac = ca.jacobian(fs, us)
    delta = fs / jac if us.numel() == 1 else ca.solve(jac, fs)
    step_of = ca.Function("newton_delta", [us, *args], [fs, delta])
    return unrolled_newton(step_of, u, args, iterations)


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

    def accepts(u: ca.SX) -> ca.SX:
        # the root search's test (its first start is the previous root, after the warm
        # call's stricter max(|D|, |u|) test): what the Python path accepts from there
        f = f_full(u, d, p)
        ok = ca.mmax(ca.fabs(f)) <= ROOT_RTOL * (1.0 + ca.mmax(ca.fabs(d)) + ca.mmax(ca.fabs(u)))
        for j, (lo, hi) in enumerate(plant.input_range):
            if np.isfinite(lo):
                ok = ca.logic_and(ok, u[j] >= lo - 1e-10 * (1.0 + abs(lo)))
            if np.isfinite(hi):
                ok = ca.logic_and(ok, u[j] <= hi + 1e-10 * (1.0 + abs(hi)))
        return ok

    start = ca.if_else(_regular(f_full, u0, [d, p]), u0, steady)
    warm = _newton(f_full, start, [d, p], iterations)
    # where the previous input did not lead to a root: once more from the steady input
    cold = _newton(f_full, steady, [d, p], COLD_FACTOR * iterations)
    took = accepts(warm)
    u = ca.if_else(took, warm, cold)
    accepted = ca.logic_or(took, accepts(cold))
    us = ca.SX.sym("ua", q)
    fa = f_full(us, d, p)
    jtop = ca.jacobian(fa, d[q * n :])
    measure_f = ca.Function(
        "authority", [us, d, p], [ca.fabs(ca.det(ca.jacobian(fa, us))) / ca.fabs(ca.det(jtop))]
    )
    authority = measure_f(u, d, p)
    return ca.Function(
        f"{plant.casadi_name}_phi_newton",
        [d, u0, p],
        [u, authority, accepted],
        ["d", "u_start", "p"],
        ["u", "authority", "accepted"],
    )


def inverse_agrees(
    inverse: PlantInverse,
    D: np.ndarray,
    roots: np.ndarray,
    lost: np.ndarray | None = None,
) -> tuple[int | None, float]:
    """Whether a compiled run's roots are the Python path's, sample by sample.

    The Python path (:meth:`PlantInverse.__call__`, one point at a time) starts each
    sample from its last root. Where the previous sample had a root, CasADi's
    root-finder (the Python path's) starts, for all those samples at once, from the
    compiled previous root, and its root must pass the Python path's acceptance (a root
    by ROOT_RTOL, inside ``input_range``, authority at the threshold) and lie within
    :data:`AGREEMENT_RTOL` of the compiled one. Sample 1, the samples where the
    compiled step found no root (``lost``) and those right after are solved by
    ``inverse`` itself, one by one, from the root the Python path would start from: a
    lost sample agrees where it raises too
    (:class:`~nimc_toolbox.exceptions.NotInvertibleError`). Where every sample agrees,
    a Python run takes the same roots to round-off. ``inverse``'s warm start is left
    at the last root, as a Python run leaves it (where some sample disagrees, as it
    was before: the Python replay starts where the compiled run did).

    Parameters
    ----------
    inverse : PlantInverse
        The root-finding inverse (``affine`` False).
    D : numpy.ndarray of shape (m, q, n + 1)
        The derivative arrays the compiled run inverted, samples 1 ... m.
    roots : numpy.ndarray of shape (m, q)
        Its roots (unscaled; ignored where ``lost``).
    lost : numpy.ndarray of bool, shape (m,), optional
        Samples where the compiled step found no root (and saturated instead).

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
    lost = np.zeros(m, dtype=bool) if lost is None else np.asarray(lost, dtype=bool)
    worst = 0.0
    first_bad: int | None = None
    batch = np.flatnonzero(~lost[1:] & ~lost[:-1]) + 1  # 0-based samples
    if batch.size:
        cols = D[batch].transpose(0, 2, 1).reshape(batch.size, -1).T
        us, fs, auth = inverse.newton_from(roots[batch - 1].T, cols)
        scale = np.abs(cols).max(axis=0) + np.abs(us).max(axis=0)
        with np.errstate(invalid="ignore"):
            ok = (
                np.isfinite(us).all(axis=0)
                & (np.abs(fs).max(axis=0) <= ROOT_RTOL * (1.0 + scale))
                & (auth >= inverse.threshold)
                & in_range(us, plant.input_range)
            )
            rel_max = (np.abs(us.T - roots[batch]) / (1.0 + np.abs(roots[batch]))).max(axis=1)
        ok &= rel_max <= AGREEMENT_RTOL
        finite = rel_max[np.isfinite(rel_max)]
        if finite.size:
            worst = max(worst, float(finite.max()))
        if not ok.all():
            first_bad = int(batch[np.flatnonzero(~ok)[0]]) + 1
    start = inverse.last_root  # what the Python run starts sample 1 from
    # the root a Python run starts sample k from: the last one it found before k
    found = np.where(~lost, np.arange(m), -1)
    prior = np.concatenate([[-1], np.maximum.accumulate(found)[:-1]])
    gone = np.flatnonzero(lost)
    if gone.size:  # no root anywhere, as the Python path's whole search says: all at once
        cols = D[gone].transpose(0, 2, 1).reshape(gone.size, -1).T
        has = prior[gone] >= 0
        for group, first in ((has, True), (~has, False)):
            idx = gone[group]
            if idx.size == 0:
                continue
            if first:
                last = roots[prior[idx]].T
            elif start is not None:
                last = np.tile(np.asarray(start, dtype=float)[:, None], (1, idx.size))
            else:
                last = None
            search = inverse.search(cols[:, group], last)
            if search.done.any():
                k = int(idx[np.flatnonzero(search.done)[0]]) + 1
                first_bad = k if first_bad is None else min(first_bad, k)
    special = np.setdiff1d(np.arange(m), np.union1d(batch, gone))
    for k in special:  # sample 1 and the ones after a lost sample: one by one
        if first_bad is not None and k + 1 >= first_bad:
            break
        j = prior[k]
        inverse.last_root = roots[j] if j >= 0 else start
        try:
            u = np.asarray(inverse(D[k]), dtype=float).ravel()
        except NotInvertibleError:
            u = None
        diff = (
            math.inf
            if u is None
            else float(np.max(np.abs(u - roots[k]) / (1.0 + np.abs(roots[k]))))
        )
        worst = max(worst, diff)
        if not diff <= AGREEMENT_RTOL:
            first_bad = int(k) + 1
            break
    kept = np.flatnonzero(~lost)
    if first_bad is None and kept.size:  # where a Python run leaves it
        inverse.last_root = roots[kept[-1]]
    else:  # as before the run: the replay starts where the compiled run started
        inverse.last_root = start
    return first_bad, worst
