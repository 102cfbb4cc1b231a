"""A plant written once, symbolically: f(y, y', ..., y^(n), u; p) = 0 (eq 3.1).

:class:`Plant` holds the residual f as CasADi SX expressions and derives from it
everything else: the explicit ODE (f must be affine in y^(n), the mass-matrix form of
mechanical plants), the state (y, y', ..., y^(n-1)), the exact inverse
u = phi(y, ..., y^(n)) of eq 3.8 (:meth:`Plant.inverse`), the invertibility check of
§3.3, steady states (:meth:`Plant.equilibrium`) and a python-control system
(:meth:`Plant.to_iosys`).

Layouts used throughout the package (q outputs, order n):

* a *derivative array* ``D`` has shape ``(q, n + 1)``: ``D[j, i]`` is the i-th
  derivative of output j (the layout of :class:`~nimc_toolbox.filters.DiscreteFilter`'s
  output); batches have shape ``(n_samples, q, n + 1)``;
* a *state* ``x`` has shape ``(q * n,)``, derivative level by level:
  ``(y_1 .. y_q, y'_1 .. y'_q, ..., y^(n-1)_1 .. y^(n-1)_q)``.

The symbols the residual is written in are public (:attr:`Plant.derivative_symbols`,
:attr:`Plant.input_symbol`, :attr:`Plant.parameter_symbol`,
:attr:`Plant.residual_expression`), for code that builds its own CasADi expressions
from a plant.
"""

from __future__ import annotations

import copy
import math
import os
import re
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._validation import (
    as_float_array,
    check_int,
    check_names,
)
from ..exceptions import (
    InvalidParameterError,
    NoEquilibriumError,
    NotInvertibleError,
    ShapeError,
)
from . import _state_space_hooks as _hooks
from ._definition import DEFAULT_OPERATING_RANGE, init_square_parameters_ranges
from ._inverse import PlantInverse
from ._parameters import Equilibrium, Parameter, check_parameters
from ._pyfunc import python_function
from ._roots import (
    RestSolver,
    derivative_columns,
    frozen,
    point,
    start_candidates,
)
from ._text import casadi_identifier, check_time_unit, format_ranges

__all__ = [
    "DEFAULT_OPERATING_RANGE",
    "Plant",
    "Residual",
]


Residual = Callable[[list[ca.SX], ca.SX, SimpleNamespace], ca.SX]
"""``residual(d, u, p) -> f``: ``d[i]`` is the i-th derivative of the outputs (SX of
length q), ``u`` the inputs (SX of length q), ``p`` the parameters by name."""


