"""Advance a plant one sample at a time, or over a whole known input sequence.

One argument chooses the discretisation (docs/theory/structure.md, sampling: the input
u_k is held over (t_{k-1}, t_k] and the step returns y_k):

* ``"cvodes"``, ``"idas"``, ``"rk"``, ``"collocation"``: zero-order hold with a CasADi
  integrator (:class:`ZOHStepper`). Default options in :data:`INTEGRATOR_OPTIONS`:
  cvodes/idas with abstol = reltol = 1e-12 (the integrator restarts at every sample,
  where the input jumps, and the restart errors add up: at 1e-10 a frictionless
  pendulum drifted 2.4e-6 in energy over 100 periods at dt = 0.01 s, at 1e-12
  6e-8); rk with 4 RK4 steps per sample;
  ``"rk_checked"`` (the default of :func:`~nimc_toolbox.simulate`) is ``rk`` whose
  number of substeps the run checks against cvodes (:mod:`._rk_check`), so it keeps
  cvodes' accuracy and compiles;
  collocation with 2 elements of Radau order 3 per sample. ``rk`` is built with
  CasADi's ``simplify`` option and expanded to SX, so one step runs as straight-line
  Python (about 2 µs).
* ``"backward_difference"``: the
  dissertation's discretisation as this toolbox reads it (:class:`SeedStepper`): the
  outputs satisfy f(y_k, ∇y_k/Δt, ..., ∇ⁿy_k/Δtⁿ, u_k) = 0 with backward differences ∇,
  solved for y_k at every step by a CasADi Newton root-finder. Under it eq 3.26's
  inverse is exact.
* ``"symplectic"``: semi-implicit Euler at the sample rate (:class:`SymplecticEulerStepper`):
  the highest state derivative is advanced first from the old state, the lower ones
  from the new values.

Every stepper offers ``step(u) -> y`` (the loop path) and ``run(U, x0)`` (the
whole-horizon path, a CasADi ``mapaccum`` of the same one-step function: much faster
than stepping, for training data and open-loop studies).
"""

from __future__ import annotations

import math
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_float_array, check_choice, check_real
from ..exceptions import IntegrationError, InvalidParameterError, NumericalError, ShapeError
from ._plant import Plant
from ._pyfunc import python_function
from ._state_space import StateSpacePlant

__all__ = [
    "INTEGRATOR_OPTIONS",
    "ImplicitEulerStepper",
    "Integrator",
    "SeedStepper",
    "Stepper",
    "SymplecticEulerStepper",
    "ZOHStepper",
    "make_stepper",
]


class Integrator(str, Enum):
    """Discretisation of the plant (the ``integrator`` argument)."""

    CVODES = "cvodes"
    IDAS = "idas"
    RK = "rk"
    RK_CHECKED = "rk_checked"
    """RK4 whose substeps :func:`~nimc_toolbox.simulate` checks against CVODES after
    the run (:data:`~nimc_toolbox.plants.RK_CHECK_TOLERANCE`); compiles like ``rk``."""
    COLLOCATION = "collocation"
    BACKWARD_DIFFERENCE = "backward_difference"
    """The dissertation's discretisation: f(y_k, ∇y_k/Δt, ..., u_k) = 0."""
    SYMPLECTIC = "symplectic"


INTEGRATOR_OPTIONS: dict[str, dict[str, Any]] = {
    "cvodes": {"abstol": 1e-12, "reltol": 1e-12},
    "idas": {"abstol": 1e-12, "reltol": 1e-12},
    "rk": {"number_of_finite_elements": 4, "simplify": True},
    "rk_checked": {"number_of_finite_elements": 4, "simplify": True},
    "collocation": {
        "number_of_finite_elements": 2,
        "interpolation_order": 3,
        "collocation_scheme": "radau",
        "simplify": True,
    },
}
"""Default CasADi options per ZOH integrator (override with ``options=``)."""


