"""Plants with internal states: x' = f(x, u; p), y = h(x; p).

:class:`StateSpacePlant` is a :class:`~nimc_toolbox.plants.Plant` (every block that takes
a plant takes it) whose state is the user's ``x`` instead of (y, y', ..., y^(n-1)). Its
:attr:`~StateSpacePlant.order` is its relative degree r (the order of the reference
filter, §3.7), :attr:`~StateSpacePlant.n_states` the dimension of x. What it adds:

* :meth:`~StateSpacePlant.equilibrium` solves f(x, u) = 0, h(x) = y for the full state
  and the input (Newton from several starts; ``input_range`` selects the branch);
* :meth:`~StateSpacePlant.inverse` is the input-output inverse u = phi(x, y^(r)) from the
  Lie derivatives (:mod:`._lie`), evaluated on a state (the internal model's in the
  classic IMC structure, or an estimate);
* :meth:`~StateSpacePlant.zero_dynamics` and :meth:`~StateSpacePlant.zero_dynamics_map`:
  the zeros of the linearisation at equilibria across the operating range; the exact
  inverse refuses a plant whose zeros are not all stable
  (:class:`~nimc_toolbox.exceptions.NonMinimumPhaseError`).

An input-output :class:`~nimc_toolbox.plants.Plant` is the special case x = (y, y', ...,
y^(n-1)), h(x) = x[:q], r = n, no zero dynamics (:func:`as_state_space`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_float_array, check_names
from ..exceptions import (
    InvalidParameterError,
    NoEquilibriumError,
    NonMinimumPhaseError,
    NotInvertibleError,
    ShapeError,
)
from ._lie import ZeroDynamics, linear_zeros, output_derivatives
from ._lie_inverse import LieInverse, input_starts
from ._plant import Equilibrium, Parameter, Plant
from ._pyfunc import python_function
from ._state_space_input import (
    as_column,
    casadi_identifier,
    definition_symbols,
    parameter_definitions,
)
from ._text import check_time_unit

__all__ = ["StateSpacePlant", "from_state_space"]

_NEWTON = {"error_on_fail": False, "max_iter": 100, "show_eval_warnings": False}
_ROOT_RTOL = 1e-9
_GRID = 11
"""Equilibria per output across the operating range for the relative-degree and
zero-dynamics checks."""
_AUTHORITY_FLOOR = 1e-8
"""|det decoupling matrix| below this fraction of its largest value over the operating
range counts as a lost relative degree."""

StateFunction = Callable[[ca.SX, Any, SimpleNamespace], Any]


class StateSpacePlant(Plant):
    """A square plant x' = f(x, u; p), y = h(x; p) with internal states.

    Build it with :meth:`Plant.from_state_space <nimc_toolbox.plants.Plant.from_state_space>`
    (same arguments).

    Parameters
    ----------
    f : callable or casadi.SX
        ``f(x, u, p)`` returning the n state derivatives (``x`` an SX column of n, ``u``
        a scalar SX when q = 1, else a column, ``p`` the parameters by name), or an SX
        expression in the symbols given as ``states`` and ``inputs`` and in symbols named
        like the ``parameters``.
    h : callable or casadi.SX
        ``h(x, p)`` returning the q outputs, or an SX expression (as for ``f``). The
        outputs may not depend on the input (relative degree >= 1).
    states, inputs : sequence of str, or CasADi symbols
        The n state and q input names (or, for the expression form, their SX symbols).
    outputs : sequence of str
        The q output names.
    parameters : mapping of str to Parameter or float, optional
    operating_range : array_like of shape (2,) or (q, 2), optional
        Where the outputs live (default :data:`DEFAULT_OPERATING_RANGE`).
    input_range : array_like of shape (2,) or (q, 2), optional
        Accepted inputs; it selects the branch of :meth:`equilibrium`.
    name : str, default "plant"
    state_guess : array_like of shape (n,), optional
        Where :meth:`equilibrium` starts looking for the state (default zeros). Give it
        for plants with several steady states per output (a reactor): the equilibrium
        nearest to it is the one found first.
    values : mapping of str to float, optional
        Parameter values overriding the defaults.
    time_unit : str, default "s"
        The unit of the plant's time (``"h"``, ``"ms"``): the axes and summaries say it.

    Raises
    ------
    InvalidParameterError
        For an argument of the wrong kind, expressions of the wrong size, an output that
        depends on the input directly, or outputs with different relative degrees.
    NotInvertibleError
        If the input does not reach some output (no derivative up to the n-th contains u).
    """

    def __init__(
        self,
        f: StateFunction | ca.SX,
        h: Callable[[ca.SX, SimpleNamespace], Any] | ca.SX,
        *,
        states: Sequence[str] | ca.SX,
        inputs: Sequence[str] | ca.SX,
        outputs: Sequence[str],
        parameters: Mapping[str, Parameter | float] | None = None,
        operating_range: ArrayLike | None = None,
        input_range: ArrayLike | None = None,
        name: str = "plant",
        state_guess: ArrayLike | None = None,
        values: Mapping[str, float] | None = None,
        time_unit: str = "s",
    ) -> None:
        if not isinstance(name, str) or not name.strip():
            raise InvalidParameterError(f"name must be a non-empty string, got {name!r}")
        self.name = name
        self.time_unit = check_time_unit(time_unit)
        self._cname = casadi_identifier(name)
        self._definition = {
            "f": f,
            "h": h,
            "states": states,
            "inputs": inputs,
            "outputs": outputs,
            "parameters": parameters,
            "operating_range": operating_range,
            "input_range": input_range,
            "name": name,
            "state_guess": state_guess,
            "time_unit": time_unit,
        }
        self._state_names, xs = definition_symbols(states, "states", "state name")
        self.inputs, us = definition_symbols(inputs, "inputs", "input name")
        self.outputs = check_names(outputs, "outputs", what="output name")
        n, q = len(self._state_names), len(self.outputs)
        self.n_outputs = q
        if n == 0 or q == 0:
            raise InvalidParameterError("states and outputs must name at least one each")
        self._init_square_parameters_ranges(
            parameter_definitions(parameters), values, operating_range, input_range
        )
        self._guess = (
            np.zeros(n)
            if state_guess is None
            else as_float_array(state_guess, "state_guess", shape=(n,))
        )
        self._x = ca.SX.sym("x", n) if xs is None else xs
        self._u = ca.SX.sym("u", q) if us is None else us
        self._p = ca.SX.sym("p", len(self._names))
        self._fx, self._hx = self._trace(f, h)
        self._derive()
        self._inverse: LieInverse | None = None
        self._rest = None
        self._equilibria: dict[tuple[float, ...], Equilibrium] = {}

    # ------------------------------------------------------------------ tracing
    def _trace(self, f: Any, h: Any) -> tuple[ca.SX, ca.SX]:
        n, q = len(self._state_names), self.n_outputs
        pnames = self._names
        if isinstance(f, ca.SX) or isinstance(h, ca.SX):
            if not (isinstance(f, ca.SX) and isinstance(h, ca.SX)):
                raise InvalidParameterError(
                    "f and h must both be CasADi expressions or both be callables"
                )
            known = {s.name() for s in ca.symvar(ca.vertcat(self._x, self._u))}
            found = {s.name(): s for s in ca.symvar(ca.vertcat(ca.vec(f), ca.vec(h)))}
            unknown = sorted(set(found) - known - set(pnames))
            if unknown:
                raise InvalidParameterError(
                    f"the expressions of {self.name!r} contain symbols {unknown} that are "
                    f"neither states {list(self._state_names)}, inputs {list(self.inputs)} "
                    f"nor parameters {list(pnames)}"
                )
            old = [found[k] for k in pnames if k in found]
            new = [self._p[pnames.index(k)] for k in pnames if k in found]
            fx = as_column(f, n, "f", self.name)
            hx = as_column(h, q, "h", self.name)
            if old:
                fx = ca.substitute(fx, ca.vertcat(*old), ca.vertcat(*new))
                hx = ca.substitute(hx, ca.vertcat(*old), ca.vertcat(*new))
            return fx, hx
        for arg, fn in (("f", f), ("h", h)):
            if not callable(fn):
                raise InvalidParameterError(
                    f"{arg} must be a callable or a CasADi SX expression, got {type(fn).__name__}"
                )
        ns = SimpleNamespace(**{k: self._p[i] for i, k in enumerate(pnames)})
        u_arg = self._u[0] if q == 1 else self._u
        for arg, call in (("f", lambda: f(self._x, u_arg, ns)), ("h", lambda: h(self._x, ns))):
            try:
                out = call()
            except Exception as exc:  # user code on symbols: say which function failed
                raise InvalidParameterError(
                    f"{arg} of {self.name!r} cannot be evaluated on CasADi symbols: "
                    f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc) else ''}"
                    "; use casadi.sin, casadi.fmax, casadi.if_else, ... instead of math.* "
                    "and Python if on a symbol"
                ) from exc
            if arg == "f":
                fx = as_column(out, n, "f", self.name)
            else:
                hx = as_column(out, q, "h", self.name)
        return fx, hx

    def _derive(self) -> None:
        x, u, p, fx, hx = self._x, self._u, self._p, self._fx, self._hx
        q, n = self.n_outputs, len(self._state_names)
        mine = ca.symvar(ca.vertcat(x, u, p)) if p.numel() else ca.symvar(ca.vertcat(x, u))
        foreign = [
            s.name()
            for s in ca.symvar(ca.vertcat(fx, hx))
            if not any(ca.is_equal(s, m) for m in mine)
        ]
        if foreign:
            raise InvalidParameterError(
                f"f or h of {self.name!r} contain symbols {foreign} that are not the plant's "
                f"states, inputs or parameters"
            )
        for name, expr in (("f", fx), ("h", hx)):
            fn = ca.Function("scan", [x, u, p], [expr])
            for k in range(fn.n_instructions()):
                if fn.instruction_id(k) == ca.OP_CONST and not math.isfinite(
                    float(fn.instruction_constant(k))
                ):
                    raise InvalidParameterError(
                        f"{name} of {self.name!r} contains a NaN or infinite constant (math.* "
                        "or float() of a CasADi symbol?); use casadi.sin, casadi.sqrt, ..."
                    )
        if ca.depends_on(hx, u):
            raise InvalidParameterError(
                f"the outputs h of {self.name!r} depend on the inputs directly (relative "
                "degree 0, a static map): write h(x, p) without u"
            )
        missing = [self.inputs[i] for i in range(q) if not ca.depends_on(fx, u[i])]
        if missing:
            raise NotInvertibleError(
                f"input(s) {missing} do not appear in f of {self.name!r}: they cannot steer it"
            )
        phis, degrees = output_derivatives(hx, fx, x, u, self._negligible)
        lost = [self.outputs[j] for j, r in enumerate(degrees) if r is None]
        if lost:
            raise NotInvertibleError(
                f"the inputs {list(self.inputs)} do not reach output(s) {lost} of "
                f"{self.name!r}: none of their first {n} time derivatives contains u "
                "(infinite relative degree), so no inverse exists"
            )
        if len(set(degrees)) > 1:
            raise InvalidParameterError(
                f"the outputs {list(self.outputs)} of {self.name!r} have relative degrees "
                f"{degrees}; the NIMC filters every output with one order, so they must be "
                "equal (add integrators at the inputs of the faster channels)"
            )
        self.relative_degree = tuple(int(r) for r in degrees)
        """Relative degree of each output (the first time derivative containing u)."""
        r = self.order = self.relative_degree[0]
        self.ode_function = ca.Function(
            f"{self._cname}_ode", [x, u, p], [ca.densify(fx)], ["x", "u", "p"], ["xdot"]
        )
        """CasADi Function ``(x, u, p) -> dx/dt``."""
        self.output_function = ca.Function(
            f"{self._cname}_h", [x, p], [ca.densify(hx)], ["x", "p"], ["y"]
        )
        """CasADi Function ``(x, p) -> y``."""
        xi = ca.vertcat(*[ca.vertcat(*[phis[j][i] for j in range(q)]) for i in range(r)])
        top = ca.vertcat(*[phis[j][r] for j in range(q)])
        self.derivative_function = ca.Function(
            f"{self._cname}_xi", [x, p], [ca.densify(xi)], ["x", "p"], ["xi"]
        )
        """``(x, p) -> (y, y', ..., y^(r-1))`` level by level, shape (q * r,): the output
        derivatives a state implies (L_f^i h, i < r)."""
        self.top_expression = top
        """y^(r) = phi_r(x, u) as SX of shape (q, 1) in :attr:`state_symbol`,
        :attr:`input_symbol`, :attr:`parameter_symbol`."""
        self.top_function = ca.Function(
            f"{self._cname}_top", [x, u, p], [ca.densify(top)], ["x", "u", "p"], ["ydr"]
        )
        """``(x, u, p) -> y^(r)``."""
        self.decoupling_function = ca.Function(
            f"{self._cname}_decoupling",
            [x, u, p],
            [ca.densify(ca.jacobian(top, u))],
            ["x", "u", "p"],
            ["B"],
        )
        """``(x, u, p) -> d y^(r) / du`` (q, q): L_g L_f^(r-1) h for an input-affine f."""
        self._ode_py = python_function(self.ode_function)
        self._h_py = python_function(self.output_function)
        jac = ca.Function(
            "lin",
            [x, u, p],
            [ca.jacobian(fx, x), ca.jacobian(fx, u), ca.jacobian(hx, x)],
        )
        self._linearise = jac

    def _negligible(self, phi: ca.SX) -> bool:
        """Whether phi's dependence on u is round-off (see ``output_derivatives``).

        Probed at fixed points around ``state_guess`` and across the input range: at
        most 1e-10 of phi's sensitivity to the state, scaled by the state's size.
        """
        x, u, p = self._x, self._u, self._p
        fn = ca.Function("probe", [x, u, p], [ca.jacobian(phi, u), ca.jacobian(phi, x)])
        rng = np.random.default_rng(7)
        g = self._guess
        worst = 0.0
        for us in input_starts(self._input_range):
            for _ in range(3):
                xs = g + (1.0 + np.abs(g)) * rng.uniform(-1.0, 1.0, g.size)
                du, dx = (np.abs(np.asarray(m)) for m in fn(xs, us, self.p))
                scale = float((dx * (1.0 + np.abs(xs))).max())
                if not np.isfinite(du).all():
                    return False
                worst = max(worst, float(du.max()) / max(scale, 1e-300))
        return worst <= 1e-10

    # ------------------------------------------------------------------ symbols, signals
    @property
    def state_symbol(self) -> ca.SX:
        """The state symbols, SX of shape (n, 1)."""
        return self._x

    @property
    def n_states(self) -> int:
        """Number of states n (the dimension of x)."""
        return len(self._state_names)

    @property
    def state_names(self) -> tuple[str, ...]:
        """The state names, as given."""
        return self._state_names

    @property
    def n_internal(self) -> int:
        """Dimension of the zero dynamics, n - q r."""
        return self.n_states - self.n_outputs * self.order

    def ode(self, x: ArrayLike, u: ArrayLike) -> np.ndarray:
        """Evaluate dx/dt at one state and input.

        Parameters
        ----------
        x : array_like of shape (n,)
        u : array_like of shape (q,)

        Returns
        -------
        numpy.ndarray of shape (n,)
        """
        x = as_float_array(x, "x", shape=(self.n_states,))
        u = as_float_array(u, "u", shape=(self.n_outputs,))
        return np.array(self._ode_py(x.tolist(), u.tolist(), self.p.tolist())[0])

    def output(self, x: ArrayLike) -> np.ndarray:
        """The outputs h(x) at one state or a batch of states.

        Parameters
        ----------
        x : array_like of shape (n,) or (N, n)

        Returns
        -------
        numpy.ndarray of shape (q,) or (N, q)
        """
        x = as_float_array(x, "x")
        if x.shape == (self.n_states,):
            return np.array(self._h_py(x.tolist(), self.p.tolist())[0])
        if x.ndim == 2 and x.shape[1] == self.n_states:
            return np.asarray(self.output_function(x.T, self.p)).T.reshape(x.shape[0], -1)
        raise ShapeError(
            f"x must have shape ({self.n_states},) or (N, {self.n_states}), got {x.shape}"
        )

    def _no_residual(self, what: str) -> InvalidParameterError:
        return InvalidParameterError(
            f"{self.name!r} is a state-space plant: it has no input-output residual "
            f"f(y, ..., y^(n), u) = 0 ({what}); use ode_function, output_function and "
            "inverse() (u from the state and y^(r))"
        )

    @property
    def derivative_symbols(self) -> list[ca.SX]:  # type: ignore[override]
        """Not defined for a state-space plant (raises InvalidParameterError)."""
        raise self._no_residual("derivative_symbols")

    @property
    def residual_expression(self) -> ca.SX:  # type: ignore[override]
        """Not defined for a state-space plant (raises InvalidParameterError)."""
        raise self._no_residual("residual_expression")

    @property
    def residual_function(self) -> ca.Function:  # type: ignore[override]
        """Not defined for a state-space plant (raises InvalidParameterError)."""
        raise self._no_residual("residual_function")

    def residual(self, D: ArrayLike, u: ArrayLike) -> np.ndarray:
        """Not defined for a state-space plant.

        Parameters
        ----------
        D : array_like
            Ignored.
        u : array_like
            Ignored.

        Raises
        ------
        InvalidParameterError
            Always: the plant has no input-output residual.
        """
        raise self._no_residual("residual")

    # ------------------------------------------------------------------ steady states
    def equilibrium(
        self, y: ArrayLike, *, u0: ArrayLike | None = None, x0: ArrayLike | None = None
    ) -> Equilibrium:
        """The state and input that hold the outputs at ``y``: f(x, u) = 0, h(x) = y.

        Newton on (x, u) from ``(x0, u0)`` if given, then from the equilibria already
        found nearest in y, then from ``state_guess`` with a spread of inputs; the first
        root with u inside ``input_range`` is returned.

        Parameters
        ----------
        y : array_like of shape (q,)
        u0 : array_like of shape (q,), optional
        x0 : array_like of shape (n,), optional

        Returns
        -------
        Equilibrium
            ``x`` (n,), ``u`` (q,), ``y`` (q,), read-only.

        Raises
        ------
        NoEquilibriumError
            If no start leads to a root with u inside ``input_range``.
        """
        q, n = self.n_outputs, self.n_states
        yv = as_float_array(y, "y")
        yv = yv.reshape(1) if yv.shape == () and q == 1 else yv
        if yv.shape != (q,):
            raise ShapeError(f"y must have shape ({q},), got {yv.shape}")
        key = tuple(np.round(yv, 12).tolist())
        if key in self._equilibria and x0 is None and u0 is None:
            return self._equilibria[key]
        solver = self._rest_solver()
        starts = []
        ustarts = self._input_starts()
        if x0 is not None or u0 is not None:
            xs = self._guess if x0 is None else as_float_array(x0, "x0", shape=(n,))
            us = ustarts[0] if u0 is None else as_float_array(u0, "u0").reshape(q)
            starts.append((xs, us))
        near = sorted(self._equilibria.values(), key=lambda e: float(np.abs(e.y - yv).sum()))
        starts += [(e.x, e.u) for e in near[:3]]
        starts += [(self._guess, us) for us in ustarts]
        p = self.p
        best = math.inf
        outside = None
        for xs, us in starts:
            z = np.asarray(solver(np.concatenate([xs, us]), np.concatenate([yv, p]))).ravel()
            if not np.all(np.isfinite(z)):
                continue
            g = np.asarray(self._rest_g(z, np.concatenate([yv, p]))).ravel()
            size = float(np.abs(g).max())
            best = min(best, size)
            if size > _ROOT_RTOL * (1.0 + float(np.abs(z).max())):
                continue
            x, u = z[:n], z[n:]
            lo, hi = np.array(self._input_range).T
            if np.any(u < lo - 1e-10 * (1 + abs(lo))) or np.any(u > hi + 1e-10 * (1 + abs(hi))):
                outside = u if outside is None else outside
                continue
            eq = Equilibrium(x=_frozen(x), u=_frozen(u), y=_frozen(yv))
            if len(self._equilibria) < 1000:
                self._equilibria[key] = eq
            return eq
        found = (
            f"only roots with u outside it, e.g. u = {outside.tolist()}"
            if outside is not None
            else f"no root (smallest |f, h - y| {best:.3g})"
        )
        raise NoEquilibriumError(
            f"{self.name} has no equilibrium at y = {yv.tolist()}: Newton on f(x, u) = 0, "
            f"h(x) = y from {len(starts)} starts (state_guess {self._guess.tolist()}) found "
            f"{found} for input_range {list(self._input_range)}; give state_guess near the "
            "steady state you mean"
        )

    def _rest_solver(self) -> ca.Function:
        if self._rest is None:
            q, n = self.n_outputs, self.n_states
            z = ca.SX.sym("z", n + q)
            yp = ca.SX.sym("yp", q + self._p.numel())
            pp = yp[q:] if self._p.numel() else ca.SX(0, 1)
            g = ca.vertcat(
                self.ode_function(z[:n], z[n:], pp), self.output_function(z[:n], pp) - yp[:q]
            )
            G = ca.Function("g", [z, yp], [g])
            self._rest_g = G
            self._rest = ca.rootfinder(f"{self._cname}_rest", "newton", G, _NEWTON)
        return self._rest

    def _input_starts(self) -> list[np.ndarray]:
        return input_starts(self._input_range)

    def rest_state(self, y: ArrayLike) -> np.ndarray:
        """The equilibrium state at outputs ``y`` (where a run starts).

        Parameters
        ----------
        y : array_like of shape (q,)

        Returns
        -------
        numpy.ndarray of shape (n,)
        """
        return np.array(self.equilibrium(y).x)

    # ------------------------------------------------------------------ analysis
    def operating_points(self, points: int = _GRID) -> list[Equilibrium]:
        """Equilibria on a grid of ``points`` per output across the operating range.

        Solved from the middle outwards, each from its neighbour (one branch); grid
        points without an equilibrium are skipped.

        Parameters
        ----------
        points : int, default 11
            Grid points per output (the other outputs at the middle of their range).

        Returns
        -------
        list of Equilibrium
            Sorted by output.
        """
        lo, hi = np.array(self._operating_range).T
        q = self.n_outputs
        grid = [np.linspace(a, b, points) for a, b in zip(lo, hi, strict=True)]
        mids = [points // 2] * q
        order = sorted(range(points), key=lambda i: abs(i - points // 2))
        out = []
        for i in order:
            idx = [i, *mids[1:]] if q > 1 else [i]
            y = np.array([grid[j][idx[j]] for j in range(q)])
            try:
                out.append(self.equilibrium(y))
            except NoEquilibriumError:
                continue
        return sorted(out, key=lambda e: tuple(e.y))

    def zero_dynamics(self, y: ArrayLike) -> ZeroDynamics:
        """The zeros of the plant linearised at its equilibrium with outputs ``y``.

        Parameters
        ----------
        y : array_like of shape (q,)

        Returns
        -------
        ZeroDynamics
            ``zeros`` of shape (n - q r,): the eigenvalues of the zero dynamics there.
        """
        eq = self.equilibrium(y)
        A, B, C = (np.asarray(M) for M in self._linearise(eq.x, eq.u, self.p))
        z = linear_zeros(A, B, C, list(self.relative_degree))
        return ZeroDynamics(eq.y, eq.x, eq.u, z)

    def zero_dynamics_map(self, points: int = _GRID) -> list[ZeroDynamics]:
        """:meth:`zero_dynamics` at :meth:`operating_points`.

        Parameters
        ----------
        points : int, default 11
            Grid points per output.

        Returns
        -------
        list of ZeroDynamics
        """
        out = []
        for eq in self.operating_points(points):
            A, B, C = (np.asarray(M) for M in self._linearise(eq.x, eq.u, self.p))
            out.append(
                ZeroDynamics(eq.y, eq.x, eq.u, linear_zeros(A, B, C, list(self.relative_degree)))
            )
        return out

    def minimum_phase(self, points: int = _GRID) -> bool:
        """Whether the zero dynamics are stable at every operating point.

        Parameters
        ----------
        points : int, default 11
            Grid points per output.

        Returns
        -------
        bool
        """
        return all(z.stable for z in self.zero_dynamics_map(points))

    def check_invertible(self, points: int = _GRID) -> list[ZeroDynamics]:
        """Check that exact inversion is admissible across the operating range.

        The decoupling matrix d y^(r) / du must be regular (a well-defined relative
        degree) and the zero dynamics stable at every operating point.

        Parameters
        ----------
        points : int, default 11
            Grid points per output.

        Returns
        -------
        list of ZeroDynamics
            At the operating points checked.

        Raises
        ------
        NoEquilibriumError
            If no operating point has an equilibrium.
        NotInvertibleError
            Where the relative degree is not well defined (the decoupling matrix is
            singular): the message gives y, x and u there.
        NonMinimumPhaseError
            Where a zero has a non-negative real part: the message gives the operating
            points and the zeros; ``error.points`` holds them.
        """
        zd = self.zero_dynamics_map(points)
        if not zd:
            raise NoEquilibriumError(
                f"{self.name} has no equilibrium on the operating range "
                f"{list(self._operating_range)}: nothing to check"
            )
        dets = []
        for z in zd:
            B = np.asarray(self.decoupling_function(z.x, z.u, self.p))
            dets.append(abs(float(np.linalg.det(B))))
        top = max(dets)
        for z, d in zip(zd, dets, strict=True):
            if not (math.isfinite(d) and d > _AUTHORITY_FLOOR * top and top > 0.0):
                raise NotInvertibleError(
                    f"{self.name}: the relative degree {self.order} is not well defined at "
                    f"y = {z.y.tolist()} (x = {z.x.tolist()}, u = {z.u.tolist()}): "
                    f"|det d y^({self.order})/du| = {d:.3g} against {top:.3g} elsewhere in "
                    "the operating range, so the input loses its authority over the "
                    "output there; shrink operating_range or choose another output"
                )
        bad = [z for z in zd if not z.stable]
        if bad:
            where = "; ".join(
                f"y = {z.y.tolist()}: zeros {np.round(z.zeros, 6).tolist()}" for z in bad[:4]
            )
            more = f" (and {len(bad) - 4} more)" if len(bad) > 4 else ""
            raise NonMinimumPhaseError(
                f"{self.name} is non-minimum-phase at {len(bad)} of {len(zd)} operating "
                f"points ({where}{more}): its zero dynamics are unstable there, so an exact "
                "inverse would cancel unstable zeros and its input would grow without "
                "bound. Use the NMPC, an output whose zero dynamics are stable, or IMC's "
                "factorisation of the linearised plant (docs: state_space)",
                bad,
            )
        return zd

    # ------------------------------------------------------------------ inverse, interop
    def inverse(self) -> LieInverse:  # type: ignore[override]
        """The input-output inverse u = phi(x, y^(r)) (not checked; see check_invertible)."""
        if self._inverse is None:
            self._inverse = LieInverse(self)
        return self._inverse

    def with_parameters(self, **values: float) -> StateSpacePlant:
        """A copy with some parameter values changed (equilibria are solved afresh).

        Parameters
        ----------
        **values : float
            New values by parameter name.

        Returns
        -------
        StateSpacePlant
        """
        other = copy.copy(self)
        other._values = dict(self._values)
        other._set_values(values)
        other._inverse = None
        other._equilibria = {}
        return other

    def to_iosys(self) -> Any:
        """The plant as a ``control.NonlinearIOSystem`` (states x, outputs h(x))."""
        import control

        names, ode, out, defaults = self._names, self._ode_py, self._h_py, self.values

        def pv(params: dict) -> list[float]:
            return [float(params.get(k, defaults[k])) for k in names]

        def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
            return np.array(ode(np.ravel(x).tolist(), np.ravel(u).tolist(), pv(params))[0])

        def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
            return np.array(out(np.ravel(x).tolist(), pv(params))[0])

        return control.nlsys(
            updfcn,
            outfcn,
            states=list(self.state_names),
            inputs=list(self.inputs),
            outputs=list(self.outputs),
            params=defaults,
            name=self.name,
        )

    def __reduce__(self) -> tuple:
        return (_rebuild, (self._definition, dict(self._values)))

    def __repr__(self) -> str:
        parts = [
            repr(self.name),
            f"states={list(self.state_names)}",
            f"outputs={list(self.outputs)}",
            f"inputs={list(self.inputs)}",
            f"relative_degree={self.order}",
            *(f"{k}={v:g}" for k, v in self._values.items()),
        ]
        return f"StateSpacePlant({', '.join(parts)})"


def _rebuild(definition: dict[str, Any], values: dict[str, float]) -> StateSpacePlant:
    return StateSpacePlant(**definition, values=values)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def from_state_space(f: Any, h: Any, **kwargs: Any) -> StateSpacePlant:
    """:class:`StateSpacePlant` ``(f, h, **kwargs)``: the hook behind ``Plant.from_state_space``."""
    return StateSpacePlant(f, h, **kwargs)


Plant.register_state_space(from_state_space)
