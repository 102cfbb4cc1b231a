"""The filter at run time: discretised, one channel per plant output, with v, v', ..., v^(n).

Each channel's F_j(s) = b0 / (s^n + a_{n-1} s^{n-1} + ... + a_0) is written in phase
variables x = (v, v', ..., v^(n-1)) (eq 3.29), discretised (backward Euler, eq 3.31,
by default; ``zoh`` and ``tustin`` as options: the matrices of python-control's ``c2d``,
:func:`~nimc_toolbox.filters._discrete_closed.discretise`), and the channels are
stacked into one block-diagonal system. At every sample the block
returns, per channel, the vector (v, v', ..., v^(n)) consistent with the
discretisation:

* ``backward_diff``: v^(i) are backward differences of v (x_k = x_{k-1} + dt x'_k),
  and the discrete state after the update is the phase-variable state at sample k;
* ``zoh``: the state at sample k is the continuous state at t_k exactly (``c2d`` puts
  a one-sample delay between e and v: v_k depends on e_{k-1});
* ``tustin``: x_k = (I - dt/2 A)^-1 (xi_k + dt/2 B e_k), the trapezoidal estimate;

and in every case v^(n)_k = b0 e_k - a . x_k, the filter ODE at the sample.

The whole-signal path (:meth:`DiscreteFilter.run`) and the step path
(:meth:`DiscreteFilter.step`) call the same kernel, :func:`advance`: one matrix
product on [xi; e] that gives the new state and every output.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from enum import Enum
from typing import Any, TypeAlias

import casadi as ca
import control
import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import block_diag

from .._validation import as_real_array, check_bool, check_choice, check_int, check_real
from ..exceptions import InvalidParameterError, ShapeError
from ._discrete_closed import discretise, fastest_pole, poly_roots
from ._numbered import NumberedBlock

__all__ = [
    "MAX_POLE_DT",
    "RUN_MAPACCUM",
    "DiscreteFilter",
    "Discretization",
    "FilterSpec",
    "advance",
    "transfer_functions",
]

MAX_POLE_DT = 0.2
"""Largest |p| dt allowed for the fastest filter pole p.

Above it dt is "too coarse for the filter's bandwidth": at |p| dt = 0.2 backward Euler
already maps that pole to a continuous-time equivalent about 9 % slower
(ln(1/(1 + 0.2)) / 0.2 = -0.91), and the error grows quickly beyond."""


RUN_MAPACCUM = 64
"""Samples per CasADi ``mapaccum`` call of :meth:`DiscreteFilter.run_casadi` (the chunk
is expanded to straight-line code once per filter structure: a short chunk builds
fast, and its calls cost little)."""

_DESIGNS: dict[tuple, dict[str, Any]] = {}
"""Filters already discretised, by (coefficients, dt, method): a loop resets its filter
every run, and python-control's c2d took about 6 ms of a 2,000-sample compiled run."""

_MAX_DESIGNS = 64


class Discretization(str, Enum):
    """Discretisation of the filter (python-control ``c2d`` methods)."""

    BACKWARD_DIFF = "backward_diff"
    """s = (1 - z^-1) / dt, eq 3.31 (the seed's choice)."""
    ZOH = "zoh"
    """Zero-order hold on e (exact at the samples for piecewise-constant e)."""
    TUSTIN = "tustin"
    """Bilinear s = 2/dt (z - 1)/(z + 1)."""