class Stepper:
    """Common machinery: an internal state ``s`` advanced by ``step_function(s, u, p)``.

    Subclasses set ``step_function`` (a CasADi Function), optionally ``_fast`` (its
    Python translation) and say how ``s`` relates to the physical state.

    Parameters
    ----------
    plant : Plant
        The plant to advance.
    dt : float
        Sampling period (s), > 0.

    Raises
    ------
    InvalidParameterError
        If ``plant`` is not a Plant or ``dt`` is not a positive number.
    NonFiniteError
        If ``dt`` is NaN or infinite.
    """

    integrator: Integrator
    step_function: ca.Function

    def __init__(self, plant: Plant, dt: float) -> None:
        if not isinstance(plant, Plant):
            raise InvalidParameterError(f"plant must be a Plant, got {type(plant).__name__}")
        self.plant = plant
        self.dt = check_real(dt, "dt")
        if self.dt <= 0.0:
            raise InvalidParameterError(f"dt must be > 0 (the sampling period in s), got {dt!r}")
        self._p = plant.p
        self._p_list = self._p.tolist()
        self._fast: Any = None
        self._run_cache: dict[int, ca.Function] = {}
        self.k = 0

    # -- state conventions (overridden by the seed stepper); s is (n,) or (N, n) ----
    # A state-space plant's internal state is s = (h(x), x), so that y = s[:q] for
    # every engine (the compiled and C loops read the outputs there).
    def _internal_from_physical(self, x: np.ndarray) -> np.ndarray:
        if isinstance(self.plant, StateSpacePlant):
            return np.concatenate([self.plant.output(x), x])
        return x.copy()

    def _physical_from_internal(self, s: np.ndarray) -> np.ndarray:
        if isinstance(self.plant, StateSpacePlant):
            return s[..., self.plant.n_outputs :].copy()
        return s.copy()

    def _with_outputs(self, step: ca.Function) -> ca.Function:
        """``step(x, u, p) -> x+`` as ``(s, u, p) -> s+`` with s = (h(x), x)."""
        plant = self.plant
        if not isinstance(plant, StateSpacePlant):
            return step
        q, n = plant.n_outputs, plant.n_states
        sym = ca.SX if step.is_a("SXFunction") else ca.MX
        s, u, p = sym.sym("s", q + n), sym.sym("u", q), sym.sym("p", step.size1_in(2))
        x_next = step(s[q:], u, p)
        return ca.Function(
            "step", [s, u, p], [ca.vertcat(plant.output_function(x_next, p), x_next)]
        )

    def internal_from_physical(self, x: np.ndarray) -> np.ndarray:
        """The state :attr:`step_function` advances for physical state(s) ``x``.

        Parameters
        ----------
        x : numpy.ndarray of shape (n_states,) or (N, n_states)

        Returns
        -------
        numpy.ndarray
            The same for the ZOH and symplectic steppers of an input-output plant;
            (h(x), x) for a state-space plant; the output history for the
            backward-difference stepper.
        """
        x = np.asarray(x, dtype=float)
        if x.ndim == 2:
            plain = getattr(self._internal_from_physical, "__func__", None) is _PLAIN_INTERNAL
            if plain and not isinstance(self.plant, StateSpacePlant):
                return x.copy()  # the identity, row by row: one copy (not N Python calls)
            return np.array([self._internal_from_physical(row) for row in x])
        return self._internal_from_physical(x)

    def _outputs(self, s: np.ndarray) -> np.ndarray:
        return s[: self.plant.n_outputs].copy()

    # -- public API -------------------------------------------------------------
    def reset(self, x0: ArrayLike | None = None) -> np.ndarray:
        """Start again from state ``x0`` (default rest); returns the outputs y_0.

        Parameters
        ----------
        x0 : array_like of shape (n_states,), optional
            (y, y', ..., y^(n-1)) level by level (see :mod:`nimc_toolbox.plants._plant`).

        Raises
        ------
        ShapeError, NonFiniteError
            If ``x0`` has the wrong shape or is not finite.
        """
        n = self.plant.n_states
        x0 = np.zeros(n) if x0 is None else as_float_array(x0, "x0", shape=(n,))
        self._s = self._internal_from_physical(x0)
        self.k = 0
        return self._outputs(self._s)

    @property
    def state(self) -> np.ndarray:
        """The physical state (y, y', ..., y^(n-1)) now, shape (n_states,)."""
        return self._physical_from_internal(self._s)

    @property
    def internal_state(self) -> np.ndarray:
        """The state :attr:`step_function` advances, now (a copy; after ``reset``).

        The physical state for the ZOH and symplectic steppers; the output history
        for the backward-difference one.
        """
        if not hasattr(self, "_s"):
            self.reset()
        return self._s.copy()

    @property
    def internal_state_names(self) -> tuple[str, ...]:
        """Names of the entries of :attr:`internal_state` (the python-control states).

        The plant's state names; a state-space plant's internal state starts with its
        outputs, named ``h.<output>``.
        """
        plant = self.plant
        if isinstance(plant, StateSpacePlant):
            return tuple(f"h.{o}" for o in plant.outputs) + tuple(plant.state_names)
        return tuple(plant.state_names)

    def step(self, u: ArrayLike) -> np.ndarray:
        """Hold ``u`` over one sample and return the outputs at its end.

        Parameters
        ----------
        u : array_like of shape (n_inputs,)

        Returns
        -------
        numpy.ndarray of shape (n_outputs,)

        Raises
        ------
        IntegrationError
            If the integrator fails or the state stops being finite.
        ShapeError, NonFiniteError
            If ``u`` does not hold one finite value per input.
        """
        if not hasattr(self, "_s"):
            self.reset()
        q = self.plant.n_outputs
        # the loop's path: a float array of shape (q,), checked with Python floats (a
        # numpy reduction on a few numbers costs more than the whole check)
        if type(u) is np.ndarray and u.dtype == np.float64 and u.shape == (q,):
            u_list = u.tolist()
        else:
            try:
                u_list = np.asarray(u, dtype=float).reshape(-1).tolist()
            except (TypeError, ValueError):
                u_list = []
        if len(u_list) != q or not all(map(math.isfinite, u_list)):
            u_list = self._check_input(u).tolist()  # the slow path: raises with the details
        try:
            if self._fast is not None:
                s_list = self._fast(self._s.tolist(), u_list, self._p_list)[0]
                s = np.array(s_list)
            else:
                s = np.asarray(self.step_function(self._s, np.array(u_list), self._p)).ravel()
                s_list = s.tolist()
        except (RuntimeError, ArithmeticError) as exc:
            t = (self.k + 1) * self.dt
            raise IntegrationError(
                f"{self.integrator.value} step of {self.plant.name} failed at t = {t:.6g} "
                f"{self.plant.time_unit} (sample {self.k + 1}): {str(exc).splitlines()[-1]}"
            ) from None
        if not all(map(math.isfinite, s_list)):
            t = (self.k + 1) * self.dt
            raise IntegrationError(
                f"{self.plant.name} state is not finite at t = {t:.6g} {self.plant.time_unit} "
                f"(sample {self.k + 1})"
            )
        self._s = s
        self.k += 1
        return np.array(s_list[:q])

    def _check_input(self, u: ArrayLike) -> np.ndarray:
        q = self.plant.n_outputs
        arr = as_float_array(u, "u")  # numeric and finite, or raises naming the index
        if arr.size != q:
            raise ShapeError(
                f"u must have shape ({q},) (one value per input {list(self.plant.inputs)}), "
                f"got {arr.shape}"
            )
        return arr.reshape(q)

    def run(self, U: ArrayLike, x0: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Whole-horizon path: apply a known input sequence from ``x0`` in one CasADi call.

        Does not touch the stepper's own state.

        Parameters
        ----------
        U : array_like of shape (n_samples, n_inputs)
            ``U[k]`` is held over (t_k, t_{k+1}].
        x0 : array_like of shape (n_states,), optional

        Returns
        -------
        y : numpy.ndarray of shape (n_samples + 1, n_outputs)
            Outputs at t_0 ... t_N.
        x : numpy.ndarray of shape (n_samples + 1, n_states)
            Physical states at t_0 ... t_N.

        Raises
        ------
        ShapeError, NonFiniteError
            If ``U`` or ``x0`` has the wrong shape or is not finite.
        IntegrationError
            If the integrator fails or the state stops being finite.
        """
        q, n = self.plant.n_outputs, self.plant.n_states
        U = as_float_array(U, "U")
        if U.ndim == 1 and q == 1:
            U = U[:, None]
        if U.ndim != 2 or U.shape[1] != q:
            raise ShapeError(
                f"U must have shape (n_samples, {q}) (one column per input "
                f"{list(self.plant.inputs)}), got {U.shape}"
            )
        x0 = np.zeros(n) if x0 is None else as_float_array(x0, "x0", shape=(n,))
        N = U.shape[0]
        if N == 0:
            s0 = self._internal_from_physical(x0)[None, :]
            return s0[:, :q].copy(), self._physical_from_internal(s0)
        if N not in self._run_cache:
            if len(self._run_cache) >= 4:  # the dict may be shared with like steppers
                self._run_cache.pop(next(iter(self._run_cache)))
            self._run_cache[N] = self.step_function.mapaccum(f"run{N}", N)
        s0 = self._internal_from_physical(x0)
        try:
            S = np.asarray(self._run_cache[N](s0, U.T, np.tile(self._p[:, None], (1, N)))).T
        except RuntimeError as exc:
            raise IntegrationError(
                f"{self.integrator.value} run of {self.plant.name} failed: "
                f"{str(exc).splitlines()[-1]}"
            ) from None
        S = np.vstack([s0, S])
        if not np.all(np.isfinite(S)):
            k = int(np.flatnonzero(~np.all(np.isfinite(S), axis=1))[0])
            raise IntegrationError(
                f"{self.plant.name} state is not finite at t = {k * self.dt:.6g} "
                f"{self.plant.time_unit} (sample {k})"
            )
        return S[:, :q].copy(), self._physical_from_internal(S)

    def to_iosys(self) -> Any:
        """The sampled plant as a discrete-time ``control.NonlinearIOSystem``.

        ``s[j + 1] = step_function(s[j], u[j], p)`` and ``y[j] = s[j][:q]`` with sample
        time :attr:`dt`, the plant's input and output names, and its internal state
        (:attr:`internal_state`; the physical state for the ZOH and symplectic
        steppers). The parameter values are the plant's (``params`` by name override
        them, as in :meth:`Plant.to_iosys <nimc_toolbox.plants.Plant.to_iosys>`).

        Returns
        -------
        control.NonlinearIOSystem
        """
        import control  # python-control is only needed for this export

        plant = self.plant
        q = plant.n_outputs
        f = self.step_function
        names = list(plant.values)
        defaults = plant.values

        fast = self._fast

        def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
            p = [float(params.get(k, defaults[k])) for k in names]
            if fast is not None:  # the straight-line Python step (no CasADi call)
                try:
                    return np.array(fast(np.ravel(x).tolist(), np.ravel(u).tolist(), p)[0])
                except NumericalError:
                    pass  # CasADi's call returns the inf/NaN the integrator produced
            return np.asarray(f(np.ravel(x), np.ravel(u), np.array(p))).ravel()

        def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
            return np.asarray(x).ravel()[:q]

        return control.nlsys(
            updfcn,
            outfcn,
            inputs=list(plant.inputs),
            outputs=list(plant.outputs),
            states=_state_labels(self.internal_state_names, int(f.size1_in(0))),
            params=dict(defaults),
            dt=self.dt,
            name=f"{plant.name}_sampled",
        )

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.plant.name!r}, dt={self.dt}, {self.integrator.value})"


_BUILT: dict[tuple, tuple] = {}
"""ZOH step functions already built, by (the plant's ODE function, dt, integrator,
options): a loop builds a stepper every run, and building the integrator and its
straight-line translation took 10-17 ms of a 2,000-sample compiled run. The plant's
parameters are an input of the step, so a plant with other values shares it."""

_MAX_BUILT = 64


_PLAIN_INTERNAL = Stepper.__dict__["_internal_from_physical"]
"""The base mapping (identity, or (h(x), x)): a stepper that keeps it maps a path at once."""


class ZOHStepper(Stepper):
    """Zero-order hold: a CasADi integrator over one sample with u held constant.

    Parameters
    ----------
    plant : Plant
    dt : float
        Sampling period (s).
    integrator : {"cvodes", "idas", "rk", "rk_checked", "collocation"}, default "cvodes"
        ``"rk_checked"`` builds the ``rk`` step; the check against CVODES is
        :func:`~nimc_toolbox.simulate`'s.
    options : dict, optional
        CasADi integrator options, merged over :data:`INTEGRATOR_OPTIONS`.

    Raises
    ------
    InvalidParameterError
        For an integrator that is not a ZOH one, an option the CasADi integrator does
        not know (all such options are named), or an option value it refuses.
    """

    def __init__(
        self,
        plant: Plant,
        dt: float,
        integrator: Integrator | str = "cvodes",
        options: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(plant, dt)
        self.integrator = check_choice(Integrator, integrator, "integrator")
        if self.integrator.value not in INTEGRATOR_OPTIONS:
            raise InvalidParameterError(
                f"ZOHStepper takes one of {list(INTEGRATOR_OPTIONS)}, got {integrator!r}"
            )
        kind = self.integrator.value
        casadi_kind = "rk" if self.integrator is Integrator.RK_CHECKED else kind
        _check_integrator_options(casadi_kind, options)
        opts = {**INTEGRATOR_OPTIONS[kind], **(options or {})}
        self.options = opts
        key = (id(plant.ode_function), id(getattr(plant, "output_function", None)), self.dt)
        key += (casadi_kind, repr(sorted(opts.items())))
        built = _BUILT.get(key)
        if built is not None and built[0] is plant.ode_function:
            self.step_function, self._fast, self._run_cache = built[2], built[3], built[4]
            return
        self._build(plant, casadi_kind, kind, opts, options)
        if len(_BUILT) >= _MAX_BUILT:
            _BUILT.pop(next(iter(_BUILT)))
        # the plant's functions are kept with the entry, so their ids stay theirs
        out = getattr(plant, "output_function", None)
        _BUILT[key] = (plant.ode_function, out, self.step_function, self._fast, self._run_cache)

    def _build(
        self,
        plant: Plant,
        casadi_kind: str,
        kind: str,
        opts: dict[str, Any],
        options: dict[str, Any] | None,
    ) -> None:
        """Build the integrator over one sample and the step function around it."""
        ode = plant.ode_function
        x = ca.SX.sym("x", plant.n_states)
        u = ca.SX.sym("u", plant.n_outputs)
        p = ca.SX.sym("p", plant.parameter_symbol.numel())
        dae = {"x": x, "u": u, "p": p, "ode": ode(x, u, p)}
        try:
            F = ca.integrator(f"{plant.casadi_name}_{kind}", casadi_kind, dae, 0.0, self.dt, opts)
        except RuntimeError as exc:  # an option value CasADi refuses
            if not options:
                raise
            lines = [ln for ln in str(exc).splitlines() if ln.strip()]
            raise InvalidParameterError(
                f"the {kind!r} integrator refused options {options!r}: "
                f"{lines[-1].strip() if lines else exc}"
            ) from None
        if self.integrator in (Integrator.RK, Integrator.RK_CHECKED):
            F = F.expand()
            xs, us, ps = (
                ca.SX.sym("x", x.numel()),
                ca.SX.sym("u", u.numel()),
                ca.SX.sym("p", p.numel()),
            )
        else:
            xs, us, ps = (
                ca.MX.sym("x", x.numel()),
                ca.MX.sym("u", u.numel()),
                ca.MX.sym("p", p.numel()),
            )
        self.step_function = self._with_outputs(
            ca.Function("step", [xs, us, ps], [F(x0=xs, u=us, p=ps)["xf"]])
        )
        if self.step_function.is_a("SXFunction"):
            self._fast = python_function(self.step_function)


class SymplecticEulerStepper(Stepper):
    """Semi-implicit (symplectic) Euler at the sample rate.

    ``y^(n-1)_k = y^(n-1)_{k-1} + dt g(x_{k-1}, u_k)``, then for i = n-2 ... 0:
    ``y^(i)_k = y^(i)_{k-1} + dt y^(i+1)_k``, where g is the explicit ODE's top row.

    Parameters
    ----------
    plant : Plant
        The plant to advance.
    dt : float
        Sampling period (s), > 0.

    Raises
    ------
    InvalidParameterError
        If ``plant`` is not a Plant or ``dt`` is not a positive number.
    NonFiniteError
        If ``dt`` is NaN or infinite.
    """

    integrator = Integrator.SYMPLECTIC

    def __init__(self, plant: Plant, dt: float) -> None:
        super().__init__(plant, dt)
        if isinstance(plant, StateSpacePlant):
            raise InvalidParameterError(
                f"the symplectic stepper advances (y, y', ..., y^(n-1)) level by level; "
                f"{plant.name!r} is a state-space plant: use 'rk', 'cvodes' or "
                "'backward_difference' (implicit Euler on its state)"
            )
        q, n = plant.n_outputs, plant.order
        x = ca.SX.sym("x", plant.n_states)
        u = ca.SX.sym("u", q)
        p = ca.SX.sym("p", plant.parameter_symbol.numel())
        top = plant.ode_function(x, u, p)[(n - 1) * q :]
        levels = [x[i * q : (i + 1) * q] for i in range(n)]
        new = [None] * n
        new[n - 1] = levels[n - 1] + self.dt * top
        for i in range(n - 2, -1, -1):
            new[i] = levels[i] + self.dt * new[i + 1]
        self.step_function = ca.Function("step", [x, u, p], [ca.vertcat(*new)])
        self._fast = python_function(self.step_function)


class SeedStepper(Stepper):
    """The seed's discretisation: f(y_k, ∇y_k/Δt, ..., ∇ⁿy_k/Δtⁿ, u_k) = 0, solved per step.

    The internal state is the output history (y_k, y_{k-1}, ..., y_{k-n+1}); the
    physical state it reports is the backward differences (y_k, ∇y_k/Δt, ...). Each
    step solves the q equations for y_{k+1} with CasADi's Newton root-finder, started
    from the extrapolation ∇ⁿ y = 0.

    Parameters
    ----------
    plant : Plant
        The plant to advance.
    dt : float
        Sampling period (s), > 0.

    Raises
    ------
    InvalidParameterError
        If ``plant`` is not a Plant or ``dt`` is not a positive number.
    NonFiniteError
        If ``dt`` is NaN or infinite.
    """

    @property
    def internal_state_names(self) -> tuple[str, ...]:
        """The output history's names: ``<output>[k]``, ``<output>[k-1]``, ..."""
        n = self.step_function.size1_in(0) // self.plant.n_outputs
        return tuple(
            f"{o}[k]" if i == 0 else f"{o}[k-{i}]" for i in range(n) for o in self.plant.outputs
        )

    integrator = Integrator.BACKWARD_DIFFERENCE

    def __init__(self, plant: Plant, dt: float) -> None:
        super().__init__(plant, dt)
        q, n = plant.n_outputs, plant.order
        hist = ca.SX.sym("h", q * n)  # y_k, y_{k-1}, ..., y_{k-n+1}
        u = ca.SX.sym("u", q)
        p = ca.SX.sym("p", plant.parameter_symbol.numel())
        y_new = ca.SX.sym("y", q)
        seq = [y_new] + [hist[m * q : (m + 1) * q] for m in range(n)]  # y_{k+1}, y_k, ...
        d = [_backward_difference(seq, i) / self.dt**i for i in range(n + 1)]
        f = plant.residual_function(ca.vertcat(*d), u, p)
        g = ca.Function("g", [y_new, ca.vertcat(hist, u, p)], [f])
        solver = ca.rootfinder(f"{plant.casadi_name}_seed", "newton", g, {"error_on_fail": True})
        guess = sum((-1) ** (m + 1) * math.comb(n, m) * seq[m] for m in range(1, n + 1))
        guess_f = ca.Function("guess", [hist], [guess])
        hm, um, pm = ca.MX.sym("h", q * n), ca.MX.sym("u", q), ca.MX.sym("p", p.numel())
        y_next = solver(guess_f(hm), ca.vertcat(hm, um, pm))
        # order 1 keeps only y_k: there is nothing older to shift
        shifted = ca.vertcat(y_next, hm[: q * (n - 1)]) if n > 1 else y_next
        self.step_function = ca.Function("step", [hm, um, pm], [shifted])
        # backward-difference map between history and physical state: x = T h
        T = np.zeros((q * n, q * n))
        for i in range(n):
            for m in range(i + 1):
                coef = (-1) ** m * math.comb(i, m) / self.dt**i
                T[i * q : (i + 1) * q, m * q : (m + 1) * q] += coef * np.eye(q)
        self._T = T

    def _internal_from_physical(self, x: np.ndarray) -> np.ndarray:
        return np.linalg.solve(self._T, x)

    def _physical_from_internal(self, s: np.ndarray) -> np.ndarray:
        return s @ self._T.T  # one state (n,) or a run of them (N, n)


