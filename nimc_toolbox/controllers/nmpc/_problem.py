"""The optimal control problem behind :class:`~nimc_toolbox.controllers.NMPC`.

:class:`TrackingOCP` is the multiple-shooting NLP (decision variables X_0, U_0, X_1,
..., U_{N-1}, X_N; the state is the plant's (y, y', ..., y^(n-1)) level by level) and
its CasADi solver: IPOPT, or one SQP iteration with qrqp (the real-time iteration).
Both use a Gauss-Newton Hessian by default: the cost is a linear least-squares function
of (X, U), so its Hessian is constant and exact; only the curvature of the dynamics
constraints is dropped. A solve never raises: :class:`OCPSolution` says what happened.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np

from ...plants import Plant, StateSpacePlant, make_stepper
from .._limits import InputLimits

__all__ = [
    "LIMIT_TOLERANCE",
    "Hessian",
    "OCPSolution",
    "Solver",
    "SolverStatus",
    "TrackingOCP",
]


class Solver(str, Enum):
    """How the NLP is solved at every sample."""

    IPOPT = "ipopt"
    """Interior point (CasADi's ``nlpsol("ipopt")``), to convergence at every sample."""
    SQP_RTI = "sqp-rti"
    """Real-time iteration: one SQP step (``sqpmethod`` with ``qrqp``) from the shifted plan."""


class Hessian(str, Enum):
    """The Hessian of the Lagrangian the solver uses."""

    GAUSS_NEWTON = "gauss-newton"
    """The cost's Hessian (constant): the dynamics' curvature is dropped."""
    EXACT = "exact"
    """CasADi's exact Hessian of the Lagrangian."""


class SolverStatus(int, Enum):
    """Outcome of one solve (the ``solver_status`` signal)."""

    OK = 0
    """Converged (IPOPT), or the QP of the iteration was solved (SQP-RTI)."""
    ITERATION_LIMIT = 1
    """IPOPT stopped at ``max_iter`` (or its time limit) without converging."""
    INFEASIBLE = 2
    """The solver found the constraints infeasible (e.g. rate and magnitude limits)."""
    FAILED = 3
    """Any other failure: restoration failed, NaN, an exception in the solver."""


LIMIT_TOLERANCE = 1e-6
"""A plan breaks an input limit when it is off by more than this times max(1, |bounds|)."""


@dataclass(frozen=True, eq=False)
class OCPSolution:
    """One solve of the tracking problem.

    Attributes
    ----------
    x : numpy.ndarray of shape (N + 1, n_states)
        Planned states at the nodes (node 0 is the start).
    u : numpy.ndarray of shape (N, q)
        Planned inputs, ``u[j]`` held over interval j.
    status : SolverStatus
    message : str
        The solver's own return status.
    iterations : int
    solve_time : float
        Wall time of the solver call (s).
    cost : float
        The objective at the returned point (NaN if the solver raised).
    violation : float
        Largest violation of the input limits (bounds and rate constraints) by the
        returned plan (``inf`` if it is not finite).
    defect : float
        Largest violation of the dynamics and initial-state constraints (the real-time
        iteration leaves some; a converged IPOPT solve about ``tol``).
    """

    x: np.ndarray
    u: np.ndarray
    status: SolverStatus
    message: str
    iterations: int
    solve_time: float
    cost: float
    violation: float
    defect: float

    @property
    def ok(self) -> bool:
        """Whether the solve counts as a success."""
        return self.status is SolverStatus.OK


class TrackingOCP:
    """Multiple-shooting output tracking with a move penalty, built once per (model, dt, grid).

    The cost, with e_j = y_j - y_d,j (y_j the first q states at node j) and
    Δu_0 = U_0 - u_prev, Δu_j = U_j - U_{j-1}::

        J = sum_{j=1}^{N} (τ_j / h) e_jᵀ Q e_j + sum_{j=0}^{N-1} Δu_jᵀ R Δu_j
            + (X_N - x_d)ᵀ P (X_N - x_d)

    with τ_j the length of interval j - 1 (dt for the first, h for the others), so the
    tracking term approximates (1/h) ∫ eᵀ Q e dt. Constraints: X_0 = x̂, X_{j+1} =
    F_j(X_j, U_j + d) (F_0 the model's RK4 ZOH step over dt, the others over h; d an
    input disturbance estimate, a parameter of each solve), low <= U_j <= high, and,
    where a rate limit is finite, |Δu_0| <= rate dt and |Δu_j| <= rate h. The
    parameters of a solve are x̂, the targets y_d,1 ... y_d,N and x_d, u_prev and d.

    Parameters
    ----------
    model : Plant
    dt : float
    multiple : int
        m, h = m dt.
    horizon : int
        N.
    Q, R : numpy.ndarray of shape (q,)
        Diagonals of the output and move weights.
    P : numpy.ndarray of shape (q * n,)
        Diagonal of the terminal weight.
    limits : InputLimits
    solver : Solver
    hessian : Hessian
    max_iter : int
    tol : float
    options : dict, optional
        Further options for ``casadi.nlpsol`` (merged over the defaults).
    """

    def __init__(
        self,
        model: Plant,
        dt: float,
        multiple: int,
        horizon: int,
        Q: np.ndarray,
        R: np.ndarray,
        P: np.ndarray,
        limits: InputLimits,
        solver: Solver,
        hessian: Hessian,
        max_iter: int,
        tol: float,
        options: dict[str, Any] | None = None,
    ) -> None:
        t0 = time.perf_counter()
        q, N = model.n_outputs, horizon
        first = make_stepper(model, dt, "rk").step_function
        rest = first if multiple == 1 else make_stepper(model, multiple * dt, "rk").step_function
        # the stepper's state: (y, ..., y^(n-1)), or (h(x), x) for a state-space model
        nx = int(first.size1_in(0))
        nt = q * model.order  # the terminal target (y, ..., y^(n-1)) at node N
        self.q, self.nx, self.N, self.dt, self.h = q, nx, N, dt, multiple * dt
        self.solver_kind = solver
        p = ca.DM(model.parameter_vector)
        X = [ca.SX.sym(f"X{j}", nx) for j in range(N + 1)]
        U = [ca.SX.sym(f"U{j}", q) for j in range(N)]
        x0, yd = ca.SX.sym("x0", nx), ca.SX.sym("yd", q, N)
        xd, up = ca.SX.sym("xd", nt), ca.SX.sym("up", q)
        dist = ca.SX.sym("d", q)
        self.tau = np.array([dt] + [self.h] * (N - 1))
        g, lbg, ubg = [X[0] - x0], [np.zeros(nx)], [np.zeros(nx)]
        linear = [np.zeros(nx, dtype=bool)]  # which rows of g are the (linear) rate limits
        J = 0
        Qd, Rd, Pd = ca.DM(Q), ca.DM(R), ca.DM(P)
        rate = limits.rate
        finite_rate = np.isfinite(rate)
        for j in range(N):
            step = first if j == 0 else rest
            g.append(step(X[j], U[j] + dist, p) - X[j + 1])
            lbg.append(np.zeros(nx))
            ubg.append(np.zeros(nx))
            linear.append(np.zeros(nx, dtype=bool))
            e = X[j + 1][:q] - yd[:, j]
            du = U[j] - (up if j == 0 else U[j - 1])
            J += self.tau[j] / self.h * ca.dot(Qd * e, e) + ca.dot(Rd * du, du)
            if finite_rate.any():
                idx = np.flatnonzero(finite_rate)
                g.append(du[idx.tolist()])
                bound = rate[idx] * self.tau[j]
                lbg.append(-bound)
                ubg.append(bound)
                linear.append(np.ones(idx.size, dtype=bool))
        if isinstance(model, StateSpacePlant):
            eN = model.derivative_function(X[N][q:], p) - xd
        else:
            eN = X[N] - xd
        J += ca.dot(Pd * eN, eN)
        w = ca.vertcat(*[ca.vertcat(X[j], U[j]) for j in range(N)], X[N])
        par = ca.vertcat(x0, ca.vec(yd), xd, up, dist)
        G = ca.vertcat(*g)
        self.n_w, self.n_p = w.numel(), par.numel()
        stride = nx + q
        self.x_index = np.array([[j * stride + i for i in range(nx)] for j in range(N + 1)])
        self.u_index = np.array([[j * stride + nx + i for i in range(q)] for j in range(N)])
        lbw, ubw = np.full(self.n_w, -np.inf), np.full(self.n_w, np.inf)
        lbw[self.u_index] = np.broadcast_to(limits.low, (N, q))
        ubw[self.u_index] = np.broadcast_to(limits.high, (N, q))
        self.lbw, self.ubw = lbw, ubw
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.rate_rows = np.concatenate(linear)
        finite_bounds = np.abs(np.concatenate([limits.low, limits.high]))
        finite_bounds = finite_bounds[np.isfinite(finite_bounds)]
        self.limit_tolerance = LIMIT_TOLERANCE * max(1.0, float(finite_bounds.max(initial=0.0)))
        nlp = {"x": w, "p": par, "f": J, "g": G}
        xs, us = ca.SX.sym("x", nx), ca.SX.sym("u", q)
        top = first(xs, us, p)[nx - q :]
        self.hold_step = ca.Function("nmpc_hold", [xs, us], [top, ca.jacobian(top, us)])
        """(x, u) -> (the top level of the state after one hold interval, its Jacobian in u)."""
        self.cost_function = ca.Function("nmpc_cost", [w, par], [J])
        opts = _solver_options(solver, hessian, max_iter, tol, w, par, J, G)
        opts.update(options or {})
        plugin = "ipopt" if solver is Solver.IPOPT else "sqpmethod"
        self.solver = ca.nlpsol(f"nmpc_{model.casadi_name}", plugin, nlp, opts)
        self._lock = threading.Lock()  # a problem may be shared by controllers (_shared)
        self._bind()
        self.build_time = time.perf_counter() - t0

    def _bind(self) -> None:
        """Bind numpy arrays to the solver's inputs and outputs (a CasADi FunctionBuffer).

        The keyword call converts six numpy inputs to DM and six outputs back on every
        solve, about half the time of a real-time iteration on a small model; the buffer
        evaluates the same solver on the same numbers in place (identical results).
        """
        self._in = {
            name: np.zeros(self.solver.nnz_in(name))
            for name in ("x0", "p", "lbx", "ubx", "lbg", "ubg")
        }
        for name, value in (
            ("lbx", self.lbw),
            ("ubx", self.ubw),
            ("lbg", self.lbg),
            ("ubg", self.ubg),
        ):
            self._in[name][:] = value
        # x and g side by side in one array: one finiteness check and one pass for the
        # limits and the defect per solve (the same element-wise figures as before)
        n_w, n_g = self.solver.nnz_out("x"), self.solver.nnz_out("g")
        self._wg = np.zeros(n_w + n_g)
        self._out = {"x": self._wg[:n_w], "f": np.zeros(1), "g": self._wg[n_w:]}
        self._low = np.concatenate([self.lbw, self.lbg])
        self._high = np.concatenate([self.ubw, self.ubg])
        self._limit_rows = np.concatenate([np.ones(n_w, dtype=bool), self.rate_rows])
        self._defect_rows = np.concatenate([np.zeros(n_w, dtype=bool), ~self.rate_rows])
        self._buffer, self._evaluate = self.solver.buffer()
        for name, arr in self._in.items():
            self._buffer.set_arg(self.solver.index_in(name), memoryview(arr))
        for name, arr in self._out.items():
            self._buffer.set_res(self.solver.index_out(name), memoryview(arr))
        f = self.hold_step
        self._hold_in = [np.zeros(f.nnz_in(i)) for i in range(2)]
        self._hold_nz = [np.zeros(f.nnz_out(i)) for i in range(2)]  # nonzeros only
        # where the nonzeros go (a Jacobian may have structural zeros)
        self._hold_where = [f.sparsity_out(i).get_triplet() for i in range(2)]
        q = self.q
        (r0, _), (r1, c1) = self._hold_where
        # dense outputs (the usual case): the nonzeros are the arrays, column-major
        self._hold_dense = list(r0) == list(range(q)) and (list(r1), list(c1)) == (
            [i for _ in range(q) for i in range(q)],
            [j for j in range(q) for _ in range(q)],
        )
        hold_buffer, self._hold_evaluate = f.buffer()
        for i, arr in enumerate(self._hold_in):
            hold_buffer.set_arg(i, memoryview(arr))
        for i, arr in enumerate(self._hold_nz):
            hold_buffer.set_res(i, memoryview(arr))
        self._hold_buffer = hold_buffer

    def hold(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:attr:`hold_step` at (x, u): the top level after one hold interval (q,) and its
        Jacobian in u (q, q), as new arrays."""
        q = self.q
        with self._lock:
            self._hold_in[0][:] = x
            self._hold_in[1][:] = u
            self._hold_evaluate()
            if self._hold_dense:
                return self._hold_nz[0].copy(), self._hold_nz[1].reshape((q, q), order="F").copy()
            top, jac = np.zeros(q), np.zeros((q, q))
            (r0, _), (r1, c1) = self._hold_where
            top[r0] = self._hold_nz[0]
            jac[r1, c1] = self._hold_nz[1]
        return top, jac

    def __deepcopy__(self, memo: dict) -> TrackingOCP:
        return self  # read-only after construction: copies of a controller share it

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for name in ("_lock", "_buffer", "_evaluate", "_in", "_out", "_hold_in", "_hold_nz"):
            del state[name]
        for name in ("_wg", "_low", "_high", "_limit_rows", "_defect_rows"):
            del state[name]
        for name in ("_hold_where", "_hold_evaluate", "_hold_buffer", "_hold_dense"):
            del state[name]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()
        self._bind()

    @property
    def node_times(self) -> np.ndarray:
        """Node times from the start of the plan, shape (N + 1,): 0, dt, dt + h, ..."""
        return np.concatenate([[0.0], np.cumsum(self.tau)])

    def pack(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Decision vector from planned states (N + 1, nx) and inputs (N, q)."""
        w = np.empty(self.n_w)
        w[self.x_index] = x
        w[self.u_index] = u
        return w

    def solve(
        self,
        x0: np.ndarray,
        y_ref: np.ndarray,
        x_ref: np.ndarray,
        u_prev: np.ndarray,
        guess: tuple[np.ndarray, np.ndarray],
        disturbance: np.ndarray | None = None,
    ) -> OCPSolution:
        """Solve from state ``x0`` towards ``y_ref`` (N, q) and ``x_ref`` (nx,).

        ``guess`` is (states (N + 1, nx), inputs (N, q)), the warm start;
        ``disturbance`` (q,) is added to every planned input inside the model (an
        input disturbance estimate; default zero). Never raises on a solver failure:
        the status says what happened.
        """
        d = np.zeros(self.q) if disturbance is None else disturbance
        yd = np.asarray(y_ref, dtype=float).reshape(-1)  # node by node: vec of (q, N)
        par = np.concatenate([x0, yd, x_ref, u_prev, d])
        with self._lock:  # the solver's statistics and the bound arrays belong to one call
            t0 = time.perf_counter()
            w0 = self._in["x0"]  # the warm start packed in place (pack's layout)
            w0[self.x_index] = guess[0]
            w0[self.u_index] = guess[1]
            self._in["p"][:] = par
            try:
                self._evaluate()
                evaluated = self._buffer.ret() == 0
            except RuntimeError:
                evaluated = False
            error = None
            if evaluated:
                wg, f = self._wg.copy(), float(self._out["f"][0])
                stats = self._buffer.stats()
            else:  # the solver stopped on an error: the keyword call says which, as before
                try:
                    sol = self.solver(
                        x0=w0, p=par, lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg
                    )
                except RuntimeError as exc:
                    error = exc
                else:
                    wg = np.concatenate(
                        [np.asarray(sol["x"]).ravel(), np.asarray(sol["g"]).ravel()]
                    )
                    f = float(sol["f"])
                    stats = self.solver.stats()
            elapsed = time.perf_counter() - t0
        if error is not None:
            exc = error
            msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
            x, u = guess
            fail = SolverStatus.FAILED
            return OCPSolution(x, u, fail, msg, 0, elapsed, math.nan, math.inf, math.inf)
        w = wg[: self.n_w]
        finite = bool(np.isfinite(wg).all())
        if finite:  # how far the plan leaves the bounds and the rate rows; the dynamics rows
            off = np.maximum(np.maximum(self._low - wg, wg - self._high), 0.0)
            violation = float(off[self._limit_rows].max(initial=0.0))
            defect = float(off[self._defect_rows].max(initial=0.0))
        else:
            violation = defect = math.inf
        iterations = int(stats.get("iter_count", 0))
        status = _status(
            self.solver_kind, stats, finite, iterations, violation <= self.limit_tolerance
        )
        return OCPSolution(
            x=w[self.x_index],
            u=w[self.u_index],
            status=status,
            message=_explained(str(stats.get("return_status", ""))),
            iterations=iterations,
            solve_time=elapsed,
            cost=f if finite else math.nan,
            violation=violation,
            defect=defect,
        )


def _solver_options(
    solver: Solver,
    hessian: Hessian,
    max_iter: int,
    tol: float,
    w: ca.SX,
    par: ca.SX,
    J: ca.SX,
    G: ca.SX,
) -> dict[str, Any]:
    gauss_newton = None
    if hessian is Hessian.GAUSS_NEWTON:
        H = ca.hessian(J, w)[0]
        sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam_g", G.numel())
        # IPOPT takes the upper triangle, sqpmethod the full symmetric matrix
        out = ca.triu(sigma * H) if solver is Solver.IPOPT else sigma * H
        gauss_newton = ca.Function(
            "nmpc_gauss_newton",
            [w, par, sigma, lam],
            [out],
            ["x", "p", "lam_f", "lam_g"],
            ["hess_gamma_x_x"],
        )
    if solver is Solver.IPOPT:
        opts: dict[str, Any] = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": max_iter,
            "ipopt.tol": tol,
            "error_on_fail": False,
            "show_eval_warnings": False,
        }
        if gauss_newton is not None:
            opts["hess_lag"] = gauss_newton
            opts["ipopt.hessian_constant"] = "yes"
        return opts
    opts = {
        "max_iter": max_iter,
        "max_iter_ls": 0,
        "qpsol": "qrqp",
        "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False},
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "print_time": False,
        "tol_pr": tol,
        "tol_du": tol,
        "error_on_fail": False,
        "show_eval_warnings": False,
    }
    if gauss_newton is not None:
        opts["hess_lag"] = gauss_newton
    else:
        opts["convexify_strategy"] = "regularize"
    return opts


_EXPLAINED = {
    "Non_Regular_Sensitivities": (
        "the model's derivatives are not finite at the linearisation point (an input "
        "through sqrt(u) at u = 0, a division by a state at 0), so the QP has NaN data"
    )
}


def _explained(text: str) -> str:
    """The solver's return status, with the cause where CasADi's name hides it."""
    why = _EXPLAINED.get(text)
    return text if why is None else f"{text}: {why}"


_INFEASIBLE = ("Infeasible", "infeasible")
_LIMIT = ("Maximum_Iterations_Exceeded", "Maximum_CpuTime_Exceeded", "Maximum_WallTime_Exceeded")
_STEPPED = (*_LIMIT, "Non_Regular_Sensitivities")
"""Return statuses after which a real-time iteration that took its step (iter_count >= 1,
a finite plan within the limits) has its answer: the QP step came from finite data at
the warm start. "Non_Regular_Sensitivities" after a step says only that the model's
derivatives are not finite at the *new* point (a heater's sqrt(u + d) with u + d < 0,
where the step took an input to cool), which is the next sample's warm start, not
this sample's answer; the step was discarded and the plan held, and on a sqrt heater
with a negative input-disturbance estimate every sample that asked to cool failed."""


def _status(
    solver: Solver, stats: dict[str, Any], finite: bool, iterations: int, within_limits: bool
) -> SolverStatus:
    """Map CasADi's solver statistics to a :class:`SolverStatus`.

    ``sqpmethod`` does not report a failed QP (an infeasible one ends the iteration
    like any other), so a real-time iteration counts as solved when it took a step
    and the plan keeps the input limits, which are linear and so kept exactly by every
    solved QP.
    """
    if not finite:
        return SolverStatus.FAILED
    text = str(stats.get("return_status", ""))
    if solver is Solver.SQP_RTI:
        if not within_limits:
            return SolverStatus.INFEASIBLE
        if stats.get("success", False) or (iterations >= 1 and text in _STEPPED):
            return SolverStatus.OK
        return SolverStatus.ITERATION_LIMIT if text in _LIMIT else SolverStatus.FAILED
    if stats.get("success", False):
        return SolverStatus.OK
    if any(s in text for s in _INFEASIBLE):
        return SolverStatus.INFEASIBLE
    if text in _LIMIT:
        return SolverStatus.ITERATION_LIMIT
    return SolverStatus.FAILED