def advance(G: np.ndarray, xi: np.ndarray, e: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The kernel of both paths: one sample of the filter, in place.

    Parameters
    ----------
    G : numpy.ndarray of shape (n_states + n_channels * (n + 1), n_states + n_channels)
        ``[[ad, bd], [C_x, C_e]]``: the discrete update and the read-out of
        (v, v', ..., v^(n)) per channel, including v^(n) = b0 e - a . x.
    xi : numpy.ndarray of shape (n_states,)
        Discrete state, updated in place.
    e : numpy.ndarray of shape (n_channels,)
        Filter input of this sample.
    z : numpy.ndarray of shape (n_states + n_channels,)
        Scratch space.

    Returns
    -------
    numpy.ndarray of shape (n_channels * (n + 1),)
        The outputs, channel by channel.
    """
    ns = xi.shape[0]
    z[:ns] = xi
    z[ns:] = e
    out = G @ z
    xi[:] = out[:ns]
    return out[ns:]


def _as_tf_list(filters: object) -> list[control.TransferFunction]:
    items = list(filters) if isinstance(filters, Sequence) else [filters]
    if not items:
        raise InvalidParameterError("filter needs at least one transfer function")
    out = []
    for j, f in enumerate(items):
        if not isinstance(f, control.TransferFunction):
            raise InvalidParameterError(
                f"filter channel {j} must be a control.TransferFunction, got {type(f).__name__}"
            )
        if f.ninputs != 1 or f.noutputs != 1 or not f.isctime(strict=True):
            raise InvalidParameterError(
                f"filter channel {j} must be a continuous-time SISO transfer function"
            )
        out.append(f)
    return out


def _phase_variables(f: control.TransferFunction, j: int) -> tuple[np.ndarray, np.ndarray]:
    """Monic denominator coefficients a (a_0 ... a_{n-1}) and b0 of an all-pole filter."""
    num = np.atleast_1d(np.squeeze(np.asarray(f.num[0][0], dtype=float)))
    den = np.atleast_1d(np.squeeze(np.asarray(f.den[0][0], dtype=float)))
    num = np.trim_zeros(num, "f")
    if num.size != 1:
        raise InvalidParameterError(
            f"filter channel {j} must have a constant numerator b0/(s^n + ... + b0) (eq 3.28), "
            f"got numerator coefficients {num.tolist()}"
        )
    lead = den[0]
    den, b0 = den / lead, float(num[0]) / lead
    if den.size < 2:
        raise InvalidParameterError(f"filter channel {j} must have order >= 1")
    poles = poly_roots(den)
    if np.any(poles.real >= 0):
        raise InvalidParameterError(f"filter channel {j} is not stable: poles {poles}")
    if not np.isclose(b0, den[-1], rtol=1e-9):
        raise InvalidParameterError(
            f"filter channel {j} must have unit DC gain (eq 3.30): b0 = {b0!r}, a_0 = {den[-1]!r}"
        )
    return den[1:][::-1].copy(), b0  # a_0, a_1, ..., a_{n-1}


class DiscreteFilter:
    """Discretised reference filter, one SISO channel per plant output (§3.7, §4.4).

    Parameters
    ----------
    filters : control.TransferFunction or sequence of them
        Continuous ``b0 / (s^n + ... + b0)`` per channel; all channels of one order n.
    dt : float
        Sampling period (s), > 0 and fine enough: ``|p| dt <= MAX_POLE_DT`` for every pole.
    method : {"backward_diff", "zoh", "tustin"}, default "backward_diff"

    Attributes
    ----------
    n_channels, order : int
    dt : float
    method : Discretization
    discrete : list of control.TransferFunction
        Each channel's ``c2d`` transfer function in z.

    Examples
    --------
    >>> import control
    >>> f = DiscreteFilter(control.tf([8.778], [1, 5.33, 8.778]), dt=0.01)
    >>> out = f.step([1.0])        # (n_channels, order + 1): v, v', v''
    >>> out.shape
    (1, 3)
    """

    def __init__(
        self,
        filters: control.TransferFunction | Sequence[control.TransferFunction],
        dt: float,
        method: Discretization | str = "backward_diff",
    ) -> None:
        self.dt = check_real(dt, "dt", gt=0.0)
        self.method = check_choice(Discretization, method, "method")
        tfs = _as_tf_list(filters)
        key = _design_key(tfs, self.dt, self.method)
        done = _DESIGNS.get(key)
        if done is not None:  # the same filter at the same dt: reuse the design
            self.__dict__.update(done)
            self.continuous = tfs
            self._xi = np.zeros(self._xi.shape)
            self._z = np.zeros(self._z.shape)
            return
        self._design(tfs)
        if len(_DESIGNS) >= _MAX_DESIGNS:
            _DESIGNS.pop(next(iter(_DESIGNS)))
        design = {k: v for k, v in self.__dict__.items() if k != "continuous"}
        for k, v in design.items():
            if isinstance(v, np.ndarray) and k not in ("_xi", "_z"):
                v.setflags(write=False)  # shared by every filter of this design
        _DESIGNS[key] = design

    def _design(self, tfs: list[control.TransferFunction]) -> None:
        """Discretise ``tfs`` (python-control's c2d) and build the step's matrix."""
        params = [_phase_variables(f, j) for j, f in enumerate(tfs)]
        orders = {a.size for a, _ in params}
        if len(orders) != 1:
            raise InvalidParameterError(
                "all filter channels must have the same order, got orders "
                f"{[a.size for a, _ in params]}"
            )
        self.order = orders.pop()
        self.n_channels = len(tfs)
        self.continuous = tfs
        fastest = max(fastest_pole(f.den[0][0]) for f in tfs)  # control.poles' value
        if fastest * self.dt > MAX_POLE_DT:
            raise InvalidParameterError(
                f"dt = {self.dt!r} is too coarse for the filter: its fastest pole has |p| = "
                f"{fastest:.4g} rad per time unit and needs |p| dt <= {MAX_POLE_DT} (dt <= "
                f"{MAX_POLE_DT / fastest:.4g}, in the filter's time unit)"
            )
        n = self.order
        blocks = []
        self._a = np.zeros((self.n_channels, n))
        self._b0 = np.zeros(self.n_channels)
        for j, (a, b0) in enumerate(params):
            A = np.zeros((n, n))
            A[:-1, 1:] = np.eye(n - 1)
            A[-1, :] = -a
            B = np.zeros((n, 1))
            B[-1, 0] = b0
            blocks.append((A, B))
            self._a[j], self._b0[j] = a, b0
        pairs = zip(*blocks, strict=True)
        A, B = blocks[0] if len(blocks) == 1 else (block_diag(*p) for p in pairs)
        # the matrices of python-control's c2d of ss(A, B, C, 0) (scipy's cont2discrete),
        # written out: c2d cost 3-5 ms of every new filter
        self._ad, self._bd = discretise(A, B, self.dt, self.method.value)
        eye = np.eye(A.shape[0])
        if self.method is Discretization.BACKWARD_DIFF:
            self._mx, self._nx = self._ad, self._bd  # x_k is the state after the update
        elif self.method is Discretization.ZOH:
            self._mx, self._nx = eye, np.zeros_like(B)  # x_k = x(t_k), before the update
        else:
            half = 0.5 * self.dt
            inv = np.linalg.inv(eye - half * A)
            self._mx, self._nx = inv, half * inv @ B
        self._xi = np.zeros(A.shape[0])
        # step path as one matrix on [xi; e]: rows 0..ns-1 give the new xi, the rest the
        # outputs (v, v', ..., v^(n)) channel by channel, v^(n) = b0 e - a.x included
        ns, q = A.shape[0], self.n_channels
        out_x = np.zeros((q * (n + 1), ns))
        out_e = np.zeros((q * (n + 1), q))
        for j in range(q):
            rows = slice(j * n, (j + 1) * n)
            out_x[j * (n + 1) : j * (n + 1) + n] = self._mx[rows]
            out_e[j * (n + 1) : j * (n + 1) + n] = self._nx[rows]
            out_x[j * (n + 1) + n] = -self._a[j] @ self._mx[rows]
            out_e[j * (n + 1) + n] = -self._a[j] @ self._nx[rows]
            out_e[j * (n + 1) + n, j] += self._b0[j]
        self._G = np.block([[self._ad, self._bd], [out_x, out_e]])
        self._z = np.zeros(ns + q)
        self._shared: dict[str, Any] = {"fastest": fastest}  # shared by copies: CasADi functions

    def reset(self, e0: ArrayLike | None = None) -> None:
        """Return to rest, or to the steady state of a constant input ``e0`` (v = e0).

        Parameters
        ----------
        e0 : array_like of shape (n_channels,), optional
            Constant input whose steady state the filter starts in; default rest.

        Raises
        ------
        ShapeError
            If ``e0`` has the wrong shape.
        NonFiniteError
            If ``e0`` holds NaN or infinity.
        """
        self._xi[:] = 0.0
        if e0 is not None:
            e0 = self._check_e(e0)
            x_ss = np.zeros(self._xi.shape)
            x_ss[:: self.order] = e0  # v = e0, all derivatives zero
            # find xi whose read-out under constant e0 is x_ss: mx xi + nx e0 = x_ss
            self._xi[:] = np.linalg.solve(self._mx, x_ss - self._nx @ e0)

    def fork(self) -> DiscreteFilter:
        """A copy in the same state that steps on its own (its design and CasADi functions shared).

        Returns
        -------
        DiscreteFilter
        """
        twin = copy.copy(self)
        twin._xi = self._xi.copy()
        twin._z = self._z.copy()
        return twin

    def _check_e(self, e: ArrayLike) -> np.ndarray:
        return as_real_array(e, "e", shape=(self.n_channels,))

    def step(self, e: ArrayLike) -> np.ndarray:
        """Advance one sample with input ``e_k``.

        Parameters
        ----------
        e : array_like of shape (n_channels,)

        Returns
        -------
        numpy.ndarray of shape (n_channels, order + 1)
            Row j is (v_j, v_j', ..., v_j^(n)) at this sample.
        """
        return self.step_unchecked(self._check_e(e))

    def step_unchecked(self, e: np.ndarray) -> np.ndarray:
        """Advance one sample like :meth:`step`, without checking ``e`` (the hot path).

        Parameters
        ----------
        e : numpy.ndarray of shape (n_channels,)
            Float input, already checked by the caller.

        Returns
        -------
        numpy.ndarray of shape (n_channels, order + 1)
            Row j is (v_j, v_j', ..., v_j^(n)) at this sample.
        """
        out = advance(self._G, self._xi, e, self._z)
        return out.reshape(self.n_channels, self.order + 1)

    @property
    def discrete(self) -> list[control.TransferFunction]:
        """Each channel's ``c2d`` transfer function in z (computed on first use)."""
        if "discrete" not in self._shared:
            self._shared["discrete"] = [
                control.c2d(f, self.dt, method=self.method.value) for f in self.continuous
            ]
        return self._shared["discrete"]

    @property
    def fastest_pole(self) -> float:
        """The largest |p| of the continuous channels' poles (rad/s), computed once per design."""
        if "fastest" not in self._shared:
            self._shared["fastest"] = max(float(np.abs(f.poles()).max()) for f in self.continuous)
        return self._shared["fastest"]

    @property
    def state(self) -> np.ndarray:
        """The discrete state xi now, shape (n_states,) (a copy)."""
        return self._xi.copy()

    def casadi_step(self) -> ca.Function:
        """One sample of :meth:`step` as a CasADi function (the compiled loop, C export).

        Returns
        -------
        casadi.Function
            ``filter_step(xi, e) -> (xi_next, V)``: xi of shape (n_states,), e of shape
            (n_channels,), V of shape (n_channels * (order + 1),), channel by channel
            (v_j, v_j', ..., v_j^(n)); the same matrix as :func:`advance`.
        """
        if "step" not in self._shared:
            ns = self._xi.shape[0]
            xi = ca.SX.sym("xi", ns)
            e = ca.SX.sym("e", self.n_channels)
            out = ca.mtimes(ca.DM(self._G), ca.vertcat(xi, e))
            self._shared["step"] = ca.Function(
                "filter_step", [xi, e], [out[:ns], out[ns:]], ["xi", "e"], ["xi_next", "V"]
            )
        return self._shared["step"]

    def casadi_block(self) -> NumberedBlock:
        """:meth:`casadi_step` with G as an input: one function per shape, G its numbers.

        Returns
        -------
        NumberedBlock
            ``parametric(xi, e, G) -> (xi_next, V)`` with G column by column;
            ``constant()`` is :meth:`casadi_step`.
        """
        if "block" not in self._shared:
            shape = self._G.shape
            self._shared["block"] = NumberedBlock(
                _step_function_g(shape, self._xi.shape[0]),
                self._G.ravel(order="F"),
                self.casadi_step,
            )
        return self._shared["block"]

    def _signal_and_state(self, e: ArrayLike, from_rest: bool) -> tuple[np.ndarray, np.ndarray]:
        """The checked signal (n_samples, n_channels) and the state a run starts from."""
        from_rest = check_bool(from_rest, "from_rest")
        e = as_real_array(e, "e")
        if e.ndim == 1 and self.n_channels == 1:
            e = e[:, None]
        if e.ndim != 2 or e.shape[1] != self.n_channels:
            raise ShapeError(f"e must have shape (n_samples, {self.n_channels}), got {e.shape}")
        return e, (np.zeros_like(self._xi) if from_rest else self._xi)

    def run(self, e: ArrayLike, *, from_rest: bool = True) -> np.ndarray:
        """Filter a whole signal (offline path; same kernel as :meth:`step`).

        Parameters
        ----------
        e : array_like of shape (n_samples,) or (n_samples, n_channels)
        from_rest : bool, default True
            Start from rest and leave the block's own state untouched; if False,
            continue from (and update) the block's state, exactly like repeated
            :meth:`step` calls.

        Returns
        -------
        numpy.ndarray of shape (n_samples, n_channels, order + 1)
        """
        e, xi = self._signal_and_state(e, from_rest)
        n = e.shape[0]
        z = np.empty_like(self._z)
        out = np.empty((n, self.n_channels * (self.order + 1)))
        for k in range(n):
            out[k] = advance(self._G, xi, e[k], z)
        return out.reshape(n, self.n_channels, self.order + 1)

    def run_casadi(self, e: ArrayLike, *, from_rest: bool = True) -> np.ndarray:
        """:meth:`run` as CasADi calls of :meth:`casadi_step` (about 1 µs a sample, not 5).

        The same matrix products, summed in CasADi's order: the outputs equal
        :meth:`run`'s to round-off, and they do not depend on the signal's length (the
        signal is cut into pieces of ``RUN_MAPACCUM`` samples, the last one padded).

        Parameters
        ----------
        e : array_like of shape (n_samples,) or (n_samples, n_channels)
        from_rest : bool, default True
            As in :meth:`run`.

        Returns
        -------
        numpy.ndarray of shape (n_samples, n_channels, order + 1)
        """
        e, xi = self._signal_and_state(e, from_rest)
        n = e.shape[0]
        if n == 0:
            return np.zeros((0, self.n_channels, self.order + 1))
        out = _run_chunked(_run_function(self._G.shape, xi.size), xi, e, self._G)
        return out.reshape(n, self.n_channels, self.order + 1)

    def __repr__(self) -> str:
        return (
            f"DiscreteFilter(n_channels={self.n_channels}, order={self.order}, dt={self.dt}, "
            f"method={self.method.value!r})"
        )


def _design_key(tfs: list[control.TransferFunction], dt: float, method: Discretization) -> tuple:
    """The design cache's key: every channel's coefficients, dt and the method."""
    coef = tuple(
        (tuple(np.ravel(f.num[0][0]).tolist()), tuple(np.ravel(f.den[0][0]).tolist())) for f in tfs
    )
    return (coef, dt, method.value)


_RUNS: dict[tuple, ca.Function] = {}
""":meth:`DiscreteFilter.run_casadi`'s ``mapaccum`` by the shape of G: one per filter
structure, its numbers G an input (a filter of new coefficients builds nothing)."""


def _run_function(shape: tuple[int, int], ns: int) -> ca.Function:
    """:data:`RUN_MAPACCUM` samples of ``G [xi; e]`` with G (column-major) as an input.

    The products with G's zero entries that the constant-G step leaves out add exact
    zeros here, so the outputs are the same numbers for finite inputs.
    """
    key = (tuple(shape), ns)
    hit = _RUNS.get(key)
    if hit is None:
        step = _step_function_g(shape, ns)
        # expanded: straight-line SX over the chunk, no per-sample call overhead
        hit = _RUNS[key] = step.mapaccum("filter_run", RUN_MAPACCUM).expand()
    return hit


_STEPS_G: dict[tuple, ca.Function] = {}


def _step_function_g(shape: tuple[int, int], ns: int) -> ca.Function:
    """``filter_step_g(xi, e, G) -> (xi_next, V)``: G (column-major) an input, one per shape."""
    key = (tuple(shape), ns)
    hit = _STEPS_G.get(key)
    if hit is None:
        xi = ca.SX.sym("xi", ns)
        e = ca.SX.sym("e", shape[1] - ns)
        g = ca.SX.sym("G", shape[0] * shape[1])
        out = ca.mtimes(ca.reshape(g, shape[0], shape[1]), ca.vertcat(xi, e))
        names = (["xi", "e", "G"], ["xi_next", "V"])
        hit = _STEPS_G[key] = ca.Function("filter_step_g", [xi, e, g], [out[:ns], out[ns:]], *names)
    return hit


def _run_chunked(chunk: ca.Function, xi: np.ndarray, e: np.ndarray, G: np.ndarray) -> np.ndarray:
    """Run ``chunk`` (:func:`_run_function`) over ``e`` with the matrix G, xi updated in place."""
    n_out = G.shape[0] - xi.size
    size = chunk.size2_in(1)
    g = np.ascontiguousarray(np.tile(G.ravel(order="F"), (size, 1)))
    n = e.shape[0]
    n_chunks = -(-n // size)
    E = np.zeros((n_chunks * size, e.shape[1]))
    E[:n] = e  # padding runs on after the end and is dropped
    X = np.empty((n_chunks * size, xi.size))
    V = np.empty((n_chunks * size, n_out))
    state = np.ascontiguousarray(xi, dtype=float)
    buf, trigger = chunk.buffer()
    buf.set_arg(2, memoryview(g))
    for c in range(n_chunks):
        rows = slice(c * size, (c + 1) * size)
        buf.set_arg(0, memoryview(state))
        buf.set_arg(1, memoryview(E[rows]))
        buf.set_res(0, memoryview(X[rows]))
        buf.set_res(1, memoryview(V[rows]))
        trigger()
        state = X[min((c + 1) * size, n) - 1].copy()
    xi[:] = X[n - 1]
    return V[:n]


FilterSpec: TypeAlias = (
    control.TransferFunction | Sequence[control.TransferFunction] | DiscreteFilter
)
"""What controllers accept as their reference filter: one continuous transfer function
for every channel, one per channel, or a ready :class:`DiscreteFilter`."""


def transfer_functions(spec: Any, n_channels: int) -> list[control.TransferFunction]:
    """One continuous transfer function per channel from a filter spec.

    Parameters
    ----------
    spec : control.TransferFunction or sequence of them
        One transfer function (used for every channel) or one per channel. (A
        :class:`DiscreteFilter`, also a :data:`FilterSpec`, is already discretised: the
        caller uses it as it is, and it is refused here.)
    n_channels : int
        Number of channels (plant outputs), >= 1.

    Returns
    -------
    list of control.TransferFunction
        Length ``n_channels``.

    Raises
    ------
    InvalidParameterError
        Naming ``filter``: a sequence of the wrong length, or anything else.
    """
    n_channels = check_int(n_channels, "n_channels", minimum=1)
    if isinstance(spec, control.TransferFunction):
        return [spec] * n_channels
    if isinstance(spec, Sequence) and all(isinstance(f, control.TransferFunction) for f in spec):
        if len(spec) != n_channels:
            raise InvalidParameterError(
                f"filter has {len(spec)} channels for {n_channels} plant outputs"
            )
        return list(spec)
    raise InvalidParameterError(
        "filter must be a control.TransferFunction, one per output, or a DiscreteFilter; "
        f"got {type(spec).__name__}"
    )
