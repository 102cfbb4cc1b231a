"""A plant written once, symbolically: f(y, y', ..., y^(n), u; p) = 0 (eq 3.1).

:class:`Plant` holds the residual f as CasADi SX expressions and derives from it
everything else: the explicit ODE (f must be affine in y^(n), the mass-matrix form of
mechanical plants), the state (y, y', ..., y^(n-1)), the exact inverse
u = phi(y, ..., y^(n)) of eq 3.8 (:meth:`Plant.inverse`), the invertibility check of
§3.3, and a python-control system (:meth:`Plant.to_iosys`).

Layouts used throughout the package (q outputs, order n):

* a *derivative array* ``D`` has shape ``(q, n + 1)``: ``D[j, i]`` is the i-th
  derivative of output j (the layout of :class:`~nimc_toolbox.filters.DiscreteFilter`'s
  output); batches have shape ``(n_samples, q, n + 1)``;
* a *state* ``x`` has shape ``(q * n,)``, derivative level by level:
  ``(y_1 .. y_q, y'_1 .. y'_q, ..., y^(n-1)_1 .. y^(n-1)_q)``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_float_array, check_finite_scalar, check_int
from ..exceptions import InvalidParameterError, NotInvertibleError, NumericalError, ShapeError
from .pyfunc import python_function

__all__ = ["SINGULAR_TOLERANCE", "Parameter", "Plant", "PlantInverse", "Residual"]

SINGULAR_TOLERANCE = 1e-12
"""df/du counts as singular where |det df/du| / |det df/dy^(n)| < SINGULAR_TOLERANCE**q."""

Residual = Callable[[list[ca.SX], ca.SX, SimpleNamespace], ca.SX]
"""``residual(d, u, p) -> f``: ``d[i]`` is the i-th derivative of the outputs (SX of
length q), ``u`` the inputs (SX of length q), ``p`` the parameters by name."""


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

    def check(self, name: str, value: Any) -> float:
        """Return ``value`` as a float, or raise naming ``name`` if it is not allowed."""
        v = check_finite_scalar(value, name)
        unit = f" {self.unit}" if self.unit else ""
        if self.domain == "positive" and not v > 0.0:
            raise InvalidParameterError(f"{name} must be > 0{unit} ({self.description}), got {v!r}")
        if self.domain == "nonnegative" and not v >= 0.0:
            raise InvalidParameterError(
                f"{name} must be >= 0{unit} ({self.description}), got {v!r}"
            )
        return v


class Plant:
    """A square nonlinear plant f(y, y', ..., y^(n), u; p) = 0 with q outputs and q inputs.

    Parameters
    ----------
    residual : callable
        ``residual(d, u, p)`` returning the q residuals as CasADi SX (see
        :data:`Residual`). It must be affine in the highest derivative ``d[n]``.
    order : int
        Order n >= 1 (highest output derivative).
    outputs, inputs : sequence of str
        Names of the q outputs and q inputs.
    parameters : mapping of str to Parameter or float
        Parameters with their defaults (a bare float is a positive parameter).
    name : str, default "plant"
    values : mapping of str to float, optional
        Values overriding the defaults (checked like :meth:`with_parameters`).

    Examples
    --------
    A Duffing oscillator in three lines:

    >>> duffing = Plant(
    ...     lambda d, u, p: d[2] + p.c * d[1] + p.k * d[0] + p.alpha * d[0] ** 3 - u,
    ...     order=2, outputs=["x"], inputs=["F"],
    ...     parameters={"c": 0.2, "k": 1.0, "alpha": Parameter(0.5, domain="real")})
    >>> float(duffing.inverse()([[1.0, 0.0, 0.0]])[0])   # force holding x = 1 at rest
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
    ) -> None:
        self.name = str(name)
        self.order = n = check_int(order, "order", minimum=1)
        self.outputs = tuple(str(s) for s in outputs)
        self.inputs = tuple(str(s) for s in inputs)
        q = self.n_outputs = len(self.outputs)
        if q == 0:
            raise InvalidParameterError("outputs must name at least one output")
        if len(self.inputs) != q:
            raise InvalidParameterError(
                f"the plant must be square: {q} outputs {list(self.outputs)} but "
                f"{len(self.inputs)} inputs {list(self.inputs)}"
            )
        self.parameters = {
            k: v if isinstance(v, Parameter) else Parameter(float(v)) for k, v in parameters.items()
        }
        self._names = tuple(self.parameters)
        self._values = {k: p.check(k, p.value) for k, p in self.parameters.items()}
        self._d = [ca.SX.sym(f"d{i}", q) for i in range(n + 1)]
        self._u = ca.SX.sym("u", q)
        self._p = ca.SX.sym("p", len(self._names))
        ns = SimpleNamespace(**{k: self._p[i] for i, k in enumerate(self._names)})
        d_args = [di[0] if q == 1 else di for di in self._d]
        u_arg = self._u[0] if q == 1 else self._u
        f = ca.SX(residual(d_args, u_arg, ns))
        if f.numel() != q:
            raise InvalidParameterError(
                f"residual must return {q} expressions (one per output), got shape {f.shape}"
            )
        self._f = ca.densify(ca.reshape(f, q, 1))
        self._derive_ode()
        self._inverse: PlantInverse | None = None
        if values:
            self._set_values(values)

    # ------------------------------------------------------------------ derivation
    def _derive_ode(self) -> None:
        n, q, f, top = self.order, self.n_outputs, self._f, self._d[self.order]
        if not ca.depends_on(f, top):
            raise InvalidParameterError(
                f"residual does not contain the order-{n} derivative of the outputs; "
                "is order right?"
            )
        jn = ca.jacobian(f, top)
        if ca.depends_on(jn, top):
            raise InvalidParameterError(
                "residual must be affine in the highest derivative y^(n) "
                "(mass-matrix form M(.) y^(n) + h(.) = 0)"
            )
        if ca.sprank(jn) < q:
            raise InvalidParameterError(
                "residual does not determine every output's highest derivative "
                "(its Jacobian in y^(n) is structurally singular)"
            )
        f0 = ca.substitute(f, top, ca.DM.zeros(q))
        y_top = -f0 / jn if q == 1 else ca.solve(jn, -f0)
        x = ca.vertcat(*self._d[:n])
        self._x = x
        xdot = ca.vertcat(*self._d[1:n], y_top)
        self.ode_function = ca.Function(
            f"{self.name}_ode", [x, self._u, self._p], [ca.densify(xdot)], ["x", "u", "p"], ["xdot"]
        )
        """CasADi Function ``(x, u, p) -> dx/dt`` of the explicit ODE."""
        self.residual_function = ca.Function(
            f"{self.name}_f",
            [ca.vertcat(*self._d), self._u, self._p],
            [self._f],
            ["d", "u", "p"],
            ["f"],
        )
        """CasADi Function ``(d, u, p) -> f`` with ``d`` the derivatives level by level."""
        self._ode_py = python_function(self.ode_function)

    # ------------------------------------------------------------------ parameters
    @property
    def values(self) -> dict[str, float]:
        """Current parameter values by name."""
        return dict(self._values)

    @property
    def p(self) -> np.ndarray:
        """Parameter vector in declaration order, shape (n_parameters,)."""
        return np.array([self._values[k] for k in self._names])

    def _set_values(self, values: Mapping[str, float]) -> None:
        unknown = sorted(set(values) - set(self._names))
        if unknown:
            raise InvalidParameterError(
                f"unknown parameter(s) {unknown} for {self.name}; its parameters are "
                f"{list(self._names)}"
            )
        for k, v in values.items():
            self._values[k] = self.parameters[k].check(k, v)

    def with_parameters(self, **values: float) -> Plant:
        """A copy of this plant with some parameter values changed (checked by name and range)."""
        other = copy.copy(self)
        other._values = dict(self._values)
        other._set_values(values)
        other._inverse = None
        return other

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

        Returns
        -------
        numpy.ndarray of shape (q,) or (n_samples, q)
        """
        cols, single = self._derivative_columns(D)
        u = as_float_array(u, "u")
        uc = u.reshape(-1, self.n_outputs).T
        out = np.asarray(self.residual_function(cols, uc, self.p))
        return out[:, 0] if single else out.T

    def _derivative_columns(self, D: ArrayLike) -> tuple[np.ndarray, bool]:
        """Derivative array(s) as CasADi columns (level-major), and whether it was one."""
        D = as_float_array(D, "D")
        q, n = self.n_outputs, self.order
        if D.shape == (q, n + 1):
            return D.T.reshape(-1, 1), True
        if D.ndim == 3 and D.shape[1:] == (q, n + 1):
            return D.transpose(0, 2, 1).reshape(D.shape[0], -1).T, False
        raise ShapeError(
            f"D must have shape ({q}, {n + 1}) or (n_samples, {q}, {n + 1}): "
            f"rows are outputs {list(self.outputs)}, columns the derivatives 0..{n}; got {D.shape}"
        )

    # ------------------------------------------------------------------ inverse
    def inverse(self) -> PlantInverse:
        """The exact inverse u = phi(y, y', ..., y^(n)) of eq 3.8, derived symbolically.

        Raises
        ------
        NotInvertibleError
            If an input does not appear in f, or df/du is structurally singular.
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
        vals = ", ".join(f"{k}={v:g}" for k, v in self._values.items())
        return (
            f"Plant({self.name!r}, order={self.order}, outputs={list(self.outputs)}, "
            f"inputs={list(self.inputs)}, {vals})"
        )


class PlantInverse:
    """The exact inverse u = phi(y, y', ..., y^(n)) (eq 3.8, 3.13) of a :class:`Plant`.

    When f is affine in u (detected symbolically) phi is the solution of the linear
    system ``(df/du) u = -f(., u = 0)``, evaluated on the fast path (straight-line
    Python, about 1-3 µs) for one point and by CasADi for batches. Otherwise phi is a
    CasADi Newton root-finder started from that same linearised solution.

    Call it with a derivative array ``D`` of shape ``(q, n + 1)`` (one point) or
    ``(n_samples, q, n + 1)`` (a batch); it returns u of shape ``(q,)`` or
    ``(n_samples, q)``. It raises :class:`~nimc_toolbox.exceptions.NotInvertibleError`
    where df/du is singular (e.g. the inverted pendulum at theta = ±pi/2).
    """

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        f, u = plant._f, plant._u
        for i, name in enumerate(plant.inputs):
            if not ca.depends_on(f, u[i]):
                raise NotInvertibleError(
                    f"input {name!r} does not appear in the residual of {plant.name}: "
                    f"df/d{name} is identically zero, so no inverse u = phi(y, ..., y^(n)) "
                    "exists (implicit function theorem, §3.3)"
                )
        ju = ca.jacobian(f, u)
        if ca.sprank(ju) < plant.n_outputs:
            raise NotInvertibleError(
                f"df/du of {plant.name} is structurally singular (inputs {list(plant.inputs)}): "
                "some outputs cannot be steered independently"
            )
        d = ca.vertcat(*plant._d)
        self._jacobian = ca.Function("dfdu", [d, u, plant._p], [ca.densify(ju)])
        f0 = ca.substitute(f, u, ca.DM.zeros(plant.n_outputs))
        ju0 = ca.substitute(ju, u, ca.DM.zeros(plant.n_outputs))
        linear = -f0 / ju0 if plant.n_outputs == 1 else ca.solve(ju0, -f0)
        # singularity measure |det df/du| / |det df/dy^(n)|: the input's authority over
        # the highest derivative, relative to the inertia it has to move
        jtop = ca.jacobian(f, plant._d[-1])
        self.affine = not ca.depends_on(ju, u)
        """True when f is affine in u and phi is closed-form."""
        if self.affine:
            measure = ca.fabs(ca.det(ju0)) / ca.fabs(ca.det(jtop))
            self.function = ca.Function(
                f"{plant.name}_phi",
                [d, plant._p],
                [ca.densify(linear), measure],
                ["d", "p"],
                ["u", "authority"],
            )
            self._fast = python_function(self.function)
            self._shape = (plant.n_outputs, plant.order + 1)
            self._p_list = plant.p.tolist()
            self._authority_min = SINGULAR_TOLERANCE**plant.n_outputs
        else:
            g = ca.Function("g", [u, ca.vertcat(d, plant._p)], [f])
            solver = ca.rootfinder(f"{plant.name}_newton", "newton", g, {"error_on_fail": True})
            guess = ca.Function("guess", [d, plant._p], [ca.densify(linear)])
            measure = ca.Function(
                "authority", [d, u, plant._p], [ca.fabs(ca.det(ju)) / ca.fabs(ca.det(jtop))]
            )
            dm, pm = ca.MX.sym("d", d.numel()), ca.MX.sym("p", plant._p.numel())
            um = solver(guess(dm, pm), ca.vertcat(dm, pm))
            self.function = ca.Function(
                f"{plant.name}_phi",
                [dm, pm],
                [um, measure(dm, um, pm)],
                ["d", "p"],
                ["u", "authority"],
            )
            self._fast = None

    def __call__(self, D: ArrayLike) -> np.ndarray:
        plant = self.plant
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
            if authority >= self._authority_min and all(map(math.isfinite, u)):
                return np.array(u)
        cols, single = plant._derivative_columns(D)
        p = plant.p
        if single and self._fast is not None:
            try:
                u, (authority,) = self._fast(cols[:, 0].tolist(), p.tolist())
            except NumericalError:
                u, authority = [math.nan] * plant.n_outputs, 0.0
            u, authority = np.array(u), np.array([authority])
        else:
            try:
                u, authority = self.function(cols, p)
            except RuntimeError as exc:  # the Newton root-finder failed
                raise NotInvertibleError(
                    f"{plant.name}: no input solves f = 0 at D = {np.asarray(D).tolist()} ({exc})"
                ) from None
            u, authority = np.asarray(u), np.asarray(authority).ravel()
            u = u[:, 0] if single else u.T
        ok = np.isfinite(u).reshape(authority.size, -1).all(axis=1) & (
            authority >= SINGULAR_TOLERANCE**plant.n_outputs
        )
        if not ok.all():
            self._raise_singular(np.asarray(D, dtype=float), int(np.flatnonzero(~ok)[0]))
        return u

    def jacobian(self, D: ArrayLike, u: ArrayLike) -> np.ndarray:
        """df/du at one point, shape (q, q) (the matrix of eq 3.10)."""
        cols, single = self.plant._derivative_columns(D)
        if not single:
            raise ShapeError("jacobian takes one derivative array of shape (q, n + 1)")
        u = as_float_array(u, "u", shape=(self.plant.n_outputs,))
        return np.asarray(self._jacobian(cols, u, self.plant.p))

    def _raise_singular(self, D: np.ndarray, bad: int) -> None:
        rows = D.reshape(-1, self.plant.n_outputs, self.plant.order + 1)
        raise NotInvertibleError(
            f"df/du of {self.plant.name} is singular at D = {rows[bad].tolist()} "
            f"(sample {bad}): the inputs {list(self.plant.inputs)} have no authority over "
            "the highest derivative there, so no finite input produces it (§3.3)"
        )
