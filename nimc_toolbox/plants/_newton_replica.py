"""CasADi's ``newton`` root-finder, line search included, as a compiled-VM loop.

The root searches of the exact inverse (:class:`~nimc_toolbox.plants.PlantInverse`)
start CasADi's Newton root-finder from several starts and keep the first good root.
Where a start leads to no root (an input that enters squared asked for a negative
square, a saturation asked for more than it gives) the root-finder runs its 50
iterations, each with a backtracking line search of up to ~60 halvings, through its
function-call machinery: about 3.5 ms per column and start, which made the heater of
``benchmarks/bench_compare.py`` spend ~10 s in searches that find nothing.

:class:`NewtonReplica` runs the same algorithm (CasADi 3.8 ``newton.cpp``: stop where
max|f| <= abstol; else solve J δ = f, stop where max|δ| <= abstolStep; else try
x - α δ for α = 1, 1/2, 1/4, ... and take the first trial with
max|f_trial| <= (1 - α/2) max|f|, stopping the whole iteration where α max|δ| <=
abstolStep comes first) as one SX iteration folded ``max_iter`` times, with the same
floating-point operations in the same order, so its iterates are the root-finder's bit
for bit. Each column also carries a *trust* flag that drops where the replica cannot
vouch for that: a line search that would need more than :data:`LINE_SEARCH_TRIALS`
halvings, or a Jacobian that is singular or not finite at an iterate the root-finder
would factorise (its sparse LU then fails, which the replica does not imitate). Those
columns, and only those, are handed to the root-finder itself. The results are the
root-finder's in every column, at ~1/50 of the cost where they fail.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ._unrolled_newton import ABSTOL, ABSTOL_STEP

__all__ = ["LINE_SEARCH_TRIALS", "NewtonReplica", "replica_iteration"]

LINE_SEARCH_TRIALS = 64
"""Trials (α = 1 ... 2^-63) of one replicated line search. The root-finder's own search
ends where α max|δ| <= 1e-12, so 64 trials cover every step up to max|δ| = 9.2e6; a
search that is still undecided after them marks its column untrusted."""


def _inf_norm(v: ca.SX) -> ca.SX:
    """max_i |v_i| as the root-finder takes it: from 0, NaN entries skipped (fmax)."""
    acc = ca.SX(0)
    for i in range(v.numel()):
        acc = ca.fmax(acc, ca.fabs(v[i]))
    return acc


def replica_iteration(residual: ca.Function, q: int, n_args: int, trials: int) -> ca.Function:
    """One iteration of the root-finder on the state z = (x, stopped, trusted, args).

    Parameters
    ----------
    residual : casadi.Function
        ``(u, a) -> f``, f and u of length q, a of length ``n_args``.
    q : int
        The number of unknowns.
    n_args : int
        The length of the other argument a (stacked in z).
    trials : int
        Line-search trials (α = 1, 1/2, ..., 2^(1 - trials)); a search still undecided
        after them leaves the column untrusted.

    Returns
    -------
    casadi.Function
        ``z -> (z, undecided)``, z of length q + 2 + n_args; ``undecided`` is 1 where
        the line search was still open after its last trial.
    """
    z = ca.SX.sym("z", q + 2 + n_args)
    x, stopped, trusted, args = z[:q], z[q], z[q + 1], z[q + 2 :]
    us = ca.SX.sym("us", q)
    a_s = ca.SX.sym("a", n_args)
    f_s = residual(us, a_s)
    jac = ca.jacobian(f_s, us)
    delta_s = f_s / jac if q == 1 else ca.solve(jac, f_s)
    step = ca.Function("newton_step", [us, a_s], [f_s, delta_s, ca.det(jac)])
    g = ca.Function("newton_g", [us, a_s], [f_s])
    f, delta, det = step(x, args)
    abstol = _inf_norm(f)
    converged = abstol <= ABSTOL
    solving = ca.logic_and(ca.logic_not(stopped), ca.logic_not(converged))
    regular = ca.logic_and(ca.fabs(det) > 0, ca.fabs(det) < ca.inf)
    trusted = ca.logic_and(trusted, ca.logic_not(ca.logic_and(solving, ca.logic_not(regular))))
    step_norm = _inf_norm(delta)
    moving = ca.logic_and(solving, ca.logic_not(step_norm <= ABSTOL_STEP))
    decided, failed, new_x = ca.SX(0), ca.SX(0), x
    for h in range(trials):
        alpha = 0.5**h
        trial = x + (-alpha) * delta  # casadi_axpy(n, -alpha, f, x_trial)
        accept = _inf_norm(g(trial, args)) <= (1 - alpha / 2) * abstol
        give_up = alpha * step_norm <= ABSTOL_STEP
        open_ = ca.logic_not(decided)
        new_x = ca.if_else(ca.logic_and(open_, accept), trial, new_x)
        failed = ca.logic_or(
            failed, ca.logic_and(open_, ca.logic_and(ca.logic_not(accept), give_up))
        )
        decided = ca.logic_or(decided, ca.logic_or(accept, give_up))
    undecided = ca.logic_and(moving, ca.logic_not(decided))
    x_next = ca.if_else(ca.logic_and(moving, ca.logic_not(failed)), new_x, x)
    stopped = ca.logic_or(stopped, ca.logic_not(moving))
    stopped = ca.logic_or(stopped, ca.logic_and(moving, failed))
    return ca.Function(
        "newton_iteration", [z], [ca.vertcat(x_next, stopped, trusted, args), undecided]
    )


QUICK_ITERATIONS = 8
"""Iterations of the straight-line first pass. A column that has stopped within them,
every line search decided within :data:`QUICK_TRIALS` trials, is done; the others run
the folded replica from their start."""

QUICK_TRIALS = 8
"""Line-search trials of the first pass, and of each folded iteration before it turns to
the full :data:`LINE_SEARCH_TRIALS`."""


def _quick(iteration: ca.Function, q: int, nz: int) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(z0, z, done): :data:`QUICK_ITERATIONS` iterations of ``iteration`` in SX from z0.

    ``done`` is 1 where the column stopped and every search was decided.
    """
    z = ca.SX.sym("z", nz)
    exact, zk = ca.SX(1), z
    for _ in range(QUICK_ITERATIONS):
        zk, undecided = iteration(zk)
        exact = ca.logic_and(exact, ca.logic_not(undecided))
    return z, zk, ca.logic_and(exact, zk[q])


