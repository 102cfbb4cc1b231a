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
import itertools
import math
import os
import re
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._validation import (
    as_float_array,
    check_int,
    check_intervals,
    check_names,
    check_real,
)
from ..exceptions import (
    InvalidParameterError,
    NoEquilibriumError,
    NotInvertibleError,
    NumericalError,
    ShapeError,
)
from .pyfunc import python_function

__all__ = [
    "DEFAULT_OPERATING_RANGE",
    "SINGULAR_TOLERANCE",
    "Equilibrium",
    "Parameter",
    "Plant",
    "PlantInverse",
    "Residual",
]

SINGULAR_TOLERANCE = 1e-12
"""df/du counts as singular where |det df/du| / |det df/dy^(n)| < SINGULAR_TOLERANCE**q."""

DEFAULT_OPERATING_RANGE = (-0.5, 0.5)
"""Operating range of every output when a :class:`Plant` is built without one."""

Residual = Callable[[list[ca.SX], ca.SX, SimpleNamespace], ca.SX]
"""``residual(d, u, p) -> f``: ``d[i]`` is the i-th derivative of the outputs (SX of
length q), ``u`` the inputs (SX of length q), ``p`` the parameters by name."""

# CasADi's Newton: failures come back as non-converged or NaN values, which every
# caller checks itself (error_on_fail does not catch NaN iterates); no console noise
_NEWTON_OPTIONS: dict[str, Any] = {
    "error_on_fail": False,
    "max_iter": 50,
    "show_eval_warnings": False,
}
_ROOT_RTOL = 1e-9  # |f| <= _ROOT_RTOL * (1 + max|D| + max|u|) counts as a root


@dataclass(frozen=True)
class Parameter:
    """A named plant parameter with its unit and the values that make physical sense.

    Attributes
    ----------
    value : float
        Default value.
    unit : str
        Unit, e.g. ``"kg"``.
    description : str
    domain : {"positive", "nonnegative", "real"}
        Values accepted by :meth:`Plant.with_parameters`.
    """

    value: float
    unit: str = ""
    description: str = ""
    domain: Literal["positive", "nonnegative", "real"] = "positive"

    def __post_init__(self) -> None:
        if self.domain not in ("positive", "nonnegative", "real"):
            raise InvalidParameterError(
                f"domain must be 'positive', 'nonnegative' or 'real', got {self.domain!r}"
            )

    def check(self, name: str, value: Any) -> float:
        """Return ``value`` as a float, or raise naming ``name`` if it is not allowed.

        Booleans and strings are refused, NaN and infinity raise
        :class:`~nimc_toolbox.exceptions.NonFiniteError`.

        Parameters
        ----------
        name : str
            The parameter's name, used in error messages.
        value : int or float
            The proposed value.

        Returns
        -------
        float

        Raises
        ------
        InvalidParameterError
            If ``value`` is not a real number or lies outside :attr:`domain`.
        NonFiniteError
            For NaN or infinity.
        """
        v = check_real(value, name)
        unit = f" {self.unit}" if self.unit else ""
        if self.domain == "positive" and not v > 0.0:
            raise InvalidParameterError(f"{name} must be > 0{unit} ({self.description}), got {v!r}")
        if self.domain == "nonnegative" and not v >= 0.0:
            raise InvalidParameterError(
                f"{name} must be >= 0{unit} ({self.description}), got {v!r}"
            )
        return v


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """A steady state of a plant: the constant input that holds a constant output.

    Returned by :meth:`Plant.equilibrium`; the arrays are read-only.

    Attributes
    ----------
    x : numpy.ndarray of shape (n_states,)
        The state (y, 0, ..., 0): every derivative of the outputs is zero.
    u : numpy.ndarray of shape (n_inputs,)
        The input, inside the plant's ``input_range``.
    y : numpy.ndarray of shape (n_outputs,)
        The output.
    """

    x: np.ndarray
    u: np.ndarray
    y: np.ndarray


