"""The fairness rule of :class:`~nimc_toolbox.controllers.NMPC`: grid, weights, preview, settings.

Chosen once from the reference filter and the model, never per scenario:

* :func:`prediction_multiple` - the prediction grid. Its first interval is the run's
  hold interval dt, the other ``N - 1`` are ``h = m dt`` long, with the smallest
  integer m for which the horizon dt + (N - 1) h covers the filter's 2 % settling time.
* :meth:`NMPCWeights.rule` - the cost's weights, scaled by the operating range and the
  input range: Q = 1 / s_y², R = ``MOVE_WEIGHT`` / s_u², P = ``TERMINAL_WEIGHT`` /
  (s_y ω^i)² on derivative level i, with s_y the operating range's width, ω the
  filter's natural frequency b0^(1/n) and s_u the input range's width or, where it is
  infinite, the larger of the spread of the equilibrium inputs over the operating range
  and the input change that gives the filter's initial n-th derivative on a step across
  the operating range (:func:`input_scale`).
* :class:`ReferencePreview` - the filter's future outputs for a reference held at r_k.
  The discretised filter is linear and time-invariant, and its state after sample k is
  a linear function of its outputs (v, ..., v^(n-1))_k and its input e_k (for all three
  discretisations of :class:`~nimc_toolbox.filters.DiscreteFilter`), so its output
  i samples ahead under a held input r is ``V_{k+i} = A_i [v_k, ..., v^(n-1)_k, e_k, r]``.
  The matrices are identified once per run by least squares on fresh copies of the
  filter fed random inputs (exact to rounding, checked), so the preview costs one
  small product per sample instead of stepping a copy of the filter through the horizon.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import casadi as ca
import numpy as np

from ..._validation import check_choice, check_finite_scalar, check_int, check_positive
from ...exceptions import InvalidParameterError, NoEquilibriumError, NumericalError
from ...filters import DiscreteFilter, Discretization, FilterSpec, settling_time, transfer_functions
from ...plants import Plant, StateSpacePlant
from ._problem import Hessian, Solver

__all__ = [
    "DEFAULT_HORIZON",
    "MOVE_WEIGHT",
    "TERMINAL_WEIGHT",
    "NMPCSettings",
    "NMPCWeights",
    "ReferencePreview",
    "filter_settling_time",
    "input_scale",
    "prediction_multiple",
]

DEFAULT_HORIZON = 20
"""N, the number of prediction intervals of the fairness rule."""

MOVE_WEIGHT = 0.01
"""R s_u² of the fairness rule: a move across the whole input range costs as much as an
output error of 10 % of the operating range held for one prediction interval."""

TERMINAL_WEIGHT = 10.0
"""P (s_y ω^i)² of the fairness rule: the terminal state error counts like ten nodes."""


def prediction_multiple(filter_settling: float, dt: float, horizon: int) -> int:
    """The rule for the prediction interval h = m dt.

    Parameters
    ----------
    filter_settling : float
        The filter's 2 % settling time (s).
    dt : float
        The run's sampling period (s).
    horizon : int
        N, the number of prediction intervals (the first one is dt long).

    Returns
    -------
    int
        The smallest m >= 1 with dt + (N - 1) m dt >= ``filter_settling`` (1 if N = 1).
    """
    if horizon <= 1:
        return 1
    return max(1, math.ceil((filter_settling - dt) / ((horizon - 1) * dt) - 1e-9))


def filter_settling_time(filt: DiscreteFilter) -> float:
    """The slowest channel's 2 % settling time of a discretised filter's continuous design."""
    return max(settling_time(tf) for tf in filt.continuous)


@dataclass(frozen=True, eq=False)
class NMPCWeights:
    """Diagonal weights of the tracking cost (:class:`~.nmpc_problem.TrackingOCP` states it).

    Attributes
    ----------
    output : numpy.ndarray of shape (q,)
        Q, on (y - y_d)² at every node (>= 0, not all zero).
    move : numpy.ndarray of shape (q,)
        R, on Δu² of every move (> 0).
    terminal : numpy.ndarray of shape (q * n,)
        P, on the terminal state error (X_N - x_d)², level by level (>= 0).
    """

    output: np.ndarray
    move: np.ndarray
    terminal: np.ndarray

    def __post_init__(self) -> None:
        for name in ("output", "move", "terminal"):
            arr = np.atleast_1d(np.asarray(getattr(self, name), dtype=float)).copy()
            if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise InvalidParameterError(
                    f"weights.{name} must be a vector of finite numbers >= 0, got {arr.tolist()}"
                )
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not np.any(self.output > 0):
            raise InvalidParameterError("weights.output must weigh at least one output")
        if not np.all(self.move > 0):
            raise InvalidParameterError(f"weights.move must be > 0, got {self.move.tolist()}")

    def check(self, q: int, n: int) -> NMPCWeights:
        """This set, with each vector of length 1 broadcast, checked against q and n."""
        sizes = {"output": q, "move": q, "terminal": q * n}
        out = {}
        for name, size in sizes.items():
            arr = getattr(self, name)
            if arr.size == 1:
                arr = np.full(size, arr[0])
            if arr.size != size:
                raise InvalidParameterError(
                    f"weights.{name} has {arr.size} values, the model needs {size}"
                )
            out[name] = arr
        return NMPCWeights(**out)

    @classmethod
    def rule(
        cls,
        model: Plant,
        filter: FilterSpec,
        *,
        move: float = MOVE_WEIGHT,
        terminal: float = TERMINAL_WEIGHT,
    ) -> NMPCWeights:
        """The fairness rule's weights (module docstring) for ``model`` and ``filter``."""
        q, n = model.n_outputs, model.order
        tfs = filter.continuous if isinstance(filter, DiscreteFilter) else None
        tfs = tfs if tfs is not None else transfer_functions(filter, q)
        lo, hi = np.array(model.operating_range, dtype=float).T
        s_y = hi - lo
        b0 = np.array([_filter_gain(tf) for tf in tfs])
        omega = b0 ** (1.0 / n)
        s_u = input_scale(model, b0)
        levels = np.array([(s_y * omega**i) ** -2 for i in range(n)]).reshape(-1)
        return cls(output=s_y**-2, move=move * s_u**-2, terminal=terminal * levels)