def _folded(residual: ca.Function, q: int, n_args: int, max_iter: int) -> ca.Function:
    """``z -> z``: ``max_iter`` iterations, each evaluated only as far as it is needed.

    A stopped column skips its iteration and a line search decided within
    :data:`QUICK_TRIALS` trials skips the others (MX conditionals evaluate one branch).
    """
    quick = replica_iteration(residual, q, n_args, QUICK_TRIALS)
    full = replica_iteration(residual, q, n_args, LINE_SEARCH_TRIALS)
    nz = q + 2 + n_args
    z, z1 = ca.MX.sym("z", nz), ca.MX.sym("z1", nz)
    keep = ca.Function("keep", [z, z1], [z1])
    search = ca.Function("search", [z, z1], [_untrust(full, z, q)])
    searched = ca.Function.conditional("line_search", [keep], search)
    z1, open_ = quick(z)
    iteration = ca.Function("iteration", [z], [searched(open_, z, z1)])
    stop = ca.Function("stop", [z], [z])
    skip = ca.Function.conditional("skip_stopped", [iteration], stop)
    return ca.Function("iterate", [z], [skip(z[q], z)]).fold(max_iter)


def _untrust(full: ca.Function, z: ca.MX, q: int) -> ca.MX:
    """The full iteration's z, its trust flag dropped where the search stayed open."""
    z_next, undecided = full(z)
    return ca.vertcat(z_next[: q + 1], z_next[q + 1] * (1 - undecided), z_next[q + 2 :])


_BUILT: dict[tuple, tuple] = {}
"""Replica functions already built, by (id of the plant's residual function, max_iter);
the residual function is kept with its entry so its id stays its own."""


def _replica_functions(
    residual_function: ca.Function, q: int, max_iter: int
) -> tuple[ca.Function, ...]:
    """The two passes of the replica for a plant's ``(d, u, p) -> f`` (cached).

    ``quick: z0 -> (u, f, authority, trusted, done)`` (straight-line SX, the first
    :data:`QUICK_ITERATIONS` iterations) and ``slow: z0 -> (u, f, authority, trusted)``
    (all ``max_iter``), z0 = (u0, 0, 1, d, p); then both with their outputs stacked
    into one column.
    """
    key = (id(residual_function), int(max_iter))
    hit = _BUILT.get(key)
    if hit is not None and hit[0] is residual_function:
        return hit[1]
    n_d, n_p = residual_function.size1_in(0), residual_function.size1_in(2)
    us, a_s = ca.SX.sym("u", q), ca.SX.sym("a", n_d + n_p)
    d_s, p_s = a_s[:n_d], a_s[n_d:]
    f_s = residual_function(d_s, us, p_s)
    residual = ca.Function("g", [us, a_s], [f_s])
    jtop = ca.jacobian(f_s, d_s[n_d - q :])
    measure = ca.fabs(ca.det(ca.jacobian(f_s, us))) / ca.fabs(ca.det(jtop))
    nz = q + 2 + n_d + n_p
    zs = ca.SX.sym("z", nz)
    tail = ca.Function("newton_tail", [us, a_s], [f_s, measure])
    finish = ca.Function("newton_finish", [zs], [zs[:q], *tail(zs[:q], zs[q + 2 :]), zs[q + 1]])
    z0, zq, done = _quick(replica_iteration(residual, q, n_d + n_p, QUICK_TRIALS), q, nz)
    quick = ca.Function("newton_replica_quick", [z0], [*finish(zq), done])
    zm = ca.MX.sym("z", nz)
    slow = ca.Function(
        "newton_replica", [zm], finish(_folded(residual, q, n_d + n_p, max_iter)(zm))
    )
    if len(_BUILT) >= 64:
        _BUILT.pop(next(iter(_BUILT)))
    zp = ca.SX.sym("z", nz)
    packed = (  # one output each: a call converts one matrix, not four or five
        ca.Function("newton_replica_quick_packed", [zp], [ca.vertcat(*quick(zp))]),
        ca.Function("newton_replica_packed", [zm], [ca.vertcat(*slow(zm))]),
    )
    _BUILT[key] = (residual_function, (quick, slow, *packed))
    return quick, slow, *packed