def _identifier(text: str) -> str:
    """``text`` as a name CasADi accepts for a Function.

    CasADi wants a letter, then letters, digits and single underscores, and not
    ``null``, ``jac`` or ``hess``; everything else becomes one ``_``.
    """
    out = re.sub(r"_+", "_", re.sub(r"[^0-9A-Za-z_]", "_", text)).strip("_")
    out = out if out[:1].isalpha() else f"plant_{out}".rstrip("_")
    return f"{out}_plant" if out in ("null", "jac", "hess") else out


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
    ) -> None:
        if not isinstance(name, str) or not name.strip():
            raise InvalidParameterError(
                f"name must be a non-empty string, got {name!r} ({type(name).__name__})"
            )
        self.name = name
        self._cname = _identifier(name)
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
        if len(self.inputs) != q:
            raise InvalidParameterError(
                f"the plant must be square: {q} outputs {list(self.outputs)} but "
                f"{len(self.inputs)} inputs {list(self.inputs)}"
            )
        self.parameters = _check_parameters(parameters)
        self._names = tuple(self.parameters)
        self._values = {k: p.check(k, p.value) for k, p in self.parameters.items()}
        if values is not None and not isinstance(values, Mapping):
            raise InvalidParameterError(
                f"values must be a mapping of parameter name to value, got {values!r}"
            )
        if values:
            self._set_values(values)
        self._operating_range_given = operating_range is not None
        self._operating_range = check_intervals(
            DEFAULT_OPERATING_RANGE if operating_range is None else operating_range,
            "operating_range",
            self.outputs,
            finite=True,
        )
        self._input_range_given = input_range is not None
        self._input_range = check_intervals(
            (-math.inf, math.inf) if input_range is None else input_range,
            "input_range",
            self.inputs,
            finite=False,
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
        self._rest: _RestSolver | None = None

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
        cols, single = _derivative_columns(self, D)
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
        yv = _point(y, "y", q)
        first = None if u0 is None else _point(u0, "u0", q)
        if self._rest is None:
            self._rest = _RestSolver(self)
        rest = self._rest
        if rest.problem is not None:
            raise NoEquilibriumError(
                f"{self.name} has no equilibrium at y = {yv.tolist()}: {rest.problem}"
            )
        starts = _start_candidates(self._input_range, first)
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
        return Equilibrium(x=_frozen(x), u=_frozen(u[:, 0]), y=_frozen(yv))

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
            parts.append(f"operating_range={_format_ranges(self.outputs, self._operating_range)}")
        if self._input_range_given:
            parts.append(f"input_range={_format_ranges(self.inputs, self._input_range)}")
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


def _check_parameters(parameters: Any) -> dict[str, Parameter]:
    if not isinstance(parameters, Mapping):
        raise InvalidParameterError(
            f"parameters must be a mapping of name to Parameter or float, got {parameters!r}"
        )
    out = {}
    for k, v in parameters.items():
        if not isinstance(k, str) or not k.strip():
            raise InvalidParameterError(f"parameter names must be non-empty strings, got {k!r}")
        if isinstance(v, Parameter):
            out[k] = v
        else:
            out[k] = Parameter(check_real(v, k))
    return out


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


def _format_ranges(labels: tuple[str, ...], ranges: tuple[tuple[float, float], ...]) -> str:
    pairs = (f"{k!r}: ({lo:g}, {hi:g})" for k, (lo, hi) in zip(labels, ranges, strict=True))
    return "{" + ", ".join(pairs) + "}"


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _point(value: ArrayLike, name: str, q: int) -> np.ndarray:
    """One vector of length q (a scalar when q = 1), finite."""
    arr = as_float_array(value, name)
    if arr.shape == () and q == 1:
        arr = arr.reshape(1)
    if arr.shape != (q,):
        raise ShapeError(f"{name} must have shape ({q},), got {arr.shape}")
    return arr


def _derivative_columns(plant: Plant, D: ArrayLike) -> tuple[np.ndarray, bool]:
    """Derivative array(s) as CasADi columns (level-major), and whether it was one."""
    D = as_float_array(D, "D")
    q, n = plant.n_outputs, plant.order
    if D.shape == (q, n + 1):
        return D.T.reshape(-1, 1), True
    if D.ndim == 3 and D.shape[1:] == (q, n + 1):
        return D.transpose(0, 2, 1).reshape(D.shape[0], -1).T, False
    raise ShapeError(
        f"D must have shape ({q}, {n + 1}) or (n_samples, {q}, {n + 1}): "
        f"rows are outputs {list(plant.outputs)}, columns the derivatives 0..{n}; got {D.shape}"
    )


def _default_start(input_range: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Per input: the middle of its range if finite, else 0 moved into the range."""
    return np.array(
        [
            0.5 * (lo + hi) if math.isfinite(lo) and math.isfinite(hi) else min(max(0.0, lo), hi)
            for lo, hi in input_range
        ]
    )


def _start_candidates(
    input_range: tuple[tuple[float, float], ...], first: np.ndarray | None = None
) -> np.ndarray:
    """Newton starts, most preferred first: shape (n_starts, q).

    ``first`` (or the default start), then per input a spread inside its range
    (fractions of a finite range, offsets of 0.1 .. 1000 from a single finite bound,
    ±0.1 .. ±1000 otherwise); for several inputs the product of the first four per
    input, then the remaining ones side by side.
    """
    per = []
    for j, (lo, hi) in enumerate(input_range):
        c = [float(_default_start(input_range)[j])]
        if math.isfinite(lo) and math.isfinite(hi):
            c += [lo + (hi - lo) * t for t in (0.25, 0.75, 0.05, 0.95, 0.0, 1.0)]
        elif math.isfinite(lo):
            c += [lo + t for t in (1.0, 0.1, 10.0, 100.0, 1000.0)]
        elif math.isfinite(hi):
            c += [hi - t for t in (1.0, 0.1, 10.0, 100.0, 1000.0)]
        else:
            c += [s * t for t in (1.0, 0.1, 10.0, 100.0, 1000.0) for s in (1.0, -1.0)]
        per.append(list(dict.fromkeys(c)))
    if len(per) == 1:
        rows = [[v] for v in per[0]]
    else:
        rows = [list(r) for r in itertools.product(*(c[:4] for c in per))]
        longest = max(len(c) for c in per)
        rows += [[c[min(k, len(c) - 1)] for c in per] for k in range(4, longest)]
    out = np.array(rows, dtype=float)
    if first is not None:
        out = np.vstack([first[None, :], out])
    return out


def _in_range(U: np.ndarray, input_range: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Columns of U (q, m) inside the ranges (with a round-off margin): shape (m,)."""
    lo, hi = np.array(input_range).T
    slack_lo = 1e-10 * (1.0 + np.where(np.isfinite(lo), np.abs(lo), 0.0))
    slack_hi = 1e-10 * (1.0 + np.where(np.isfinite(hi), np.abs(hi), 0.0))
    with np.errstate(invalid="ignore"):
        inside = (U >= (lo - slack_lo)[:, None]) & (U <= (hi + slack_hi)[:, None])
    return inside.all(axis=0)


def _screen(f: ca.SX, u: ca.SX, args: list[ca.SX]) -> ca.Function:
    """``args -> (|det df/du|, f)``: where a Newton start is worth trying.

    Starting CasADi's Newton where df/du is singular (u = 0 for an input that enters
    squared) fails slowly (milliseconds per start), so such starts are skipped.
    """
    return ca.Function("screen", args, [ca.fabs(ca.det(ca.jacobian(f, u))), f])


def _regular(screened: Sequence[Any]) -> np.ndarray:
    """Columns where the screened |det df/du| is nonzero and everything is finite."""
    det, f = (np.asarray(v) for v in screened)
    det = det.reshape(-1)
    with np.errstate(invalid="ignore"):
        return (det > 0.0) & np.isfinite(det) & np.isfinite(f.reshape(-1, det.size)).all(axis=0)


class _Search:
    """Newton from several starts, vectorised over m columns; the first good root wins.

    ``function(u0, *args) -> (u, f, authority)`` and ``screen(u0, *args) ->
    (|det df/du|, f)`` are CasADi Functions; ``columns`` are the per-column arguments
    (arrays with m columns), ``fixed`` the shared ones. A root is good when u is finite,
    |f| is at round-off level, u lies inside ``input_range`` and the authority reaches
    ``threshold``.
    """

    def __init__(
        self,
        function: ca.Function,
        screen: ca.Function,
        columns: list[np.ndarray],
        fixed: list[np.ndarray],
        input_range: tuple[tuple[float, float], ...],
        threshold: float,
    ) -> None:
        self.function, self.screen = function, screen
        self.columns, self.fixed = columns, fixed
        self.input_range, self.threshold = input_range, threshold
        q, m = len(input_range), columns[0].shape[1]
        self.scale = np.max([np.abs(c).max(axis=0) for c in columns], axis=0)
        self.U = np.full((q, m), np.nan)
        self.done = np.zeros(m, dtype=bool)
        self.outside: list[np.ndarray | None] = [None] * m
        self.singular: list[tuple[np.ndarray, float] | None] = [None] * m
        self.best = np.full(m, np.inf)
        self.starts = 0

    def todo(self) -> np.ndarray:
        return np.flatnonzero(~self.done)

    def attempt(self, G: np.ndarray, idx: np.ndarray) -> None:
        """Newton from the columns of G (q, len(idx)) for the columns ``idx``."""
        if idx.size == 0:
            return
        self.starts += 1
        args = [c[:, idx] for c in self.columns]
        keep = _regular(self.screen(G, *args, *self.fixed))
        if not keep.any():
            return
        idx, G, args = idx[keep], G[:, keep], [a[:, keep] for a in args]
        us, fs, auth = self.function(G, *args, *self.fixed)
        q = self.U.shape[0]
        us, fs = np.asarray(us).reshape(q, -1), np.asarray(fs).reshape(q, -1)
        auth = np.asarray(auth).ravel()
        with np.errstate(invalid="ignore"):
            size = np.abs(fs).max(axis=0)
            tol = _ROOT_RTOL * (1.0 + self.scale[idx] + np.abs(us).max(axis=0))
            root = np.isfinite(us).all(axis=0) & (size <= tol)
            regular = auth >= self.threshold
        inside = _in_range(us, self.input_range)
        ok = root & inside & regular
        self.best[idx] = np.minimum(self.best[idx], np.where(np.isfinite(size), size, np.inf))
        for k, i in enumerate(idx):
            if root[k] and not inside[k] and self.outside[i] is None:
                self.outside[i] = us[:, k].copy()
            elif root[k] and inside[k] and not regular[k] and self.singular[i] is None:
                self.singular[i] = (us[:, k].copy(), float(auth[k]))
        self.U[:, idx[ok]] = us[:, ok]
        self.done[idx[ok]] = True

    def report(self, i: int) -> str:
        """What the search found for column i, for an error message."""
        text = f"Newton from {self.starts} start(s)"
        if self.singular[i] is not None:
            u, a = self.singular[i]
            return (
                f"{text} found only roots where the inputs have no authority, e.g. "
                f"u = {u.tolist()} with |det df/du| / |det df/dy^(n)| = {a:.3g} below the "
                f"threshold {self.threshold:g}"
            )
        if self.outside[i] is not None:
            return f"{text} found only roots outside it, e.g. u = {self.outside[i].tolist()}"
        return f"{text} found no root; the smallest |f| reached was {self.best[i]:.3g}"


class _RestSolver:
    """Newton on f(y, 0, ..., 0, u) = 0 for u, vectorised over columns of y."""

    def __init__(self, plant: Plant) -> None:
        q, n = plant.n_outputs, plant.order
        d, u, p = plant.derivative_symbols, plant.input_symbol, plant.parameter_symbol
        y = ca.SX.sym("y", q)
        rest = ca.vertcat(y, ca.DM.zeros(q * n))
        f_rest = ca.substitute(plant.residual_expression, ca.vertcat(*d), rest)
        self.problem: str | None = None
        self.threshold = SINGULAR_TOLERANCE**q
        if not ca.depends_on(f_rest, u):
            self.problem = (
                f"at rest (every derivative of the outputs zero) its residual does not "
                f"depend on the inputs {list(plant.inputs)}, so no constant input holds "
                "the outputs"
            )
            return
        ju = ca.jacobian(f_rest, u)
        if ca.sprank(ju) < q:
            self.problem = (
                f"at rest df/du is structurally singular (inputs {list(plant.inputs)}): "
                "not every input acts on the plant at rest, so the steady input is not "
                "determined"
            )
            return
        jtop = ca.substitute(ca.jacobian(plant.residual_expression, d[-1]), ca.vertcat(*d), rest)
        yp = ca.vertcat(y, p)
        g = ca.Function("g", [u, yp], [f_rest])
        measure = ca.Function("authority", [u, yp], [ca.fabs(ca.det(ju)) / ca.fabs(ca.det(jtop))])
        self.solver = ca.rootfinder(f"{plant.casadi_name}_rest", "newton", g, _NEWTON_OPTIONS)
        u0m, ypm = ca.MX.sym("u0", q), ca.MX.sym("yp", q + p.numel())
        us = self.solver(u0m, ypm)
        self.function = ca.Function("rest_newton", [u0m, ypm], [us, g(us, ypm), measure(us, ypm)])
        self.screen = _screen(f_rest, u, [u, yp])

    def search(
        self,
        Y: np.ndarray,
        p: np.ndarray,
        starts: np.ndarray,
        input_range: tuple[tuple[float, float], ...],
    ) -> _Search:
        """Steady inputs for the outputs Y of shape (q, m).

        Each column takes the first start (row of ``starts``) whose root is good (see
        :class:`_Search`).
        """
        m = Y.shape[1]
        YP = np.vstack([Y, np.tile(p[:, None], (1, m))])
        found = _Search(self.function, self.screen, [YP], [], input_range, self.threshold)
        for s in starts:
            idx = found.todo()
            if idx.size == 0:
                break
            found.attempt(np.tile(s[:, None], (1, idx.size)), idx)
        return found


def _rebuild_plant(definition: dict[str, Any], values: dict[str, float]) -> Plant:
    """Unpickle a :class:`Plant` (see :meth:`Plant.__reduce__`)."""
    return Plant(**definition, values=values)


class PlantInverse:
    """The exact inverse u = phi(y, y', ..., y^(n)) (eq 3.8, 3.13) of a :class:`Plant`.

    When f is affine in u (detected symbolically) phi is the solution of the linear
    system ``(df/du) u = -f(., u = 0)``, evaluated on the fast path (straight-line
    Python, about 1-3 µs) for one point and by CasADi for batches; its root is unique,
    so the plant's ``input_range`` has no branch to choose and is not applied.

    Otherwise phi is CasADi's Newton root-finder. For one point it starts from the
    previous call's solution, then from the equilibrium input at the point's outputs
    (:meth:`Plant.equilibrium`), then from a fixed list of other starts; for a batch
    every sample starts from the equilibrium input at its own outputs (so the result
    does not depend on earlier calls), then from the other starts. The first root
    inside the plant's ``input_range`` is taken, which picks the physical branch of an
    input that enters squared (u >= 0) or through a saturation.

    Call it with a derivative array ``D`` of shape ``(q, n + 1)`` (one point) or
    ``(n_samples, q, n + 1)`` (a batch); it returns u of shape ``(q,)`` or
    ``(n_samples, q)``. It raises :class:`~nimc_toolbox.exceptions.NotInvertibleError`
    where df/du is singular (the authority |det df/du| / |det df/dy^(n)| is below
    ``SINGULAR_TOLERANCE**q``, e.g. the inverted pendulum at theta = ±pi/2), or where
    no input inside ``input_range`` solves f = 0.

    Parameters
    ----------
    plant : Plant
        The plant to invert (usually reached as :attr:`Plant.inverse`).

    Attributes
    ----------
    plant : Plant
        The inverted plant.
    function : casadi.Function
        ``(d, p) -> (u, authority)``. For the root-finding inverse this is the
        single-start form: Newton started from the equilibrium input found by Newton
        from the default start; calling the object adds the other starts and the range.
    affine : bool
        True when f is affine in u and phi is closed-form.
    threshold : float
        The authority below which a call raises
        :class:`~nimc_toolbox.exceptions.NotInvertibleError` (default
        ``SINGULAR_TOLERANCE**q``; :class:`~nimc_toolbox.controllers.ExactInverse` raises
        it relative to the plant's authority over its operating range).

    Raises
    ------
    NotInvertibleError
        If df/du is structurally singular (some outputs cannot be steered independently).
    """

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        f, u, p = plant.residual_expression, plant.input_symbol, plant.parameter_symbol
        levels = plant.derivative_symbols
        q = plant.n_outputs
        ju = ca.jacobian(f, u)
        self.threshold = SINGULAR_TOLERANCE**q
        if ca.sprank(ju) < q:
            raise NotInvertibleError(
                f"df/du of {plant.name} is structurally singular (inputs {list(plant.inputs)}): "
                "the authority |det df/du| / |det df/dy^(n)| is identically 0, below the "
                f"threshold {self.threshold:g} at every point; some outputs cannot be "
                "steered independently"
            )
        d = ca.vertcat(*levels)
        self._jacobian = ca.Function("dfdu", [d, u, p], [ca.densify(ju)])
        # singularity measure |det df/du| / |det df/dy^(n)|: the input's authority over
        # the highest derivative, relative to the inertia it has to move
        jtop = ca.jacobian(f, levels[-1])
        self.affine = not ca.depends_on(ju, u)
        """True when f is affine in u and phi is closed-form."""
        name = plant.casadi_name
        if self.affine:
            f0 = ca.substitute(f, u, ca.DM.zeros(q))
            ju0 = ca.substitute(ju, u, ca.DM.zeros(q))
            linear = -f0 / ju0 if q == 1 else ca.solve(ju0, -f0)
            measure = ca.fabs(ca.det(ju0)) / ca.fabs(ca.det(jtop))
            self.function = ca.Function(
                f"{name}_phi",
                [d, p],
                [ca.densify(linear), measure],
                ["d", "p"],
                ["u", "authority"],
            )
            self._fast = python_function(self.function)
            self._shape = (q, plant.order + 1)
            self._p_list = plant.p.tolist()
        else:
            g = ca.Function("g", [u, ca.vertcat(d, p)], [f])
            solver = ca.rootfinder(f"{name}_newton", "newton", g, _NEWTON_OPTIONS)
            measure = ca.Function(
                "authority", [d, u, p], [ca.fabs(ca.det(ju)) / ca.fabs(ca.det(jtop))]
            )
            u0m, dm, pm = ca.MX.sym("u0", q), ca.MX.sym("d", d.numel()), ca.MX.sym("p", p.numel())
            dp = ca.vertcat(dm, pm)
            um = solver(u0m, dp)
            self._newton = ca.Function(
                "phi_from", [u0m, dm, pm], [um, g(um, dp), measure(dm, um, pm)]
            )
            self._screen = _screen(f, u, [u, d, p])
            self._rest = _RestSolver(plant)
            start = ca.DM(_default_start(plant.input_range))
            if self._rest.problem is None:
                start = self._rest.solver(start, ca.vertcat(dm[:q], pm))
            u_single = solver(start, dp)
            self.function = ca.Function(
                f"{name}_phi",
                [dm, pm],
                [u_single, measure(dm, u_single, pm)],
                ["d", "p"],
                ["u", "authority"],
            )
            self._fast = None
            self._last: np.ndarray | None = None

    def __call__(self, D: ArrayLike) -> np.ndarray:
        """Compute u = phi(D) for one derivative array or a batch.

        Parameters
        ----------
        D : array_like of shape (q, n + 1) or (n_samples, q, n + 1)
            Derivative array(s): row j is (y_j, y_j', ..., y_j^(n)).

        Returns
        -------
        numpy.ndarray of shape (q,) or (n_samples, q)

        Raises
        ------
        NotInvertibleError
            Where df/du is singular or (root-finding inverse) no input inside the plant's
            ``input_range`` solves f = 0.
        ShapeError, NonFiniteError
            For a ``D`` of the wrong shape or not finite.
        """
        plant = self.plant
        if not self.affine:
            return self._solve(D)
        if (
            self._fast is not None
            and isinstance(D, np.ndarray)
            and D.shape == self._shape
            and D.dtype == np.float64
        ):  # the loop's path: one point, already an array; finiteness is checked below
            try:
                u, (authority,) = self._fast(D.T.ravel().tolist(), self._p_list)
            except NumericalError:
                u, authority = [math.nan], 0.0
            if authority >= self.threshold and all(map(math.isfinite, u)):
                return np.array(u)
        cols, single = _derivative_columns(plant, D)
        p = plant.p
        fast = None
        if single:
            try:
                fast = self._fast(cols[:, 0].tolist(), p.tolist())
            except NumericalError:  # CasADi below returns the inf/NaN and the authority
                pass
        if fast is not None:
            u, authority = np.array(fast[0]), np.array(fast[1])
        else:
            u, authority = self.function(cols, p)
            u, authority = np.asarray(u).T, np.asarray(authority).ravel()
            u = u[0] if single else u
        self._check(D, u.reshape(authority.size, -1), authority)
        return u

    def _solve(self, D: ArrayLike) -> np.ndarray:
        """The root-finding inverse (see the class docstring for the starts)."""
        plant = self.plant
        cols, single = _derivative_columns(plant, D)
        q = plant.n_outputs
        p, ranges = plant.p, plant.input_range
        if single and self._last is not None:
            u = self._warm(cols, p)
            if u is not None:
                return u
        search = _Search(self._newton, self._screen, [cols], [p], ranges, self.threshold)
        if single and self._last is not None:
            search.attempt(self._last[:, None], np.array([0]))
        idx = search.todo()
        if idx.size and self._rest.problem is None:
            rest = self._rest.search(cols[:q, idx], p, _start_candidates(ranges), ranges)
            search.attempt(rest.U[:, rest.done], idx[rest.done])
        for s in _start_candidates(ranges):
            idx = search.todo()
            if idx.size == 0:
                break
            search.attempt(np.tile(s[:, None], (1, idx.size)), idx)
        if not search.done.all():
            bad = int(search.todo()[0])
            rows = np.asarray(D, dtype=float).reshape(-1, q, plant.order + 1)
            if search.singular[bad] is not None:
                u_bad, authority = search.singular[bad]
                self._raise_singular(rows, bad, authority, u_bad)
            raise NotInvertibleError(
                f"{plant.name}: no input {list(plant.inputs)} in input_range "
                f"{list(ranges)} solves f = 0 at D = {rows[bad].tolist()} (sample {bad}): "
                f"{search.report(bad)}"
            )
        self._last = search.U[:, -1].copy()
        return search.U[:, 0].copy() if single else search.U.T.copy()

    def _warm(self, cols: np.ndarray, p: np.ndarray) -> np.ndarray | None:
        """One point from the last solution: the loop's path (one CasADi call)."""
        us, fs, auth = self._newton(self._last, cols, p)
        u, f = np.asarray(us).ravel(), np.asarray(fs).ravel()
        scale = max(float(np.abs(cols).max()), float(np.abs(u).max()))
        if (
            np.isfinite(u).all()
            and float(np.abs(f).max()) <= _ROOT_RTOL * (1.0 + scale)
            and float(auth) >= self.threshold
            and _in_range(u[:, None], self.plant.input_range)[0]
        ):
            self._last = u
            return u.copy()
        return None

    def _check(self, D: ArrayLike, u: np.ndarray, authority: np.ndarray) -> None:
        """Raise at the first sample whose u is not finite or whose authority is too low."""
        ok = np.isfinite(u).all(axis=1) & (authority >= self.threshold)
        if not ok.all():
            bad = int(np.flatnonzero(~ok)[0])
            self._raise_singular(np.asarray(D, dtype=float), bad, float(authority[bad]), u[bad])

    def jacobian(self, D: ArrayLike, u: ArrayLike) -> np.ndarray:
        """df/du at one point (the matrix of eq 3.10).

        Parameters
        ----------
        D : array_like of shape (q, n + 1)
            Derivative array of the outputs, [y, y', ..., y^(n)] per row.
        u : array_like of shape (q,)
            The input.

        Returns
        -------
        numpy.ndarray of shape (q, q)

        Raises
        ------
        ShapeError
            If ``D`` is a batch or ``u`` has the wrong shape.
        """
        cols, single = _derivative_columns(self.plant, D)
        if not single:
            raise ShapeError("jacobian takes one derivative array of shape (q, n + 1)")
        u = as_float_array(u, "u", shape=(self.plant.n_outputs,))
        return np.asarray(self._jacobian(cols, u, self.plant.p))

    def _raise_singular(self, D: np.ndarray, bad: int, authority: float, u: np.ndarray) -> None:
        plant = self.plant
        rows = D.reshape(-1, plant.n_outputs, plant.order + 1)
        default = SINGULAR_TOLERANCE**plant.n_outputs
        origin = (
            f" = SINGULAR_TOLERANCE**{plant.n_outputs}"
            if self.threshold == default
            else ", the loss-of-authority threshold"
        )
        measure = (
            f"the authority |det df/du| / |det df/dy^(n)| = {authority:.3g} (threshold "
            f"{self.threshold:g}{origin})"
        )
        if authority >= self.threshold:  # regular, but the residual is not finite there
            raise NotInvertibleError(
                f"u = phi(D) of {plant.name} is not finite at D = {rows[bad].tolist()} "
                f"(sample {bad}): u = {u.tolist()}, {measure}; the residual is not defined "
                "there"
            )
        raise NotInvertibleError(
            f"df/du of {plant.name} is singular at D = {rows[bad].tolist()} "
            f"(sample {bad}): {measure} is below the threshold, so the inputs "
            f"{list(plant.inputs)} have no authority over the highest derivative there and "
            "no finite input produces it (§3.3)"
        )