class ImplicitEulerStepper(Stepper):
    """Backward (implicit) Euler on a state-space plant: x_k = x_{k-1} + dt f(x_k, u_k).

    The ``"backward_difference"`` integrator of a :class:`StateSpacePlant`: for the
    state (y, y', ..., y^(n-1)) of an input-output plant it is the dissertation's
    discretisation f(y_k, ∇y_k/Δt, ..., u_k) = 0 (the seed stepper's), solved for the
    state with CasADi's Newton root-finder started from x_{k-1}.

    Parameters
    ----------
    plant : StateSpacePlant
    dt : float
        Sampling period, > 0.
    """

    integrator = Integrator.BACKWARD_DIFFERENCE

    def __init__(self, plant: Plant, dt: float) -> None:
        super().__init__(plant, dt)
        n, q = plant.n_states, plant.n_outputs
        x_new, x_old = ca.SX.sym("xn", n), ca.SX.sym("xo", n)
        u, p = ca.SX.sym("u", q), ca.SX.sym("p", plant.parameter_symbol.numel())
        g = ca.Function(
            "g",
            [x_new, ca.vertcat(x_old, u, p)],
            [x_new - x_old - self.dt * plant.ode_function(x_new, u, p)],
        )
        solver = ca.rootfinder(f"{plant.casadi_name}_beuler", "newton", g, {"error_on_fail": True})
        xm, um, pm = ca.MX.sym("x", n), ca.MX.sym("u", q), ca.MX.sym("p", p.numel())
        step = ca.Function("step", [xm, um, pm], [solver(xm, ca.vertcat(xm, um, pm))])
        self.step_function = self._with_outputs(step)