def _filter_gain(tf: Any) -> float:
    """b0 of an all-pole filter b0 / (s^n + ... + b0): its initial n-th derivative on a step."""
    num = np.trim_zeros(np.atleast_1d(np.squeeze(np.asarray(tf.num[0][0], dtype=float))), "f")
    den = np.atleast_1d(np.squeeze(np.asarray(tf.den[0][0], dtype=float)))
    return abs(float(num[-1] / den[0]))


def input_scale(model: Plant, b0: np.ndarray) -> np.ndarray:
    """s_u of the fairness rule, shape (q,) (see the module docstring).

    Parameters
    ----------
    model : Plant
    b0 : numpy.ndarray of shape (q,)
        Each filter channel's initial n-th derivative on a unit step.

    Returns
    -------
    numpy.ndarray of shape (q,)
        The width of ``model.input_range`` where finite, else max(dynamic, static);
        1 where both are 0.
    """
    q, n = model.n_outputs, model.order
    lo, hi = np.array(model.operating_range, dtype=float).T
    bounds = np.array(model.input_range, dtype=float)
    width = bounds[:, 1] - bounds[:, 0]
    mid = 0.5 * (lo + hi)
    u_mid = _equilibrium_input(model, mid)
    x = ca.SX.sym("x", model.n_states)
    u = ca.SX.sym("u", q)
    if isinstance(model, StateSpacePlant):  # d y^(r) / du at the middle equilibrium
        jac = ca.Function(
            "authority", [x, u], [model.decoupling_function(x, u, model.parameter_vector)]
        )
        x_mid = model.rest_state(mid) if u_mid is not None else np.zeros(model.n_states)
    else:
        top = model.ode_function(x, u, ca.DM(model.parameter_vector))[(n - 1) * q :]
        jac = ca.Function("authority", [x, u], [ca.jacobian(top, u)])
        x_mid = np.concatenate([mid, np.zeros(model.n_states - q)])
    B = np.asarray(jac(x_mid, np.zeros(q) if u_mid is None else u_mid))
    try:
        dynamic = np.abs(np.linalg.inv(B)) @ ((hi - lo) * b0)
    except np.linalg.LinAlgError:
        dynamic = np.zeros(q)
    u_lo, u_hi = _equilibrium_input(model, lo), _equilibrium_input(model, hi)
    static = np.zeros(q) if u_lo is None or u_hi is None else np.abs(u_hi - u_lo)
    scale = np.where(np.isfinite(width), width, np.maximum(dynamic, static))
    return np.where(scale > 0, scale, 1.0)


