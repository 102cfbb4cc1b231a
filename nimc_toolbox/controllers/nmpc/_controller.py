"""Nonlinear model predictive control on the same model and target as NIMC (issue #19).

:class:`NMPC` tracks the same desired response y_d = F(r) as every other controller of
the package (the reference filter discretised at the run's dt, exactly like
:class:`~nimc_toolbox.controllers.NIMC` and the PID baselines), with the model plant's
own zero-order-hold discretisation as the prediction model. Per sample k (the
controller sees r_k and y_{k-1}; u_k is held over (t_{k-1}, t_k]):

1. **State estimate** at t_{k-1}: the derivatives 0 ... n-1 of the degree-n polynomial
   through y_{k-1}, ..., y_{k-1-n}
   (:func:`~nimc_toolbox.controllers._features.derivative_weights`), the estimate the
   robust NIMC starts from. NIMC then predicts it over the hold interval with its last
   command because its target v_k lives at t_k; here the plan starts at t_{k-1} and its
   first shooting interval *is* that prediction, made with the command u_k that will
   actually act over the hold interval.
2. **Input disturbance estimate** (what makes the controller offset-free under model
   mismatch, like the d feedback of NIMC): the model, started at x̂_{k-2} and driven by
   u_{k-1} + d̂, predicted the highest state level at t_{k-1}; the estimate x̂_{k-1}
   differs by some miss, and d̂ moves by ``disturbance_gain`` (default 1: all of it)
   times the input change that explains the miss through the model's sensitivity. The
   plan then drives the model with U_j + d̂. Without it (``disturbance_gain=0``) the
   controller keeps the model's steady-state error and, on the inverted pendulum of
   Table 4.2, loses the pole (its input has a third of the model's authority).
3. **Target over the horizon**: the filter's future outputs for the reference held at
   r_k (the controller does not know future references), previewed exactly with
   :class:`~nimc_toolbox.controllers.nmpc._design.ReferencePreview`: y_d at every node
   and (v, v', ..., v^(n-1)) at the last node for the terminal term.
4. **Optimal control problem**
   (:class:`~nimc_toolbox.controllers.nmpc._problem.TrackingOCP`, which states the cost):
   multiple shooting on a grid whose first interval is dt and whose other N - 1 are
   h = m dt, each a CasADi RK4 ZOH step of the model (the ``rk`` integrator, 4 steps per
   interval: over dt it is the simulator's ``rk`` stepper itself), input magnitude
   limits as bounds, rate limits as constraints, warm-started from the previous plan
   shifted by dt.
5. **Input**: the first move of the plan, passed through the same
   :class:`~nimc_toolbox.controllers._limits.InputLimits` as the other controllers (a
   safety net: the optimiser already respects them). A failed solve (non-convergence,
   infeasibility, NaN, an exception) never raises: the controller applies the first
   move of the shifted previous plan (the last input while it has none), records a
   :class:`SolverFailure` and reports ``solver_ok = False``.

**Fairness rule**: horizon, grid and weights follow from the filter and the model by
the rule of :mod:`~nimc_toolbox.controllers.nmpc._design` (the defaults), never per
scenario: N = 20, h the smallest multiple of dt for which the horizon covers the
filter's 2 % settling time (m = 9, horizon 1.72 s, for the dissertation's filter at
dt = 0.01 s), weights scaled by the operating range and the input range.

**Implementation choice** (``benchmarks/bench_nmpc.py``, inverted pendulum, N = 20,
h = 0.09 s, 2 shared cores; docs/nmpc.md has the details): do-mpc 5.1.2 fits the
plants (a discrete do-mpc model whose right-hand side is the RK4 step of
``Plant.ode_function``) and builds the NLP in 0.54 s, but takes 10.3 ms per sample
against 1.9 ms (IPOPT) and 0.59 ms (real-time iteration) for the solver call here
(the first ``reset`` builds in 0.6-0.8 s); it also has no first interval shorter than
the others, no hard rate constraints (a move penalty only), warm-starts from the
unshifted previous solution, logs every step and has no real-time iteration. So the NLP
is written with ``casadi.nlpsol`` directly: IPOPT (default) or ``sqpmethod`` + ``qrqp``
limited to one iteration (``solver="sqp-rti"``), both with the constant Gauss-Newton
Hessian of the least-squares cost (the exact Hessian gives the same runs 1.5-1.7 times
slower).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..._validation import check_positive
from ...estimation import StateEstimator
from ...exceptions import InvalidParameterError
from ...filters import DiscreteFilter, FilterSpec, transfer_functions
from ...plants import Plant, StateSpacePlant, make_stepper
from .._concurrency import exclusive
from .._features import derivative_weights
from .._limits import InputLimits, ULimit, input_limits
from .._shaping import desired_response
from ._design import (
    NMPCSettings,
    NMPCWeights,
    ReferencePreview,
    prediction_multiple,
)
from ._flat import FlatInputGuard, guarded_disturbance, guarded_solve
from ._problem import OCPSolution, Solver, SolverStatus, TrackingOCP
from ._shared import shared_ocp, shared_preview, shared_settling_time

__all__ = [
    "NMPC",
    "SATURATION_TOLERANCE",
    "NMPCSettings",
    "NMPCWeights",
    "SolverFailure",
    "SolverStatus",
    "solver_statistics",
]


SATURATION_TOLERANCE = 1e-6
"""An input within this (times 1 + |bound|) of a bound counts as sitting on it."""


@dataclass(frozen=True)
class SolverFailure:
    """One failed solve.

    Attributes
    ----------
    k : int
        Sample (1-based, as the runner counts).
    t : float
        Time of the sample, k dt (s).
    status : SolverStatus
    message : str
        The solver's return status or the exception's last line.
    fallback : str
        "shifted plan" or "last input": what was applied instead.
    """

    k: int
    t: float
    status: SolverStatus
    message: str
    fallback: str


class NMPC:
    """Nonlinear MPC tracking y_d = F(r) with the model's ZOH discretisation (module docstring).

    Parameters
    ----------
    filter : FilterSpec
        The reference filter F (a ``control.TransferFunction`` for every channel, one
        per output, or a :class:`~nimc_toolbox.filters.DiscreteFilter`), discretised at
        the run's dt like NIMC's.
    model : Plant
        The prediction model (designed-for plant; the simulated one may differ).
    horizon : int, optional
        N; overrides ``settings.horizon``.
    u_limit : float, sequence, or sequence of (low, high) pairs, optional
        Input magnitude limits (:func:`~nimc_toolbox.controllers._limits.input_limits`),
        intersected with ``model.input_range``; bounds of the optimisation.
    du_limit : float or sequence of float, optional
        Largest rate of change of each input (units per second); constraints.
    weights : NMPCWeights, optional
        Default :meth:`NMPCWeights.rule`.
    solver : {"ipopt", "sqp-rti"}, optional
        Overrides ``settings.solver``.
    settings : NMPCSettings, optional
    estimator : StateEstimator, optional
        Where the state estimate x̂_{k-1} comes from (step 1); None: the polynomial
        through the newest n + 1 measured outputs (as
        :class:`~nimc_toolbox.estimation.FiniteDifference`).

    Attributes
    ----------
    limits : InputLimits
        The limits in force (``u_limit`` within ``model.input_range``, ``du_limit``).
    failures : list of SolverFailure
        The failed solves of the current run.
    build_time : float
        Seconds the last ``reset`` spent building the problem and the preview (about
        0 when the cached ones of the same dt were reused).
    settling_time : float or None
        The filter's 2 % settling time (s), measured at the first ``reset``.
    multiple : int or None
        m of the last ``reset`` (the prediction interval is m dt).
    """

    def __init__(
        self,
        filter: FilterSpec,
        model: Plant,
        *,
        horizon: int | None = None,
        u_limit: ULimit = None,
        du_limit: float | Sequence[float] | None = None,
        weights: NMPCWeights | None = None,
        solver: Solver | str | None = None,
        settings: NMPCSettings | None = None,
        estimator: StateEstimator | None = None,
    ) -> None:
        if not isinstance(model, Plant):
            raise InvalidParameterError(f"model must be a Plant, got {type(model).__name__}")
        settings = NMPCSettings() if settings is None else settings
        if not isinstance(settings, NMPCSettings):
            raise InvalidParameterError(
                f"settings must be NMPCSettings, got {type(settings).__name__}"
            )
        if horizon is not None:
            settings = replace(settings, horizon=horizon)
        if solver is not None:
            settings = replace(settings, solver=solver)
        self.settings = settings
        self.model = model
        self.q, self.n = model.n_outputs, model.order
        self._filter_spec = filter
        if isinstance(filter, DiscreteFilter):
            _check_filter(filter.n_channels, filter.order, self.q, self.n)
        else:
            for tf in transfer_functions(filter, self.q):
                _check_filter(1, len(np.atleast_1d(np.squeeze(tf.den[0][0]))) - 1, 1, self.n)
        if weights is None:
            weights = NMPCWeights.rule(model, filter)
        elif not isinstance(weights, NMPCWeights):
            raise InvalidParameterError(
                f"weights must be NMPCWeights, got {type(weights).__name__}"
            )
        self.weights = weights.check(self.q, self.n)
        given = input_limits(u_limit, self.q, du_limit)
        accepted = np.array(model.input_range, dtype=float)
        self.limits = InputLimits(
            np.maximum(given.low, accepted[:, 0]),
            np.minimum(given.high, accepted[:, 1]),
            given.rate,
        )
        self.discrete_filter: DiscreteFilter | None = None
        self.ocp: TrackingOCP | None = None
        self.multiple: int | None = None
        self.settling_time: float | None = None
        self.failures: list[SolverFailure] = []
        self.build_time = 0.0
        self.last_solution: OCPSolution | None = None
        self._cache: dict[tuple[float, int], tuple[TrackingOCP, ReferencePreview]] = {}
        self._last: dict[str, Any] = {}
        if estimator is not None:
            if not isinstance(estimator, StateEstimator):
                raise InvalidParameterError(
                    "estimator must implement StateEstimator (order, reset(dt, y0), "
                    f"update(y, u)), got {type(estimator).__name__}"
                )
            if estimator.order != self.n:
                raise InvalidParameterError(
                    f"estimator has order {estimator.order}; the model has order {self.n}"
                )
        self.estimator = estimator

    # ------------------------------------------------------------------ run
    @exclusive
    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Start a run: discretise the filter at ``dt``, build (or reuse) the problem."""
        self.dt = dt = check_positive(dt, "dt")
        y0 = np.asarray(y0, dtype=float).reshape(self.q)
        spec = self._filter_spec
        if isinstance(spec, DiscreteFilter):
            if not np.isclose(spec.dt, dt, rtol=1e-12):
                raise InvalidParameterError(
                    f"the DiscreteFilter was built for dt = {spec.dt}, the run uses dt = {dt}"
                )
            self.discrete_filter = spec
        else:
            tfs = transfer_functions(spec, self.q)
            self.discrete_filter = DiscreteFilter(tfs, dt, method=self.settings.discretization)
        self.discrete_filter.reset(y0)
        s = self.settings
        t0 = time.perf_counter()
        if self.settling_time is None:  # of the continuous filter: once, whatever the dt
            self.settling_time = shared_settling_time(self.discrete_filter)
        m = s.multiple
        if m is None:
            m = prediction_multiple(self.settling_time, dt, s.horizon)
        self.multiple = m
        key = (dt, m)
        N = s.horizon
        if key not in self._cache:  # shared by every NMPC of the same structure (_shared)
            w = self.weights
            ocp = shared_ocp(
                self.model,
                dt,
                m,
                N,
                w.output,
                w.move,
                w.terminal,
                self.limits,
                s.solver,
                s.hessian,
                s.iterations,
                s.tol,
                dict(s.solver_options),
            )
            offsets = np.array([0] + [j * m for j in range(1, N)])  # nodes 1 ... N
            self._cache = {key: (ocp, shared_preview(self.discrete_filter, offsets))}
        self.ocp, self._preview = self._cache[key]
        self.build_time = time.perf_counter() - t0
        # the shift of the plan by one sample: node times tau -> tau + dt
        tau = self.ocp.node_times
        later = tau + dt
        self._shift_x = np.array([np.interp(later, tau, col) for col in np.eye(N + 1)]).T
        self._shift_u = np.clip(np.searchsorted(tau[:-1], later[:-1], side="right") - 1, 0, N - 1)
        self._est = derivative_weights(self.n) * (dt ** -np.arange(self.n))[:, None]
        self._model_stepper = None
        if isinstance(self.model, StateSpacePlant):  # the state comes from the model itself
            self._model_stepper = make_stepper(self.model, dt, "rk")
            self._model_stepper.reset(self.model.rest_state(y0))
        self._flat = FlatInputGuard(self.model, dt, self.limits)
        self._past = np.tile(y0, (self.n + 1, 1))  # y_{k-1}, ..., y_{k-1-n}, newest first
        if self.estimator is not None:
            self.estimator.reset(dt, y0.copy())
        self._u_prev = np.zeros(self.q)
        self._d = np.zeros(self.q)
        self._x_prev: np.ndarray | None = None
        self._gain = self.settings.disturbance_gain
        self._plan: tuple[np.ndarray, np.ndarray] | None = None
        self._k = 0
        self.failures = []
        self.last_solution = None
        self._last = {}

    @exclusive
    def step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        """u_k from r_k and the last measured outputs y_{k-1}; never raises on a solver failure."""
        start = time.perf_counter()
        q, n = self.q, self.n
        r = np.asarray(r, dtype=float).reshape(q)
        y = np.asarray(y, dtype=float).reshape(q)
        past = self._past
        past[1:] = past[:-1]
        past[0] = y
        self._k += 1
        V = self.discrete_filter.step_unchecked(r)
        if self.estimator is None:
            x_hat = (self._est @ past).reshape(-1)  # level by level, the model's state layout
        else:
            X = np.asarray(self.estimator.update(y, self._u_prev), dtype=float)
            x_hat = X[:n].reshape(-1)
        ahead = self._preview(V, r, r)  # (N, q, n + 1): y_d at nodes 1 ... N
        y_ref = ahead[:, :, 0]
        x_ref = ahead[-1, :, :n].T.reshape(-1)
        if self._model_stepper is not None:
            # a state-space model: plan from its simulated state (h(x), x), the mismatch
            # y - h(x) taken as a constant output disturbance (the IMC feedback)
            x_hat = self._model_stepper.internal_state
            self._d = y - x_hat[:q]
            y_ref = y_ref - self._d
            x_ref = x_ref.copy()
            x_ref[:q] -= self._d
        if self._model_stepper is None and self._x_prev is not None and self._gain > 0.0:
            # the hold interval just past: what the model predicted for it against the estimate
            top, G = self.ocp.hold(self._x_prev, self._u_prev + self._d)
            miss = x_hat[-q:] - top
            # no update where the model's input gain is not finite (sqrt(u) at u = 0):
            # lstsq raised LinAlgError there and stopped the run
            if np.isfinite(G).all() and np.isfinite(miss).all():
                step = self._gain * _least_squares(G, miss)
                self._d = guarded_disturbance(
                    self.ocp, self._x_prev, self._u_prev, self._d, step, G
                )
        self._x_prev = x_hat
        guess = self._shifted(x_hat)
        dist = None if self._model_stepper is not None else self._d
        if self.settings.solver is Solver.SQP_RTI:  # one QP: linearise off a flat bound
            args = (x_hat, y_ref, x_ref, self._u_prev, guess, dist)
            sol, guess, stepped_off = guarded_solve(self.ocp, self._flat, *args)
        else:
            stepped_off = 0
            sol = self.ocp.solve(x_hat, y_ref, x_ref, self._u_prev, guess, dist)
        self.last_solution = sol
        if sol.ok:
            self._plan = (sol.x, sol.u)
            u_cmd = sol.u[0].copy()
        else:
            fallback = "shifted plan" if self._plan is not None else "last input"
            self.failures.append(
                SolverFailure(self._k, self._k * self.dt, sol.status, sol.message, fallback)
            )
            self._plan = guess if self._plan is not None else None
            u_cmd = guess[1][0].copy()
        lim = self.limits
        step = lim.rate * self.dt
        lo = np.maximum(lim.low, self._u_prev - step)
        hi = np.minimum(lim.high, self._u_prev + step)
        violation = float(np.maximum(np.maximum(lo - u_cmd, u_cmd - hi), 0.0).max())
        u = np.minimum(np.maximum(u_cmd, lo), hi)  # lim.apply's, from the bounds above
        if self._model_stepper is not None:
            self._model_stepper.step(u)
        tol = SATURATION_TOLERANCE * (1.0 + np.abs(u))
        saturated = (np.isfinite(lo) & (u <= lo + tol)) | (np.isfinite(hi) & (u >= hi - tol))
        self._u_prev = u
        plan_x = sol.x if sol.ok else guess[0]
        self._last = {
            "v": V[:, 0].copy(),
            "V": V.copy(),
            "x_hat": x_hat,
            "disturbance": self._d.copy(),
            "y_pred": plan_x[1, :q].copy(),
            "u": u,
            "u_command": u_cmd,
            "saturated": saturated,
            "solver_ok": sol.ok,
            "solver_status": int(sol.status),
            "fallback": not sol.ok,
            "flat_step_off": stepped_off,
            "iterations": sol.iterations,
            "solve_time": sol.solve_time,
            "step_time": time.perf_counter() - start,
            "violation": violation,
            "plan_violation": sol.violation,
            "defect": sol.defect,
            "cost": sol.cost,
        }
        return u

    def _shifted(self, x_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The previous plan moved on by one sample (a cold start at the first sample)."""
        N = self.settings.horizon
        if self._plan is None:
            return np.tile(x_hat, (N + 1, 1)), np.tile(self._u_prev, (N, 1))
        x, u = self._plan
        return self._shift_x @ x, u[self._shift_u]

    def solve(
        self,
        x0: np.ndarray,
        y_ref: np.ndarray,
        x_ref: np.ndarray | None = None,
        u_prev: np.ndarray | None = None,
    ) -> OCPSolution:
        """Solve the problem once from a given state, cold-started (after a ``reset``).

        For analysis and tests: the run's filter, plan and estimate are not touched.

        Parameters
        ----------
        x0 : numpy.ndarray of shape (n_states,)
            The state at the start of the plan ((y, ..., y^(n-1)), or a state-space
            model's own state).
        y_ref : numpy.ndarray of shape (N, q)
            Targets at nodes 1 ... N.
        x_ref : numpy.ndarray of shape (q * n,), optional
            Terminal target (y, ..., y^(n-1)) at the last node, n the model's order;
            default ``y_ref[-1]`` at rest.
        u_prev : numpy.ndarray of shape (q,), optional
            The input before the plan (for the first move's penalty); default zeros.

        Returns
        -------
        OCPSolution
        """
        if self.ocp is None:
            raise InvalidParameterError("solve needs a reset(dt, y0) first")
        N, q, nx = self.settings.horizon, self.q, self.model.n_states
        x0 = np.asarray(x0, dtype=float).reshape(nx)
        if isinstance(self.model, StateSpacePlant):  # the planner's state is (h(x), x)
            x0 = np.concatenate([self.model.output(x0), x0])
        nt = q * self.n
        y_ref = np.asarray(y_ref, dtype=float).reshape(N, q)
        if x_ref is None:
            x_ref = np.concatenate([y_ref[-1], np.zeros(nt - q)])
        x_ref = np.asarray(x_ref, dtype=float).reshape(nt)
        u_prev = np.zeros(q) if u_prev is None else np.asarray(u_prev, dtype=float).reshape(q)
        guess = (np.tile(x0, (N + 1, 1)), np.tile(u_prev, (N, 1)))
        return self.ocp.solve(x0, y_ref, x_ref, u_prev, guess)

    def signals(self) -> Mapping[str, Any]:
        """Signals of the last step.

        ``v`` (q,: y_d,k), ``V`` (q, n + 1), ``x_hat`` (q n,: the state estimate at
        t_{k-1}), ``y_pred`` (q,: the plan's y at t_k), ``u`` (q,: applied),
        ``u_command`` (q,: the plan's first move, or the fallback), ``saturated`` (q,:
        the applied input sits on a magnitude or rate bound), ``solver_ok``,
        ``solver_status`` (a :class:`SolverStatus` code), ``fallback``, ``iterations``,
        ``solve_time`` (s, the solver call), ``step_time`` (s, the whole step),
        ``violation`` (how far ``u_command`` broke the input limits before the final
        clip), ``plan_violation`` (how far the returned plan breaks the input limits),
        ``defect`` (its largest dynamics or initial-state constraint violation),
        ``disturbance`` (q,: the input disturbance estimate), ``flat_step_off`` (how
        many inputs of the warm start were moved off a bound where the model is flat
        in them, :mod:`~nimc_toolbox.controllers.nmpc._flat`; SQP-RTI only) and
        ``cost``. For a
        :class:`~nimc_toolbox.plants.StateSpacePlant` model the NMPC simulates the model
        beside the plant and plans from its state: ``x_hat`` is then (h(x_m), x_m) and
        ``disturbance`` the output offset y - h(x_m) taken off the targets.
        """
        return self._last

    def desired_output(self, r: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """y_d = F(r) from rest at ``y0`` (shape (N + 1, q)), with a fresh filter copy."""
        if self.discrete_filter is None:
            raise InvalidParameterError("desired_output needs a reset(dt, y0) first")
        return desired_response(self.discrete_filter, r, y0)

    @property
    def prediction_interval(self) -> float | None:
        """h = m dt of the last reset (s), None before one."""
        return None if self.multiple is None else self.multiple * self.dt

    def __repr__(self) -> str:
        s = self.settings
        return (
            f"NMPC({self.model.name}, {self.model.values}, horizon={s.horizon}, "
            f"solver={s.solver.value!r})"
        )


def solver_statistics(signals: Mapping[str, Any]) -> dict[str, float]:
    """Per-run solver figures from an NMPC run's recorded signals (``SimResult.signals``).

    Returns
    -------
    dict
        ``samples``, ``failures`` (samples with ``solver_ok`` False), ``solve_time_median``,
        ``solve_time_max``, ``solve_time_mean``, ``step_time_median`` (s),
        ``iterations_median``, ``iterations_max``, ``violation_max`` (input limits, before
        the final clip), ``plan_violation_max``; NaN where a signal is missing.
    """

    def get(name: str) -> np.ndarray:
        value = signals.get(name)
        return np.asarray([] if value is None else value, dtype=float).reshape(-1)

    ok, times, steps = get("solver_ok"), get("solve_time"), get("step_time")
    iters, viol, plan = get("iterations"), get("violation"), get("plan_violation")

    def stat(f: Any, a: np.ndarray) -> float:
        return float(f(a)) if a.size else math.nan

    return {
        "samples": float(ok.size),
        "failures": float(np.sum(ok == 0)) if ok.size else math.nan,
        "solve_time_median": stat(np.median, times),
        "solve_time_max": stat(np.max, times),
        "solve_time_mean": stat(np.mean, times),
        "step_time_median": stat(np.median, steps),
        "iterations_median": stat(np.median, iters),
        "iterations_max": stat(np.max, iters),
        "violation_max": stat(np.max, viol),
        "plan_violation_max": stat(np.max, plan[np.isfinite(plan)]),
    }


def _least_squares(G: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``numpy.linalg.lstsq(G, b, rcond=None)[0]`` for the disturbance update, (q,).

    One output: ``b * (1 / g)``, the operation LAPACK's ``dgelsd`` performs on a 1 x 1
    system (``dlascl`` by 1 / g), bit for bit the same (checked on 200,000 random pairs
    over 400 decades) at 1 µs in place of 20-50 µs a sample; outside the range where
    ``dgelsd`` scales nothing, or for q > 1, ``lstsq`` itself.
    """
    if G.shape == (1, 1):
        g, r = abs(float(G[0, 0])), abs(float(b[0]))
        if 1e-250 < g < 1e250 and (r == 0.0 or 1e-250 < r < 1e250):
            return b * (1.0 / G[0, 0])
    return np.linalg.lstsq(G, b, rcond=None)[0]


def _check_filter(channels: int, order: int, q: int, n: int) -> None:
    if channels != q:
        raise InvalidParameterError(f"filter has {channels} channels for {q} plant outputs")
    if order != n:
        raise InvalidParameterError(
            f"filter order {order} differs from the model order {n}; the terminal target "
            "needs the filter's derivatives up to n - 1, and §3.7 asks for equal orders"
        )