def _backward_difference(seq: list, order: int) -> Any:
    """∇^order of the newest element of ``seq`` (newest first)."""
    return sum((-1) ** m * math.comb(order, m) * seq[m] for m in range(order + 1))


def make_stepper(
    plant: Plant, dt: float, integrator: Integrator | str = "cvodes", **options: Any
) -> Stepper:
    """The stepper for an ``integrator`` name (see the module docstring).

    Parameters
    ----------
    plant : Plant
    dt : float
        Sampling period (s), finite and > 0.
    integrator : str, default "cvodes"
        "cvodes", "idas", "rk", "rk_checked", "collocation", "backward_difference" or
        "symplectic".
    **options
        CasADi integrator options (ZOH integrators only).

    Raises
    ------
    InvalidParameterError
        For an unknown integrator, a dt that is not a positive number, options given
        to the seed or symplectic stepper, or options the CasADi integrator does not
        know or refuses.
    """
    kind = check_choice(Integrator, integrator, "integrator")
    if kind in (Integrator.BACKWARD_DIFFERENCE, Integrator.SYMPLECTIC) and options:
        raise InvalidParameterError(
            f"options {sorted(options)} are CasADi integrator options, which only the ZOH "
            f"integrators {list(INTEGRATOR_OPTIONS)} take; the {kind.value!r} stepper has none"
        )
    if kind is Integrator.BACKWARD_DIFFERENCE and isinstance(plant, StateSpacePlant):
        return ImplicitEulerStepper(plant, dt)
    if kind is Integrator.BACKWARD_DIFFERENCE:
        return SeedStepper(plant, dt)
    if kind is Integrator.SYMPLECTIC:
        return SymplecticEulerStepper(plant, dt)
    return ZOHStepper(plant, dt, kind, options or None)