def _equilibrium_input(model: Plant, y: np.ndarray) -> np.ndarray | None:
    try:
        return np.array(model.equilibrium(y).u)
    except NoEquilibriumError:
        return None


@dataclass(frozen=True, eq=False)
class ReferencePreview:
    """The filter's outputs at given sample offsets for a reference held from now on.

    Attributes
    ----------
    offsets : numpy.ndarray of int, shape (L,)
        Sample offsets i >= 0 (0: the current output V_k itself).
    maps : numpy.ndarray of shape (q, L, n + 1, n + 2)
        Per channel and offset, the map from (v, ..., v^(n-1), e_k, r) to
        (v, ..., v^(n)) at sample k + i.
    """

    offsets: np.ndarray
    maps: np.ndarray

    @classmethod
    def identify(cls, filt: DiscreteFilter, offsets: np.ndarray, seed: int = 0) -> ReferencePreview:
        """Identify the maps on fresh copies of ``filt`` (not disturbed).

        Raises
        ------
        NumericalError
            If the least-squares fit is not exact to 1e-9 (relative).
        """
        offsets = np.asarray(offsets, dtype=int)
        n, q = filt.order, filt.n_channels
        lead = max(int(offsets.max()), 1)
        rng = np.random.default_rng(seed)
        runs, warm = 4 * (n + 2), max(4 * n, 16)
        maps = np.zeros((q, offsets.size, n + 1, n + 2))
        for j, tf in enumerate(filt.continuous):
            fresh = DiscreteFilter(tf, filt.dt, method=filt.method)
            Z = np.empty((runs, n + 2))
            T = np.empty((runs, offsets.size, n + 1))
            for s in range(runs):
                fresh.reset()
                e = rng.standard_normal(warm).cumsum()  # a wandering input excites every level
                now = fresh.run(e, from_rest=False)[-1, 0]
                r = rng.standard_normal()
                ahead = fresh.run(np.full(lead, r), from_rest=False)[:, 0]
                Z[s] = np.concatenate([now[:n], [e[-1], r]])
                for i, off in enumerate(offsets):
                    T[s, i] = now if off == 0 else ahead[off - 1]
            scale = np.abs(Z).max(axis=0)
            scale[scale == 0] = 1.0
            coef, *_ = np.linalg.lstsq(Z / scale, T.reshape(runs, -1), rcond=None)
            coef = coef / scale[:, None]
            fit = Z @ coef
            err = np.abs(fit - T.reshape(runs, -1)).max()
            if not err <= 1e-9 * max(1.0, np.abs(T).max()):
                raise NumericalError(
                    f"the reference preview of filter channel {j} is not linear in its "
                    f"outputs and input (fit error {err:.3g}); is dt far too coarse?"
                )
            maps[j] = coef.T.reshape(offsets.size, n + 1, n + 2)
        return cls(offsets, maps)

    def __call__(self, V: np.ndarray, e: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The previewed outputs.

        Parameters
        ----------
        V : numpy.ndarray of shape (q, n + 1)
            The filter's outputs at sample k.
        e, r : numpy.ndarray of shape (q,)
            The filter input of sample k and the held future input.

        Returns
        -------
        numpy.ndarray of shape (L, q, n + 1)
        """
        n = V.shape[1] - 1
        z = np.concatenate([V[:, :n], e[:, None], r[:, None]], axis=1)  # (q, n + 2)
        return np.einsum("jlab,jb->lja", self.maps, z)


@dataclass(frozen=True)
class NMPCSettings:
    """How the NMPC's problem is discretised and solved (defaults: the fairness rule).

    Attributes
    ----------
    horizon : int, default ``DEFAULT_HORIZON`` (20)
        N, the number of prediction intervals (the first is dt long, the others h).
    multiple : int, optional
        m, the prediction interval h = m dt; default
        :func:`prediction_multiple` (the horizon covers the filter's 2 % settling time).
    solver : {"ipopt", "sqp-rti"}, default "ipopt"
    hessian : {"gauss-newton", "exact"}, default "gauss-newton"
    max_iter : int, optional
        Iterations per sample; default 100 for IPOPT, 1 for SQP-RTI (the real-time
        iteration; more makes it an SQP solver).
    tol : float, default 1e-8
        IPOPT's ``tol``; SQP's primal and dual tolerances.
    discretization : {"backward_diff", "zoh", "tustin"}, default "backward_diff"
        Of a continuous filter, as in NIMC.
    solver_options : mapping, optional
        Further ``casadi.nlpsol`` options, merged over the defaults (e.g.
        ``{"ipopt.linear_solver": "ma27"}``).
    disturbance_gain : float, default 1.0
        In [0, 1]: the share of the last hold interval's prediction miss that moves the
        input disturbance estimate per sample (0 switches the estimate off). Measured on
        the pendulum of Table 4.2 (4 s, square reference): 0.3 oscillates (MSE 4.2e-3),
        0.5 gives 9.8e-4, 1.0 gives 7.2e-5; docs/nmpc.md.
    """

    horizon: int = DEFAULT_HORIZON
    multiple: int | None = None
    solver: Solver | str = Solver.IPOPT
    hessian: Hessian | str = Hessian.GAUSS_NEWTON
    max_iter: int | None = None
    tol: float = 1e-8
    discretization: Discretization | str = Discretization.BACKWARD_DIFF
    solver_options: Mapping[str, Any] = field(default_factory=dict)
    disturbance_gain: float = 1.0

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "horizon", check_horizon(self.horizon))
        if self.multiple is not None:
            put(self, "multiple", check_int(self.multiple, "multiple", minimum=1))
        put(self, "solver", check_choice(Solver, self.solver, "solver"))
        put(self, "hessian", check_choice(Hessian, self.hessian, "hessian"))
        if self.max_iter is not None:
            put(self, "max_iter", check_int(self.max_iter, "max_iter", minimum=0))
        put(self, "tol", check_positive(self.tol, "tol"))
        put(
            self,
            "discretization",
            check_choice(Discretization, self.discretization, "discretization"),
        )
        if not isinstance(self.solver_options, Mapping):
            raise InvalidParameterError(
                f"solver_options must be a mapping of nlpsol options, got {self.solver_options!r}"
            )
        put(self, "solver_options", MappingProxyType(dict(self.solver_options)))
        gain = check_finite_scalar(self.disturbance_gain, "disturbance_gain")
        if not 0.0 <= gain <= 1.0:
            raise InvalidParameterError(f"disturbance_gain must lie in [0, 1], got {gain!r}")
        put(self, "disturbance_gain", gain)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        """Pickle and deep-copy by the fields (``solver_options`` is a read-only view)."""
        fields = {**self.__dict__, "solver_options": dict(self.solver_options)}
        return (type(self), tuple(fields[f] for f in _SETTINGS_FIELDS))

    @property
    def iterations(self) -> int:
        """The iteration limit in use (``max_iter`` or the solver's default)."""
        if self.max_iter is not None:
            return self.max_iter
        return 100 if self.solver is Solver.IPOPT else 1


_SETTINGS_FIELDS = tuple(NMPCSettings.__dataclass_fields__)


def check_horizon(horizon: Any) -> int:
    """N >= 1 as an int, or raise naming ``horizon``."""
    if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer) or horizon < 1:
        raise InvalidParameterError(f"horizon must be an integer >= 1, got {horizon!r}")
    return int(horizon)