class NewtonReplica:
    """``(u0, d, p) -> (u, f, authority)`` of the root-finder, column by column.

    Built on first use (and shared by plants with the same residual function, e.g. a
    plant and its :meth:`~nimc_toolbox.plants.Plant.with_parameters` copies).

    Parameters
    ----------
    residual_function : casadi.Function
        The plant's ``(d, u, p) -> f``, d level-major of length q (n + 1).
    rootfinder : casadi.Function
        ``(u0, d, p) -> (u, f, authority)`` with CasADi's root-finder (``max_iter``
        iterations, the other options its defaults): the reference, and what untrusted
        columns are handed to.
    q : int
        The number of inputs (= outputs).
    max_iter : int
        The root-finder's ``max_iter``.
    """

    def __init__(
        self, residual_function: ca.Function, rootfinder: ca.Function, q: int, max_iter: int
    ) -> None:
        self.residual_function, self.rootfinder = residual_function, rootfinder
        self.q, self.max_iter = q, max_iter
        self.n_d = residual_function.size1_in(0)
        self._functions: tuple[ca.Function, ...] | None = None
        self.untrusted = 0
        """Columns handed to the root-finder so far."""

    @property
    def functions(self) -> tuple[ca.Function, ca.Function]:
        """The two passes ``quick`` and ``slow`` (:func:`_replica_functions`)."""
        quick, slow, _, _ = self._built()
        return quick, slow

    def _built(self) -> tuple[ca.Function, ...]:
        if self._functions is None:
            self._functions = _replica_functions(self.residual_function, self.q, self.max_iter)
        return self._functions

    def __call__(self, starts: Any, cols: Any, p: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The root-finder's (u, f, authority) from ``starts`` (q, m) for ``cols`` (n_d, m).

        Returns
        -------
        (u, f, authority) : numpy.ndarray of shapes (q, m), (q, m), (m,)
        """
        q = self.q
        starts = np.asarray(starts, dtype=float).reshape(q, -1)
        cols = np.asarray(cols, dtype=float).reshape(self.n_d, -1)
        m = cols.shape[1]
        p = np.asarray(p, dtype=float).reshape(-1)
        z0 = np.empty((q + 2 + self.n_d + p.size, m))
        z0[:q] = starts
        z0[q], z0[q + 1] = 0.0, 1.0
        z0[q + 2 : q + 2 + self.n_d] = cols
        z0[q + 2 + self.n_d :] = p[:, None]
        _, _, quick, slow = self._built()
        out = np.asarray(quick(z0) if m == 1 else quick.map(m)(z0), dtype=float)
        us, fs = out[:q].copy(), out[q : 2 * q].copy()
        auth, trusted, done = out[2 * q].copy(), out[2 * q + 1].copy(), out[2 * q + 2] == 1
        rest = np.flatnonzero(~done)
        if rest.size:
            fn = slow if rest.size == 1 else slow.map(int(rest.size))
            later = np.asarray(fn(z0[:, rest]), dtype=float)
            us[:, rest], fs[:, rest] = later[:q], later[q : 2 * q]
            auth[rest], trusted[rest] = later[2 * q], later[2 * q + 1]
        bad = np.flatnonzero(trusted != 1)
        if bad.size:
            self.untrusted += int(bad.size)
            rf = self.rootfinder if bad.size == 1 else self.rootfinder.map(int(bad.size))
            u_b, f_b, a_b = (
                np.asarray(v, dtype=float) for v in rf(starts[:, bad], cols[:, bad], p)
            )
            us[:, bad] = u_b.reshape(q, -1)
            fs[:, bad] = f_b.reshape(q, -1)
            auth[bad] = a_b.reshape(-1)
        return us, fs, auth

    def map(self, m: int) -> NewtonReplica:
        """Itself: a call takes any number of columns (as ``casadi.Function.map``)."""
        return self

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_functions"] = None  # rebuilt (or found in the cache) on first use
        return state