_PROBES: dict[str, ca.Function] = {}


def _probe(kind: str) -> ca.Function:
    """A tiny integrator of each kind, to ask which options it knows (cached)."""
    if kind not in _PROBES:
        x = ca.SX.sym("x")
        _PROBES[kind] = ca.integrator(f"probe_{kind}", kind, {"x": x, "ode": -x}, 0.0, 1.0)
    return _PROBES[kind]


_KNOWN: dict[tuple[str, str], bool] = {}
"""Whether an integrator kind knows an option name (asked once: a run checks its options)."""


def _known_option(kind: str, name: str) -> bool:
    key = (kind, name)
    if key not in _KNOWN:
        if len(_KNOWN) >= 1024:  # bounded: names come from callers
            _KNOWN.clear()
        _KNOWN[key] = bool(_probe(kind).has_option(name))
    return _KNOWN[key]


def _check_integrator_options(kind: str, options: Any) -> None:
    """Raise naming every option the CasADi integrator ``kind`` does not know."""
    if options is None:
        return
    if not isinstance(options, dict) or not all(isinstance(k, str) for k in options):
        raise InvalidParameterError(
            f"options must be a dict of CasADi option names to values, got {options!r}"
        )
    unknown = [k for k in options if not _known_option(kind, k)]
    if not unknown:
        return
    where = []
    for k in unknown:
        others = [
            o
            for o in INTEGRATOR_OPTIONS
            if o not in (kind, "rk_checked") and _probe(o).has_option(k)
        ]
        if others:
            where.append(f"{k!r} is an option of {others}")
    hint = f" ({'; '.join(where)})" if where else ""
    raise InvalidParameterError(
        f"unknown option(s) {unknown} for the {kind!r} integrator{hint}; see "
        f"casadi.integrator's documentation of the {kind!r} plugin for its options"
    )


def _state_labels(names: tuple[str, ...], size: int) -> list[str] | int:
    """The names when they fit the state (python-control wants distinct labels)."""
    if len(names) == size and len(set(names)) == size:
        return list(names)
    return size