class Plant:
    """A square nonlinear plant f(y, y', ..., y^(n), u; p) = 0 with q outputs and q inputs.

    Parameters
    ----------
    residual : callable
        ``residual(d, u, p)`` returning the q residuals as CasADi SX (see
        :data:`Residual`). It must be affine in the highest derivative ``d[n]`` and
        must contain every input. Write it with CasADi functions (``casadi.sin``,
        ``casadi.fmax``, ``casadi.if_else``, ...) or numpy ufuncs that CasADi accepts
        (``numpy.sin``, ``numpy.maximum``); ``math.*``, ``float()`` and Python ``if``
        on a symbol are refused with an explanation.
    order : int
        Order n >= 1 (highest output derivative).
    outputs, inputs : sequence of str
        Names of the q outputs and q inputs (any non-empty, distinct strings; spaces
        and non-ASCII letters are fine).
    parameters : mapping of str to Parameter or float
        Parameters with their defaults (a bare float is a positive parameter). The
        residual reads them as attributes of ``p`` (``getattr(p, "a name")`` for names
        that are not Python identifiers).
    name : str, default "plant"
        Display name (any non-empty string; :attr:`casadi_name` is its CasADi form).
    values : mapping of str to float, optional
        Values overriding the defaults (checked like :meth:`with_parameters`).
    operating_range : array_like of shape (2,) or (q, 2), optional
        Where the plant lives: one finite (low, high) pair per output, or one pair for
        all. Default :data:`DEFAULT_OPERATING_RANGE` for every output.
    input_range : array_like of shape (2,) or (q, 2), optional
        The inputs the plant accepts: one (low, high) pair per input, or one for all;
        a bound may be infinite (a current ``u >= 0`` is ``(0, inf)``). Default
        ``(-inf, inf)``. It selects the root of :meth:`equilibrium` and the branch of a
        root-finding :meth:`inverse`.
    time_unit : str, default "s"
        The unit of the plant's time ("h", "ms", ...), on plot axes and in tables.

    Raises
    ------
    InvalidParameterError
        If an argument is invalid, or the residual cannot be traced with CasADi
        symbols, contains NaN/inf constants, differs on numbers from its traced
        expression, lacks the order-n derivative or is not affine in it.
    NotInvertibleError
        If an input does not appear in the residual (df/du is identically zero).

    Examples
    --------
    A Duffing oscillator in three lines:

    >>> duffing = Plant(
    ...     lambda d, u, p: d[2] + p.c * d[1] + p.k * d[0] + p.alpha * d[0] ** 3 - u,
    ...     order=2, outputs=["x"], inputs=["F"],
    ...     parameters={"c": 0.2, "k": 1.0, "alpha": Parameter(0.5, domain="real")})
    >>> float(duffing.inverse()([[1.0, 0.0, 0.0]])[0])   # force holding x = 1 at rest
    1.5
    >>> float(duffing.equilibrium(1.0).u[0])
    1.5
    """

    time_unit: str = "s"  # set by __init__; subclasses with their own __init__ keep "s"

    def __init__(
        self,
        residual: Residual,
        *,
        order: int,
        outputs: Sequence[str],
        inputs: Sequence[str],
        parameters: Mapping[str, Parameter | float],
        name: str = "plant",
        values: Mapping[str, float] | None = None,
        operating_range: ArrayLike | None = None,
        input_range: ArrayLike | None = None,
        time_unit: str = "s",
    ) -> None:
        self.time_unit = check_time_unit(time_unit)
        if not isinstance(name, str) or not name.strip():
            raise InvalidParameterError(
                f"name must be a non-empty string, got {name!r} ({type(name).__name__})"
            )
        self.name = name
        self._cname = casadi_identifier(name)
        # what __reduce__ rebuilds the plant from (pickling: Dask workers, saved sweeps)
        self._definition = {
            "residual": residual,
            "order": order,
            "outputs": outputs,
            "inputs": inputs,
            "parameters": parameters,
            "name": name,
            "operating_range": operating_range,
            "input_range": input_range,
            "time_unit": time_unit,
        }
        if not callable(residual):
            raise InvalidParameterError(
                f"residual must be a callable residual(d, u, p) returning the residuals as "
                f"CasADi SX, got {residual!r} ({type(residual).__name__})"
            )
        self.order = n = check_int(order, "order", minimum=1)
        self.outputs = check_names(outputs, "outputs", what="output name")
        self.inputs = check_names(inputs, "inputs", what="input name")
        q = self.n_outputs = len(self.outputs)
        if q == 0:
            raise InvalidParameterError("outputs must name at least one output")
        self._init_square_parameters_ranges(
            check_parameters(parameters), values, operating_range, input_range
        )
        self._d = [ca.SX.sym(f"d{i}", q) for i in range(n + 1)]
        self._u = ca.SX.sym("u", q)
        self._p = ca.SX.sym("p", len(self._names))
        ns = SimpleNamespace(**{k: self._p[i] for i, k in enumerate(self._names)})
        d_args = [di[0] if q == 1 else di for di in self._d]
        u_arg = self._u[0] if q == 1 else self._u
        self._f = self._trace(residual, d_args, u_arg, ns)
        self.residual_function = ca.Function(
            f"{self._cname}_f",
            [ca.vertcat(*self._d), self._u, self._p],
            [self._f],
            ["d", "u", "p"],
            ["f"],
        )
        """CasADi Function ``(d, u, p) -> f`` with ``d`` the derivatives level by level."""
        self._check_constants()
        self._check_against_numbers(residual)
        self._derive_ode()
        self._check_inputs_appear()
        self._inverse: PlantInverse | None = None
        self._rest: RestSolver | None = None

    _init_square_parameters_ranges = init_square_parameters_ranges

    # ------------------------------------------------------------------ state space
    # the functions of _state_space_hooks, bound here (a state-space plant is built by the
    # package's state-space module, which subclasses Plant and registers itself)
    from_state_space = classmethod(_hooks.from_state_space)
    register_state_space = classmethod(_hooks.register_state_space)
    rest_state = _hooks.rest_state

    # ------------------------------------------------------------------ tracing
    def _trace(self, residual: Residual, d_args: list, u_arg: Any, ns: SimpleNamespace) -> ca.SX:
        """Call the user's residual on the symbols; explain what goes wrong."""
        q = self.n_outputs
        try:
            out = residual(d_args, u_arg, ns)
        except Exception as exc:  # any failure of user code on symbols is explained
            raise InvalidParameterError(self._explain_trace_error(exc)) from exc
        try:
            if isinstance(out, list | tuple):
                out = ca.vertcat(*out)
            elif isinstance(out, np.ndarray) and out.dtype == object:
                out = ca.vertcat(*out.ravel().tolist())
            f = ca.SX(out)
        except (NotImplementedError, TypeError, RuntimeError):
            raise InvalidParameterError(
                f"residual of {self.name!r} must return {q} CasADi SX expression(s), got "
                f"{type(out).__name__}: {str(out)[:200]}"
            ) from None
        if f.numel() != q:
            raise InvalidParameterError(
                f"residual must return {q} expressions (one per output), got shape {f.shape}"
            )
        return ca.densify(ca.reshape(f, q, 1))

    def _explain_trace_error(self, exc: Exception) -> str:
        text = str(exc).strip()
        first = next((ln for ln in text.splitlines() if ln.strip()), "")
        first = re.sub(r"^\.\.\./\S+:\d+: ", "", first)  # CasADi's source location
        if "Cannot compute the truth value" in text:
            advice = (
                "Python if/and/or/not, max(), min() and bool() need a number but got a "
                "CasADi symbol; write branches as casadi.if_else(condition, a, b) (or "
                "numpy.where), maxima/minima as casadi.fmax/casadi.fmin (or "
                "numpy.maximum/numpy.minimum), conditions with casadi.logic_and/logic_or"
            )
            first = "Cannot compute the truth value of a CasADi symbolic expression"
        elif "to_int" in text or "interpreted as an integer" in text:
            advice = (
                "int(), range() and indexing with a symbol need a number; round with "
                "casadi.floor/casadi.ceil and index with fixed Python integers"
            )
        elif 'Assertion "is_scalar()"' in text:
            first = "a vector was used where one number is needed"
            advice = (
                f"float() and math.* take one number, but with {self.n_outputs} outputs "
                "d[i] and u are vectors; index them (d[0][j], u[j]) and use casadi.sin, "
                "casadi.sqrt, ... (elementwise) instead of math.*"
            )
        elif isinstance(exc, AttributeError) and isinstance(
            getattr(exc, "obj", None), SimpleNamespace
        ):
            advice = (
                f"the residual reads parameter p.{exc.name}, which is not declared; the "
                f"parameters of {self.name!r} are {list(self._names)}"
            )
        elif isinstance(exc, IndexError):
            advice = (
                f"with order={self.order} the residual gets d[0] .. d[{self.order}]"
                + (f" (each a vector of {self.n_outputs})" if self.n_outputs > 1 else "")
                + "; is order right?"
            )
        else:
            advice = (
                "the residual must build its result from the CasADi symbols it is given; "
                "use CasADi functions (casadi.sin, casadi.fmax, casadi.if_else, ...)"
            )
        return (
            f"residual of {self.name!r} cannot be evaluated on CasADi symbols: "
            f"{type(exc).__name__}: {first}{_user_frame(exc)}. {advice}"
        )

    def _check_constants(self) -> None:
        """Refuse NaN/inf constants: the trace of math.* or float() of a symbol."""
        args = [ca.vertcat(*self._d), self._u, self._p]
        for j in range(self.n_outputs):
            fj = self._f[j]
            fn = ca.Function("scan", args, [fj])
            bad = [
                float(fn.instruction_constant(k))
                for k in range(fn.n_instructions())
                if fn.instruction_id(k) == ca.OP_CONST
                and not math.isfinite(float(fn.instruction_constant(k)))
            ]
            if bad:
                raise InvalidParameterError(
                    f"residual of {self.name!r} for output {self.outputs[j]!r} contains the "
                    f"constant {bad[0]!r}: f = {str(fj)[:200]}. math.* functions (math.sin, "
                    "math.sqrt, ...) and float() turn a CasADi symbol into NaN; use "
                    "casadi.sin, casadi.sqrt, casadi.fabs, ... (or numpy.sin, ...), and no "
                    "division by a constant zero"
                )

    def _probe_points(self, pairs: int) -> tuple[np.ndarray, np.ndarray]:
        """Fixed sample points: ``2 * pairs`` columns of derivatives D and inputs u.

        Outputs lie in :attr:`operating_range`, derivatives in [-1, 1], inputs in
        :attr:`input_range` (within 2 of a single finite bound, in [-1, 1] if none).
        Every random point comes with its mirror image through the middle of the ranges
        (derivatives and unbounded inputs change sign), so a branch at the middle
        (``if d[1] > 0``) is always seen from both sides.
        """
        rng = np.random.default_rng(20240613)  # fixed: probing is reproducible
        q, n = self.n_outputs, self.order
        lo, hi = np.array(self._operating_range).T
        D, U = [], []
        for _ in range(pairs):
            y = rng.uniform(-1.0, 1.0, size=q)
            der = rng.uniform(-1.0, 1.0, size=(n, q))
            w = rng.uniform(-1.0, 1.0, size=q)
            for sign in (1.0, -1.0):
                D.append(np.concatenate([0.5 * (lo + hi + (hi - lo) * sign * y), *(sign * der)]))
                U.append(
                    [
                        _mirrored(a, b, sign * wj)
                        for (a, b), wj in zip(self._input_range, w, strict=True)
                    ]
                )
        return np.array(D).T, np.array(U).T

    def _check_against_numbers(self, residual: Residual) -> None:
        """Evaluate the residual on numbers and compare with its traced expression.

        Python control flow on ``float(symbol)`` (NaN) or ``math.isnan(symbol)`` picks
        one branch for good while tracing; a few fixed sample points reveal it. Points
        where the residual cannot be evaluated on numbers, or is not finite, are skipped.
        """
        q, n = self.n_outputs, self.order
        ns = SimpleNamespace(**{k: ca.DM(v) for k, v in self._values.items()})
        D, U = self._probe_points(2)
        want = np.asarray(self.residual_function(D, U, self.p))
        for k in range(D.shape[1]):
            levels = D[:, k].reshape(n + 1, q)
            d_num = [ca.DM(level[0]) if q == 1 else ca.DM(level) for level in levels]
            u_num = ca.DM(U[0, k]) if q == 1 else ca.DM(U[:, k])
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    out = residual(d_num, u_num, ns)
                    if isinstance(out, list | tuple):
                        out = ca.vertcat(*[ca.DM(np.asarray(o, dtype=float)) for o in out])
                    got = np.asarray(out, dtype=float).ravel()
            except Exception:  # the residual may need symbols (e.g. casadi.jacobian)
                continue
            wk = want[:, k]
            if got.shape != wk.shape or not (np.isfinite(got).all() and np.isfinite(wk).all()):
                continue
            if not np.allclose(got, wk, rtol=1e-8, atol=1e-12 + 1e-8 * np.abs(wk).max()):
                raise InvalidParameterError(
                    f"residual of {self.name!r} gives f = {got.tolist()} on numbers but its "
                    f"CasADi trace gives f = {wk.tolist()} at D = {levels.T.tolist()}, "
                    f"u = {U[:, k].tolist()}: Python control flow on a symbol (if "
                    "float(d[i]) > 0, math.isnan(...), ...) kept one branch while the "
                    "residual was traced (float() of a CasADi symbol is NaN). Write "
                    "branches with casadi.if_else(condition, a, b), casadi.fmax/casadi.fmin, "
                    "casadi.fabs or casadi.sign"
                )

    # ------------------------------------------------------------------ derivation
    def _derive_ode(self) -> None:
        n, q, f, top = self.order, self.n_outputs, self._f, self._d[self.order]
        if not ca.depends_on(f, top):
            present = [i for i in range(n) if ca.depends_on(f, self._d[i])]
            found = (
                f"the highest derivative it contains is d[{present[-1]}], so pass "
                f"order={present[-1]} if that is the plant's order"
                if present and present[-1] >= 1
                else "it contains no derivative of the outputs at all (an order-0 "
                "relation is not a dynamic plant)"
            )
            raise InvalidParameterError(
                f"residual of {self.name!r} does not contain the order-{n} derivative "
                f"d[{n}] of the outputs (order={n}); {found}"
            )
        jn = ca.jacobian(f, top)
        if ca.depends_on(jn, top):
            raise InvalidParameterError(
                "residual must be affine in the highest derivative y^(n) "
                "(mass-matrix form M(.) y^(n) + h(.) = 0)"
            )
        missing = [self.outputs[j] for j in range(q) if jn[:, j].nnz() == 0]
        if missing:
            raise InvalidParameterError(
                f"residual of {self.name!r} does not contain the order-{n} derivative of "
                f"output(s) {missing} (d[{n}]" + ("" if q == 1 else "[j]") + "); every "
                f"output needs its order-{n} derivative in some residual"
            )
        if ca.sprank(jn) < q:
            raise InvalidParameterError(
                "residual does not determine every output's highest derivative "
                "(its Jacobian in y^(n) is structurally singular)"
            )
        f0 = ca.substitute(f, top, ca.DM.zeros(q))
        y_top = -f0 / jn if q == 1 else ca.solve(jn, -f0)
        x = ca.vertcat(*self._d[:n])
        xdot = ca.vertcat(*self._d[1:n], y_top)
        self.ode_function = ca.Function(
            f"{self._cname}_ode",
            [x, self._u, self._p],
            [ca.densify(xdot)],
            ["x", "u", "p"],
            ["xdot"],
        )
        """CasADi Function ``(x, u, p) -> dx/dt`` of the explicit ODE."""
        self._ode_py = python_function(self.ode_function)

    def _check_inputs_appear(self) -> None:
        for i, name in enumerate(self.inputs):
            if not ca.depends_on(self._f, self._u[i]):
                ref = "u" if self.n_outputs == 1 else f"u[{i}]"
                raise NotInvertibleError(
                    f"input {name!r} does not appear in the residual of {self.name!r}: "
                    f"df/d{name} is identically zero, so the input cannot steer the plant and "
                    f"no inverse u = phi(y, ..., y^(n)) exists (implicit function theorem, "
                    f"§3.3); the residual must use {ref}"
                )

    # ------------------------------------------------------------------ symbols
    @property
    def derivative_symbols(self) -> list[ca.SX]:
        """The symbols of the output derivatives: n + 1 SX column vectors of shape (q, 1).

        Element i is the i-th derivative of the outputs (level 0 is y itself); their
        concatenation is the ``d`` argument of :attr:`residual_function`, and the first
        n of them concatenated are the state ``x`` of :attr:`ode_function`.
        """
        return list(self._d)

    @property
    def input_symbol(self) -> ca.SX:
        """The symbol of the inputs, SX of shape (q, 1)."""
        return self._u

    @property
    def parameter_symbol(self) -> ca.SX:
        """The symbol of the parameters, SX of shape (n_parameters, 1), in declaration order."""
        return self._p

    @property
    def residual_expression(self) -> ca.SX:
        """The residual f as CasADi SX of shape (q, 1).

        It is an expression in :attr:`derivative_symbols`, :attr:`input_symbol` and
        :attr:`parameter_symbol`.
        """
        return self._f

    @property
    def casadi_name(self) -> str:
        """:attr:`name` made into a CasADi Function name (ASCII letters, digits, ``_``)."""
        return self._cname

    # ------------------------------------------------------------------ parameters
    @property
    def values(self) -> dict[str, float]:
        """Current parameter values by name."""
        return dict(self._values)

    @property
    def p(self) -> np.ndarray:
        """Parameter vector in declaration order, shape (n_parameters,)."""
        return np.array([self._values[k] for k in self._names], dtype=float)

    @property
    def parameter_vector(self) -> np.ndarray:
        """Parameter values in declaration order, shape (n_parameters,) (same as :attr:`p`).

        The numeric value for :attr:`parameter_symbol`; a fresh array on every access.
        """
        return self.p

    def _set_values(self, values: Mapping[str, Any]) -> None:
        unknown = sorted(str(k) for k in set(values) - set(self._names))
        if unknown:
            raise InvalidParameterError(
                f"unknown parameter(s) {unknown} for {self.name}; its parameters are "
                f"{list(self._names)}"
            )
        checked = {k: self.parameters[k].check(k, v) for k, v in values.items()}
        self._values.update(checked)

    def __reduce__(self) -> tuple:
        """Pickle as the definition and the current values (CasADi symbols are rebuilt).

        The residual callable is pickled as it is: a module-level function with the
        standard pickle, a lambda or closure with cloudpickle (what Dask uses).
        """
        return (_rebuild_plant, (self._definition, dict(self._values)))

    def __copy__(self) -> Plant:
        other = object.__new__(type(self))
        other.__dict__.update(self.__dict__)
        return other

    def __deepcopy__(self, memo: dict) -> Plant:
        other = object.__new__(type(self))
        memo[id(self)] = other
        for key, value in self.__dict__.items():
            setattr(other, key, copy.deepcopy(value, memo))
        return other

    def with_parameters(self, **values: float) -> Plant:
        """A copy of this plant with some parameter values changed.

        Names are checked against the declared parameters and values against their
        domains (booleans, strings, NaN and infinity are refused). The copy keeps the
        operating and input ranges.

        Parameters
        ----------
        **values : float
            New values by parameter name, e.g. ``m=2.0``.

        Returns
        -------
        Plant
            The copy; this plant is unchanged.

        Raises
        ------
        InvalidParameterError
            For an unknown name or a value outside the parameter's domain.
        NonFiniteError
            For NaN or infinity.
        """
        other = copy.copy(self)
        other._values = dict(self._values)
        other._set_values(values)
        other._inverse = None
        return other

    # ------------------------------------------------------------------ ranges
    @property
    def operating_range(self) -> tuple[tuple[float, float], ...]:
        """Where the plant lives: one (low, high) pair per output (finite, low < high)."""
        return self._operating_range

    @property
    def operating_range_given(self) -> bool:
        """Whether :attr:`operating_range` was given (False: the default for every output)."""
        return self._operating_range_given

    @property
    def input_range(self) -> tuple[tuple[float, float], ...]:
        """The inputs the plant accepts: one (low, high) pair per input (may be infinite)."""
        return self._input_range

    @property
    def input_range_given(self) -> bool:
        """Whether :attr:`input_range` was given (False: (-inf, inf) for every input)."""
        return self._input_range_given

    # ------------------------------------------------------------------ signals
    @property
    def n_states(self) -> int:
        """Number of states, q * n."""
        return self.n_outputs * self.order

    @property
    def state_names(self) -> tuple[str, ...]:
        """State names, e.g. ``("theta", "theta'")``."""
        return tuple(
            f"{name}{chr(39) * i}" if i < 4 else f"{name}^({i})"
            for i in range(self.order)
            for name in self.outputs
        )

    def ode(self, x: ArrayLike, u: ArrayLike) -> np.ndarray:
        """Evaluate dx/dt at one state and input.

        Parameters
        ----------
        x : array_like of shape (n_states,)
        u : array_like of shape (n_inputs,)

        Returns
        -------
        numpy.ndarray of shape (n_states,)

        Raises
        ------
        ShapeError
            If ``x`` or ``u`` has the wrong shape.
        NonFiniteError
            If ``x`` or ``u`` holds NaN or infinity (the message gives the index).
        """
        x = as_float_array(x, "x", shape=(self.n_states,))
        u = as_float_array(u, "u", shape=(self.n_outputs,))
        return np.array(self._ode_py(x.tolist(), u.tolist(), self.p.tolist())[0])

    def residual(self, D: ArrayLike, u: ArrayLike) -> np.ndarray:
        """Evaluate f(y, ..., y^(n), u) for a derivative array.

        Parameters
        ----------
        D : array_like of shape (q, n + 1) or (n_samples, q, n + 1)
        u : array_like of shape (q,) or (n_samples, q)
            ``(n_samples,)`` is also accepted for a batch when q = 1.

        Returns
        -------
        numpy.ndarray of shape (q,) or (n_samples, q)

        Raises
        ------
        ShapeError
            If ``D`` or ``u`` has the wrong shape.
        NonFiniteError
            If ``D`` or ``u`` holds NaN or infinity (the message gives the index).
        """
        cols, single = derivative_columns(self, D)
        q, m = self.n_outputs, cols.shape[1]
        u = as_float_array(u, "u")
        if single:
            if u.shape != (q,) and not (q == 1 and u.shape == ()):
                raise ShapeError(
                    f"u must have shape ({q},) for one derivative array, got {u.shape}"
                )
        elif u.shape != (m, q) and not (q == 1 and u.shape == (m,)):
            raise ShapeError(
                f"u must have shape ({m}, {q}) for a batch of {m} derivative arrays, got {u.shape}"
            )
        uc = u.reshape(-1, q).T
        out = np.asarray(self.residual_function(cols, uc, self.p))
        return out[:, 0] if single else out.T

    # ------------------------------------------------------------------ steady states
    def equilibrium(self, y: ArrayLike, *, u0: ArrayLike | None = None) -> Equilibrium:
        """The constant input that holds the outputs at ``y`` at rest.

        Solves f(y, 0, ..., 0, u) = 0 for u with CasADi's Newton root-finder, started
        from ``u0`` and then, if that fails or its root lies outside :attr:`input_range`,
        from a fixed list of other starts; the first root inside the range is returned.

        Parameters
        ----------
        y : array_like of shape (n_outputs,)
            The constant output (a scalar is accepted when q = 1).
        u0 : array_like of shape (n_inputs,), optional
            First start. Default: per input the middle of its range if both bounds are
            finite, else 0 moved into the range.

        Returns
        -------
        Equilibrium
            ``x`` = (y, 0, ..., 0), ``u`` and ``y``.

        Raises
        ------
        NoEquilibriumError
            If the inputs do not act on the plant at rest, or no root lies inside
            :attr:`input_range` (e.g. no input has authority at ``y``).
        ShapeError, NonFiniteError
            For a ``y`` or ``u0`` of the wrong shape or not finite.

        Examples
        --------
        A tank h' = -0.5 sqrt(h) + 0.8 u held at h = 1.2:

        >>> tank = Plant(lambda d, u, p: d[1] + 0.5 * ca.sqrt(d[0]) - 0.8 * u, order=1,
        ...              outputs=["h"], inputs=["u"], parameters={})
        >>> round(float(tank.equilibrium(1.2).u[0]), 6)
        0.684653
        """
        q = self.n_outputs
        yv = point(y, "y", q)
        first = None if u0 is None else point(u0, "u0", q)
        if self._rest is None:
            self._rest = RestSolver(self)
        rest = self._rest
        if rest.problem is not None:
            raise NoEquilibriumError(
                f"{self.name} has no equilibrium at y = {yv.tolist()}: {rest.problem}"
            )
        starts = start_candidates(self._input_range, first)
        found = rest.search(yv[:, None], self.p, starts, self._input_range)
        if not found.done[0]:
            raise NoEquilibriumError(
                f"{self.name} has no equilibrium at y = {yv.tolist()}: no input "
                f"{list(self.inputs)} in input_range {list(self._input_range)} holds it at "
                f"rest, i.e. solves f(y, 0, ..., 0, u) = 0 with authority over the highest "
                f"derivative ({found.report(0)})"
            )
        u = found.U
        x = np.concatenate([yv, np.zeros(self.n_states - q)])
        return Equilibrium(x=frozen(x), u=frozen(u[:, 0]), y=frozen(yv))

    # ------------------------------------------------------------------ inverse
    def inverse(self) -> PlantInverse:
        """The exact inverse u = phi(y, y', ..., y^(n)) of eq 3.8, derived symbolically.

        Raises
        ------
        NotInvertibleError
            If df/du is structurally singular.
        """
        if self._inverse is None:
            self._inverse = PlantInverse(self)
        return self._inverse

    # ------------------------------------------------------------------ interop
    def to_iosys(self) -> Any:
        """The plant as a ``control.NonlinearIOSystem`` with the same dynamics and names.

        States are :attr:`state_names`, inputs and outputs the plant's; the current
        parameter values are the system's ``params`` (pass others by name to
        python-control's simulation functions).
        """
        import control

        names = self._names
        ode = self._ode_py
        defaults = self.values

        def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
            pv = [float(params.get(k, defaults[k])) for k in names]
            return np.array(ode(np.ravel(x).tolist(), np.ravel(u).tolist(), pv)[0])

        q = self.n_outputs

        def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
            return np.asarray(x)[:q]

        return control.nlsys(
            updfcn,
            outfcn,
            states=list(self.state_names),
            inputs=list(self.inputs),
            outputs=list(self.outputs),
            params=defaults,
            name=self.name,
        )

    def __repr__(self) -> str:
        parts = [
            repr(self.name),
            f"order={self.order}",
            f"outputs={list(self.outputs)}",
            f"inputs={list(self.inputs)}",
            *(f"{k}={v:g}" for k, v in self._values.items()),
        ]
        if self._operating_range_given:
            parts.append(f"operating_range={format_ranges(self.outputs, self._operating_range)}")
        if self._input_range_given:
            parts.append(f"input_range={format_ranges(self.inputs, self._input_range)}")
        return f"Plant({', '.join(parts)})"


def _mirrored(low: float, high: float, w: float) -> float:
    """A point of (low, high) for w in [-1, 1]; w and -w mirror through the middle.

    With one finite bound the point is within 2 of it; with none it is w itself.
    """
    if math.isfinite(low) and math.isfinite(high):
        return 0.5 * (low + high + (high - low) * w)
    if math.isfinite(low):
        return low + 1.0 + w
    if math.isfinite(high):
        return high - 1.0 - w
    return w


def _user_frame(exc: BaseException) -> str:
    """`` (at file:line: code)`` for the innermost frame of ``exc`` outside CasADi and here."""
    skip = (os.path.dirname(ca.__file__), os.path.dirname(__file__))
    frames = [
        fr for fr in traceback.extract_tb(exc.__traceback__) if not fr.filename.startswith(skip)
    ]
    if not frames:
        return ""
    fr = frames[-1]
    return f" (at {os.path.basename(fr.filename)}:{fr.lineno}: {fr.line})"


def _rebuild_plant(definition: dict[str, Any], values: dict[str, float]) -> Plant:
    """Unpickle a :class:`Plant` (see :meth:`Plant.__reduce__`)."""
    return Plant(**definition, values=values)
