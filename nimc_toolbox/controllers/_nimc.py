"""The nonlinear IMC controller (Fig. 3.4 and 3.6; the classic structure of Fig. 3.3 as an option).

Per sample k (the sampling convention of docs/theory/structure.md), with y_{k-1} the last
measured output:

    d_{k-1} = y_{k-1} - v_{k-1}        (modified structure: the model output is v itself)
    e_k     = r_k - a d_{k-1}          (Fig. 3.6, eq 3.15)
    v_k     = F(e)_k                    (the discretised reference filter, with v', ..., v^(n))
    u_k     = C(features_k)             (the inverse model, fed by the chosen formulation)

In the classic structure (Fig. 3.3) an internal model M is simulated alongside:
y_{m,k} = M(u)_k, the feedback is d = y - y_m, and the controller's features are built
from the model's outputs instead of the measured ones. With C an imperfect inverse of M
the classic structure keeps a steady-state offset; the modified one does not (§3.2).
"""

from __future__ import annotations

import copy
import dataclasses
import warnings
from collections.abc import Mapping, Sequence
from enum import Enum
from typing import Any

import numpy as np

from .._validation import check_choice, check_finite_scalar, check_int, check_positive
from ..estimation import StateEstimator
from ..exceptions import (
    InvalidParameterError,
    NonMinimumPhaseWarning,
    NotCompilableError,
    NotInvertibleError,
)
from ..filters import DiscreteFilter, Discretization, FilterSpec, transfer_functions
from ..plants import Plant, StateSpacePlant, make_stepper
from ._adaptation import Adaptation, Event
from ._command_smoother import check_smooth, feedforward_command, smoother
from ._concurrency import exclusive
from ._domain import DomainEvent
from ._features import FeatureMap, inner_bandwidth_rule
from ._fuzzy_inverse import FuzzyInverse
from ._iosys import IOSystemExport
from ._limits import ULimit, input_limits
from ._nimc_symbolic import NIMCBlocks, nimc_step_function
from ._noise_aware import noise_defaults, pair_smoothing_rule
from ._noise_bandwidth import check_feedback
from ._noise_range import noisy_inner_bandwidth
from ._protocols import (
    AdaptationContext,
    AdaptationLaw,
    InverseModel,
    input_bounds,
    operating_span,
)
from ._shaping import desired_response
from ._state_inverse import StateCommand, StateInverse
from ._state_symbolic import state_casadi_step
from ._step_function import StepFunction
from ._strategy import AdaptiveStrategy
from ._strategy_symbolic import SymbolicStrategy

__all__ = ["NIMC", "Formulation", "Structure"]


class Formulation(str, Enum):
    """Which controller inputs feed the inverse (see :mod:`~nimc_toolbox.controllers._features`)."""

    ROBUST = "robust"
    """State estimated from measurements, predicted over the hold interval, PD-corrected."""
    DISSERTATION = "dissertation"
    """Eq 3.26 as written: exact under the dissertation's discretisation, fragile under ZOH."""


class Structure(str, Enum):
    """IMC structure."""

    MODIFIED = "modified"
    """Fig. 3.4/3.6: no internal model, d = y - v."""
    CLASSIC = "classic"
    """Fig. 3.3: internal model M, d = y - M(u)."""


class NIMC(IOSystemExport):
    """Nonlinear internal model controller with the gain ``a`` of Fig. 3.6.

    Parameters
    ----------
    filter : FilterSpec
        The reference filter F: a ``control.TransferFunction`` (used for every
        channel), one per plant output, or a
        :class:`~nimc_toolbox.filters.DiscreteFilter`. Continuous filters are
        discretised at the run's dt with ``discretization``.
    inverse : InverseModel
        The controller C, e.g. :class:`~nimc_toolbox.controllers.ExactInverse`. It is
        never modified: an adaptive controller adapts a copy made at every ``reset``
        (:attr:`adapted_inverse` after a run).
    formulation : {"robust", "dissertation"}, default "robust"
        "dissertation" is eq 3.26.
    a : float, default 1.0
        Feedback gain of Fig. 3.6, in [0, 1] (eq 3.15: y = F r + (I - aF) d).
    structure : {"modified", "classic"}, default "modified"
    model : Plant, optional
        The internal model M, required by the classic structure.
    model_integrator : str, default "rk"
        How the internal model is simulated (any ``integrator`` of
        :func:`~nimc_toolbox.plants.make_stepper`).
    discretization : {"backward_diff", "zoh", "tustin"}, default "backward_diff"
        Discretisation of a continuous filter (eq 3.31 by default).
    inner_bandwidth : float, optional
        λΔt of the robust formulation's inner loop; default
        :func:`~nimc_toolbox.controllers._features.inner_bandwidth_rule` (ten times the
        filter's fastest pole, at most 0.3 for orders 1-2, 0.133 for 3, 0.075 for 4).
        The value used in the last run is :attr:`inner_bandwidth_used`.
    adaptation : Adaptation or AdaptationLaw, optional
        The adaptive strategy of §3.8 with these settings
        (:class:`~nimc_toolbox.controllers.AdaptiveStrategy`: stability monitor, ``a``
        reduction, on-line RLS of an inverse that has ``update``, e.g.
        :class:`FuzzyInverse`), or any object implementing
        :class:`~nimc_toolbox.controllers.AdaptationLaw`. None: fixed ``a``.
    u_limit : float, sequence, or sequence of (low, high) pairs, optional
        Input saturation as the plant sees it (see
        :func:`~nimc_toolbox.controllers._limits.input_limits`): the applied input is
        clipped, the internal model (classic structure) is driven by it, and on-line
        learning skips samples where a limit acted.
    du_limit : float or sequence of float, optional
        Largest rate of change of each input (units per second).
    estimator : StateEstimator, optional
        Where the robust formulation's state at t_{k-1} comes from (e.g.
        :class:`~nimc_toolbox.estimation.KalmanDifferentiator` or
        :class:`~nimc_toolbox.estimation.ExtendedKalman` on a noisy sensor). None (the
        default): the polynomial through the newest n + 1 measured outputs, which
        :class:`~nimc_toolbox.estimation.FiniteDifference` reproduces to round-off.
        It is reset at every ``reset`` and updated with (y_{k-1}, u_{k-1}). An estimator
        with ``casadi_update`` (the finite difference, Savitzky–Golay and Kalman
        differentiators) is part of the compiled step, the C loop and the C export; one
        without (the EKF) keeps the controller on the Python path.
    learning_smoothing : int, optional
        e > 0: the adaptive strategy's learning pairs take their derivatives from a
        Savitzky–Golay window e samples wider on each side (noise averaged, pairs e
        samples later; :class:`~nimc_toolbox.controllers._learning.LearningPairs`).
        None: 0 (5 under ``noise_sd`` with adaptation).
    anti_windup : bool, default True
        While an input limit acts, the modified structure's feedback d = y - v is held
        at its value from before the limit (the plant cannot follow v then, and d would
        otherwise carry the shortfall into e = r - a d and wind the filter's state up,
        the integral action of IMC). The classic structure needs no hold: its model is
        driven by the limited input. With a magnitude ``u_limit`` or a plant whose
        ``input_range`` is finite, an inverse that cannot give an input at D (an
        :class:`ExactInverse` below its authority threshold, or whose root lies outside
        ``input_range``) saturates instead of ending the run: the input is the corner of
        the limits (within ``input_range``) whose residual
        f(D, u) is smallest (:meth:`ExactInverse.limited_input`), and the sample
        counts as ``saturated``. False: the first release's loop (no hold, a lost
        authority ends the run).
    noise_sd : float or sequence of float, optional
        The sensor's noise sd per output (output units; a quantiser of step Δ:
        Δ/sqrt(12); :func:`~nimc_toolbox.estimation.estimate_noise_sd`). Given > 0, it sets
        what is left open for a noisy sensor (:mod:`~nimc_toolbox.controllers._noise_aware`,
        docs/sensors.md): a Kalman differentiator following the inner loop,
        ``feedback="estimate"``, ``smooth_command`` (adaptive: order >= 2, an
        ``Adaptation``); a fixed inverse's inner bandwidth lowered until the noise's
        share of the command is small (:mod:`~nimc_toolbox.controllers._noise_bandwidth`)
        and its noise a tenth of the inverse's range of y^(n) (``_noise_range``; not
        when ``inner_bandwidth`` is given); for an adaptive NIMC a slower inner loop
        (order >= 2; with a dead zone wider than 1 % of the span the fixed NIMC's loop),
        learning pairs smoothed in the run's scales (the width used in
        :attr:`learning_smoothing_used`) and the supervised strategy with a dead zone of
        6 σ. None (the default): nothing changes.
    feedback : {"measured", "estimate"}, optional
        d compares v with the measured y_{k-1} (the default without ``noise_sd``) or the
        estimator's ŷ_{k-1} (with it): the feedback path F(s) E(s), E its low-pass.
    smooth_command : bool or {"feedback", "command"}, optional
        A low-pass on what the measurement adds to the command (``"feedback"``, True) or
        on all of it (``"command"``; ``_command_smoother``; compiled without adaptation).
        None: on under ``noise_sd`` (robust; adaptive: see ``noise_sd``); on is
        ``"feedback"``, ``"command"`` under adaptation.

    Notes
    -----
    Under saturation the robust formulation's predictor still uses the commanded
    highest derivative (it has no forward model of the plant to compute the achieved
    one), so after a long saturated stretch its state prediction is off until the
    input leaves the limit.
    """

    def __init__(
        self,
        filter: FilterSpec,
        inverse: InverseModel,
        *,
        formulation: Formulation | str = "robust",
        a: float = 1.0,
        structure: Structure | str = "modified",
        model: Plant | None = None,
        model_integrator: str = "rk",
        discretization: Discretization | str = "backward_diff",
        inner_bandwidth: float | None = None,
        adaptation: Adaptation | AdaptationLaw | None = None,
        u_limit: ULimit = None,
        du_limit: float | Sequence[float] | None = None,
        estimator: StateEstimator | None = None,
        learning_smoothing: int | None = None,
        anti_windup: bool = True,
        noise_sd: float | Sequence[float] | None = None,
        feedback: str | None = None,
        smooth_command: bool | str | None = None,
    ) -> None:
        if not isinstance(anti_windup, bool):
            raise InvalidParameterError(f"anti_windup must be True or False, got {anti_windup!r}")
        self.anti_windup = anti_windup
        self.formulation = check_choice(Formulation, formulation, "formulation")
        self.structure = check_choice(Structure, structure, "structure")
        self.discretization = check_choice(Discretization, discretization, "discretization")
        self.a0 = check_finite_scalar(a, "a")
        if not 0.0 <= self.a0 <= 1.0:
            raise InvalidParameterError(f"a must lie in [0, 1], got {self.a0!r}")
        self.inner_bandwidth = (
            None if inner_bandwidth is None else check_positive(inner_bandwidth, "inner_bandwidth")
        )
        self.inner_bandwidth_used: float | None = None
        self.learning_smoothing_used: int | None = None
        if not isinstance(inverse, InverseModel):
            raise InvalidParameterError(
                "inverse must implement InverseModel (n_outputs, order, __call__(D) -> u), "
                f"got {type(inverse).__name__}"
            )
        self.inverse = inverse
        self.q, self.n = inverse.n_outputs, inverse.order
        self._filter_spec = filter
        if isinstance(filter, DiscreteFilter):
            _check_filter(filter.n_channels, filter.order, self.q, self.n)
        else:  # a continuous spec: its channels and orders are known now, not only at reset
            tfs = transfer_functions(filter, self.q)
            for tf in tfs:
                _check_filter(
                    self.q, len(np.atleast_1d(np.squeeze(tf.den[0][0]))) - 1, self.q, self.n
                )
        if self.structure is Structure.CLASSIC:
            if not isinstance(model, Plant):
                raise InvalidParameterError(
                    "structure='classic' needs model=<Plant> (the M of Fig. 3.3)"
                )
            if (model.n_outputs, model.order) != (self.q, self.n):
                raise InvalidParameterError(
                    f"model has {model.n_outputs} outputs of order {model.order}; the inverse "
                    f"expects {self.q} of order {self.n}"
                )
        elif model is not None:
            raise InvalidParameterError("model is only used by structure='classic'")
        self._state_inverse = bool(getattr(inverse, "needs_state", False))
        if isinstance(model, StateSpacePlant) and not isinstance(inverse, StateInverse):
            bad = [z for z in model.zero_dynamics_map() if not z.stable]
            if bad:  # a learned inverse is not refused, but it is told
                warnings.warn(
                    NonMinimumPhaseWarning(
                        f"the model {model.name!r} is non-minimum-phase at {len(bad)} "
                        f"operating points (e.g. y = {bad[0].y.tolist()}: zeros "
                        f"{np.round(bad[0].zeros, 6).tolist()}): an inverse that tracks "
                        "well must cancel unstable zeros, so expect its input to grow"
                    ),
                    stacklevel=2,
                )
        if self._state_inverse and self.formulation is not Formulation.ROBUST:
            raise InvalidParameterError(
                "an inverse evaluated on the plant's state runs the robust formulation's "
                "inner loop on the model's exact output derivatives; formulation "
                f"{self.formulation.value!r} (eq 3.26's backward differences) does not apply"
            )
        if self._state_inverse and (
            self.structure is not Structure.CLASSIC
            or not isinstance(model, StateSpacePlant)
            or model.n_states != inverse.n_states
        ):
            raise InvalidParameterError(
                f"the inverse {inverse!r} is evaluated on the plant's state (a plant with "
                f"internal states): use structure='classic' with model=<a StateSpacePlant "
                f"with {inverse.n_states} states>, whose simulated state it is evaluated on"
            )
        self.model = model
        self.model_integrator = model_integrator
        self.noise_sd = None
        self._inner_cap: float | None = None
        self._pair_noise: float | None = None
        self._noise_relative: np.ndarray | None = None
        with_law = False
        if noise_sd is not None:  # a noisy sensor: the defaults set together
            chosen = noise_defaults(
                noise_sd,
                inverse,
                self.n,
                self.q,
                adaptation=adaptation,
                estimator=estimator,
                learning_smoothing=learning_smoothing,
                estimate=self.structure is Structure.MODIFIED
                and self.formulation is Formulation.ROBUST,
            )
            self.noise_sd = chosen.noise_sd
            adaptation, estimator = chosen.adaptation, chosen.estimator
            learning_smoothing, self._inner_cap = chosen.learning_smoothing, chosen.inner_cap
            self._pair_noise, self._noise_relative = chosen.pair_noise, chosen.relative_sd
            with_law = chosen.smooth
        if isinstance(adaptation, Adaptation):
            law: AdaptationLaw | None = AdaptiveStrategy(adaptation)
        elif adaptation is None or isinstance(adaptation, AdaptationLaw):
            law = adaptation
        else:
            raise InvalidParameterError(
                "adaptation must be an Adaptation (the settings of §3.8's strategy) or an "
                "AdaptationLaw (reset, before_step, after_step, signals, events), got "
                f"{type(adaptation).__name__}"
            )
        self.adaptation = adaptation
        self.law = law
        self.adapted_inverse: InverseModel | None = None
        self.discrete_filter: DiscreteFilter | None = None
        self.limits = input_limits(u_limit, self.q, du_limit)
        if estimator is not None:
            if not isinstance(estimator, StateEstimator):
                raise InvalidParameterError(
                    "estimator must implement StateEstimator (order, reset(dt, y0), "
                    f"update(y, u)), got {type(estimator).__name__}"
                )
            if self.formulation is not Formulation.ROBUST or self.structure is not (
                Structure.MODIFIED
            ):
                raise InvalidParameterError(
                    "estimator is used by the robust formulation of the modified structure; "
                    f"got formulation={self.formulation.value!r}, "
                    f"structure={self.structure.value!r}"
                )
            if estimator.order != self.n:
                raise InvalidParameterError(
                    f"estimator has order {estimator.order}; the inverse has order {self.n}"
                )
        self.estimator = estimator
        self.feedback = check_feedback(feedback, estimator, self.noise_sd)
        robust = self.formulation is Formulation.ROBUST
        self.smooth_command = check_smooth(smooth_command, self.noise_sd, law, robust, with_law)
        self._estimate_fb = self.feedback == "estimate"
        self.learning_smoothing = check_int(
            0 if learning_smoothing is None else learning_smoothing, "learning_smoothing", minimum=0
        )
        if self.learning_smoothing and self.formulation is not Formulation.ROBUST:
            raise InvalidParameterError("learning_smoothing needs formulation='robust'")

    # ------------------------------------------------------------------ run
    @exclusive
    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Start a run: discretise the filter at ``dt``, put it at rest at ``y0``.

        Parameters
        ----------
        dt : float
            Sampling period (s).
        y0 : array_like of shape (q,)
            Initial outputs.

        Raises
        ------
        InvalidParameterError
            If ``dt`` is not positive, differs from a given DiscreteFilter's, or the
            filter does not match the plant's outputs and order.
        """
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
            self.discrete_filter = DiscreteFilter(tfs, dt, method=self.discretization)
            _check_filter(
                self.discrete_filter.n_channels, self.discrete_filter.order, self.q, self.n
            )
        self.discrete_filter.reset(y0)
        depth = self.n + 1
        self._past = np.tile(y0, (depth, 1))  # newest first: feature-source outputs
        self._v = y0.copy()
        self._w = np.zeros(self.q)
        self.a = self.a0
        if self.formulation is Formulation.ROBUST:
            bw = self.inner_bandwidth
            if bw is None:
                speed = self.discrete_filter.fastest_pole
                bw = inner_bandwidth_rule(self.n, dt, speed)
                if self._inner_cap is not None:
                    bw = min(bw, self._inner_cap)
                if self._noise_relative is not None and self.estimator is not None:
                    bw = self._noise_bandwidth(bw, dt, speed)
            self.inner_bandwidth_used = bw
            if self.estimator is None:
                self._features = FeatureMap.robust(self.n, dt, bw / dt)
            else:
                self._features = FeatureMap.robust_from_state(self.n, dt, bw / dt)
                match = getattr(self.estimator, "match_bandwidth", None)
                if match is not None:  # an estimator that follows the inner loop
                    match(bw / dt)
                self.estimator.reset(dt, y0.copy())
        else:
            self._features = FeatureMap.dissertation(self.n, dt)
        path = (self.n, dt, self.estimator, self.discrete_filter, self.a0, self.feedback)
        self._u_smoother = sm = smoother(self.smooth_command, self.inner_bandwidth_used, path)
        ff = sm is not None and sm.feedforward and not self._state_inverse
        ff = ff and getattr(self.inverse, "affine", True)  # no root from the last one
        self._ff_filter = self.discrete_filter.fork() if ff else None
        if self.structure is Structure.CLASSIC:
            self._model_stepper = make_stepper(self.model, dt, self.model_integrator)
            self._ym = self._model_stepper.reset(self.model.rest_state(y0))
        if self._state_inverse:
            self._command = StateCommand(self.n, dt, self.inner_bandwidth_used / dt)
        self._k = 0
        self._u_prev = np.zeros(self.q)
        self._d_held = np.zeros(self.q)
        self._limited_prev = False
        self._hold_now = self._holds  # fixed for the run (step asks at every sample)
        self._unlimited = np.zeros(self.q, dtype=bool)
        self._unlimited.flags.writeable = False
        self._last: dict[str, Any] = {}
        self._active = self.inverse
        self.learning_smoothing_used = pairs = self.learning_smoothing
        if self.law is not None:
            if self._pair_noise is not None:  # noise_sd's pairs: in the run's scales
                speed = self.discrete_filter.fastest_pole
                pairs = pair_smoothing_rule(self.n, dt, self._pair_noise, speed, floor=pairs)
                self.learning_smoothing_used = pairs
            self._active = self.adapted_inverse = copy.deepcopy(self.inverse)
            self.law.reset(
                AdaptationContext(
                    *(dt, y0.copy(), self._active, self.n, self.formulation.value, self.a0),
                    pair_smoothing=pairs,
                    output_span=operating_span(self.inverse),
                    filter_speed=self.discrete_filter.fastest_pole,
                    noise_sd=self.noise_sd,
                    input_range=input_bounds(self.inverse),
                )
            )

    def _noise_bandwidth(self, bw: float, dt: float, speed: float) -> float:
        """λΔt under ``noise_sd``: the input smooth, the command in the learned range."""
        path = (self.n, dt, self.estimator, self.discrete_filter, self.a0, self.feedback)
        relative, sd = self._noise_relative, self.noise_sd
        return noisy_inner_bandwidth(bw, speed, path, relative, sd, self.inverse)

    def _reference_output(self) -> np.ndarray:
        return self._ym if self.structure is Structure.CLASSIC else self._v

    @exclusive
    def step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Compute u_k from r_k and the last measured outputs y_{k-1}.

        Parameters
        ----------
        r : array_like of shape (q,)
            Reference r_k.
        y : array_like of shape (q,)
            Last measured outputs y_{k-1}.

        Returns
        -------
        numpy.ndarray of shape (q,)
            The input u_k applied to the plant (after the limits).
        """
        q = self.q
        if not (type(r) is np.ndarray and r.dtype == np.float64 and r.shape == (q,)):
            r = np.asarray(r, dtype=float).reshape(q)
        if not (type(y) is np.ndarray and y.dtype == np.float64 and y.shape == (q,)):
            y = np.asarray(y, dtype=float).reshape(q)
        X = None
        if self._estimate_fb:  # d from the estimate: the feedback path is F E
            X = np.asarray(self.estimator.update(y, self._u_prev), dtype=float)
            d_prev = X[0] - self._v
        else:
            d_prev = y - self._reference_output()  # d_{k-1}
        past = self._past
        past[1:] = past[:-1]
        past[0] = self._ym if self.structure is Structure.CLASSIC else y
        self._k += 1
        law = self.law
        if law is not None:
            self.a = law.before_step(self._k, d_prev, y)
        d_fb = d_prev
        if self._hold_now:
            if self._limited_prev:  # anti-windup: the shortfall under a limit is not d
                d_fb = self._d_held
            self._d_held = d_fb.copy()
        e = r - self.a * d_fb
        V = self.discrete_filter.step_unchecked(e)
        if self._state_inverse:
            D, u_cmd = self._state_step(V)
            lost = False
        else:
            if self.estimator is None:
                D = self._features(V, past, self._w)
            else:
                if X is None:
                    X = np.asarray(self.estimator.update(y, self._u_prev), dtype=float)
                D = self._features(V, X[: self.n], self._w)
            lost = False
            try:
                u_cmd = np.asarray(self._active(D), dtype=float).reshape(self.q)
            except NotInvertibleError:
                if not self._saturates_lost:
                    raise
                u_cmd = self._active.limited_input(D, self.limits.low, self.limits.high)
                lost = True
        if self._u_smoother is not None:  # smooth_command: before the limits
            ff = self._ff_filter
            u_ff = None if ff is None else feedforward_command(self._active, ff, r)
            u_cmd = self._u_smoother.step(u_cmd, u_ff)
        if self.limits.active:
            u, limited = self.limits.apply(u_cmd, self._u_prev, self.dt)
            if lost:
                limited = np.ones(self.q, dtype=bool)
            any_limited = bool(limited.any())
        else:  # read-only False every sample; a lost input saturated at input_range
            limited = np.ones(self.q, dtype=bool) if lost else self._unlimited
            u, any_limited = u_cmd, lost
        self._u_prev = u
        self._limited_prev = any_limited
        self._w = D[:, self.n]
        self._v = v = V[:, 0].copy()
        last = {
            "e": e,
            "V": V,
            "v": v,
            "features": D,
            "u": u,
            "u_command": u_cmd,
            "saturated": limited,
            "a": self.a,
        }
        if self._state_inverse:
            last["x_model"] = self._model_stepper.state  # at t_{k-1}, before this input
        if self.structure is Structure.CLASSIC:
            self._ym = self._model_stepper.step(u)
            last["y_m"] = self._ym
        last["y_model"] = self._reference_output()
        if law is not None:
            law.after_step(e, u, any_limited)
            last.update(law.signals())
        self._last = last
        return u

    def _state_step(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A state inverse on the internal model's state (see ``_state_inverse``).

        The model's output derivatives at t_{k-1} are exact (L_f^i h of its state); the
        inverse is evaluated at the state half an interval on (one Euler half-step with
        the previous input), where the held input acts on average.
        """
        x = self._model_stepper.state
        xi = self._active.derivatives(x)
        w = self._command(V, xi, self._w)
        x_mid = x + 0.5 * self.dt * self.model.ode(x, self._u_prev)
        u = np.asarray(self._active.at_state(x_mid, w), dtype=float).reshape(self.q)
        return np.column_stack([xi, w]), u

    def _state_casadi_step(self) -> StepFunction:
        """The step with the exact inverse on the model's state (``_state_symbolic``)."""
        return state_casadi_step(
            self.inverse,
            self.law,
            (self.model, self._model_stepper, self._command, self.discrete_filter),
            (self.dt, self.a0, self.q, self.n, self.limits),
            (self._v, self._w, self._u_prev),
        )

    @property
    def _holds(self) -> bool:
        """Whether the anti-windup hold of d is in force (modified structure, limits)."""
        return self.anti_windup and self.limits.active and self.structure is Structure.MODIFIED

    @property
    def _saturates_lost(self) -> bool:
        """Whether a lost input saturates: under u_limit, or a root search's input_range."""
        lim, inv = self.limits, self._active
        if not (self.anti_windup and hasattr(inv, "limited_input")):
            return False
        bounded = np.isfinite(lim.low).any() or np.isfinite(lim.high).any()
        return bool(bounded or (not inv.affine and inv.limit_corners(lim.low, lim.high)))

    def domain_events(self, signals: Mapping[str, np.ndarray], t: np.ndarray) -> list[DomainEvent]:
        """Where the inverse's features left its learned region during a run.

        Parameters
        ----------
        signals : mapping
            The run's recorded signals (``features`` of shape (N, q, n + 1)).
        t : numpy.ndarray of shape (N,)
            The samples' times.

        Returns
        -------
        list of DomainEvent
            Empty for an inverse without a learned region (e.g. the exact one).
        """
        inverse = self.adapted_inverse or self.inverse
        report, D = getattr(inverse, "domain_events", None), signals.get("features")
        if report is None or D is None or len(D) == 0:
            return []
        on_state = {"x": signals.get("x_model")} if getattr(inverse, "needs_state", False) else {}
        return report(np.asarray(D, dtype=float), np.asarray(t, dtype=float)[: len(D)], **on_state)

    @property
    def compile_by_default(self) -> bool:
        """Whether ``simulate(engine="auto")`` compiles this controller: always.

        With §3.8's strategy the step is staged (its covariances updated in place), and
        "auto" runs it only in the C loop, which needs a C compiler; without one, or
        with ``jit=False``, "auto" keeps the Python loop (CasADi's ``mapaccum`` copies
        the covariances every sample and measured slower than the Python path:
        ``benchmarks/bench_compiled.py``).
        """
        return True

    def casadi_step(self) -> StepFunction:
        """Return the step as one CasADi function, from the state ``reset`` left.

        The compiled loop (``simulate(..., engine="casadi")``) and the C export use it;
        the equations are :meth:`step`'s (:mod:`~nimc_toolbox.controllers._nimc_symbolic`).
        With §3.8's :class:`AdaptiveStrategy` on a :class:`FuzzyInverse` the monitor and
        RLS are part of the step (:mod:`~nimc_toolbox.controllers._strategy_symbolic`);
        its ``finish`` leaves :attr:`adapted_inverse` and the events as the Python path
        does; its ``staged`` form (:class:`~nimc_toolbox.controllers.StagedStep`, RLS in
        place outside CasADi) is what the C export and the C loop run.

        Returns
        -------
        StepFunction

        Raises
        ------
        NotCompilableError
            With a law other than :class:`AdaptiveStrategy` (e.g. ``ContinuousRLS``),
            the strategy on an inverse other than a :class:`FuzzyInverse` or with
            ``smooth_command`` (these run on the Python path), an inverse without
            ``casadi_function``, or before the first :meth:`reset`.
        """
        if self.discrete_filter is None:
            raise NotCompilableError("casadi_step needs a reset(dt, y0) first")
        if (sm := self._u_smoother) is not None and (self.law or self._state_inverse):
            raise NotCompilableError("smooth_command with adaptation runs on the Python path")
        if self._state_inverse:
            return self._state_casadi_step()
        est_fn = None
        if self.estimator is not None:
            make_est = getattr(self.estimator, "casadi_update", None)
            if make_est is None:
                raise NotCompilableError(
                    f"the estimator {self.estimator!r} has no casadi_update(); the NIMC with "
                    "it runs on the Python path"
                )
            est_fn, est_x = make_est(self.q)
        law = None
        if self.law is not None:
            active = self._active
            if not isinstance(self.law, AdaptiveStrategy) or not isinstance(active, FuzzyInverse):
                raise NotCompilableError(
                    "the adaptive NIMC compiles only §3.8's AdaptiveStrategy on a FuzzyInverse; "
                    f"{type(self.law).__name__} on {type(active).__name__} runs on the "
                    "Python path"
                )
            law = SymbolicStrategy(self.law, active, self.q, self.n)
        make = getattr(self.inverse, "casadi_function", None)
        if make is None:
            raise NotCompilableError(
                f"the inverse {type(self.inverse).__name__} has no casadi_function()"
            )
        inverse = getattr(self.inverse, "casadi_block", make)() if law is None else make()
        classic = self.structure is Structure.CLASSIC
        name = repr(self.inverse).replace("{", "{{").replace("}", "}}")  # a format string
        parts = [
            self.discrete_filter.state,
            self._past.ravel(),
            self._v,
            self._w,
            self._u_prev,
        ]
        if classic:
            parts.append(self._model_stepper.internal_state)
        if est_fn is not None:
            parts.append(est_x)
        hold = self._holds
        if hold:
            parts += [self._d_held, [float(self._limited_prev)]]
        limited_inverse = None
        if law is None and self._saturates_lost:
            make_limited = getattr(self.inverse, "casadi_limited_function", None)
            if make_limited is None:
                raise NotCompilableError(
                    f"the inverse {type(self.inverse).__name__} saturates under u_limit on "
                    "the Python path only (it has no casadi_limited_function())"
                )
            limited_inverse = make_limited(self.limits.low, self.limits.high)
        # an unrolled Newton inverse starts from its previous root, carried in the state
        starts = law is None and inverse.n_in() == 2
        if starts:
            parts.append(self.inverse.compiled_start())
        if sm is not None:
            parts.append(sm.state(self.q))
            if self._ff_filter is not None:
                parts.append(self._ff_filter.state)
        blocks = NIMCBlocks(
            inverse_start=starts,
            filter_step=self.discrete_filter.casadi_block(),
            features=self._features.casadi_block(self.q),
            inverse=inverse,
            limits=self.limits,
            dt=self.dt,
            a=self.a0,
            q=self.q,
            n=self.n,
            model_step=self._model_stepper.step_function if classic else None,
            model_p=self.model.p if classic else None,
            inverse_fault=(
                f"NotInvertibleError: {name} has no finite input at D = "
                "{features} (authority below its threshold or a non-finite output; "
                "compiled step)"
            ),
            law=law,
            estimator=est_fn,
            hold=hold,
            limited_inverse=limited_inverse,
            estimate_feedback=self._estimate_fb,
            smoother_pole=None if sm is None else sm.pole,
            smoother_order=0 if sm is None else sm.order,
            smoother_feedforward=self._ff_filter is not None,
        )
        if law is None:
            step = nimc_step_function(blocks, np.concatenate(parts))
            if not starts:
                return step
            return dataclasses.replace(step, check=self.inverse.compiled_check)
        step = nimc_step_function(blocks, np.concatenate([*parts, law.x0]))
        strategy, adapted, dt, nl = self.law, self._active, self.dt, law.n_states

        def finish(x_final: np.ndarray, signals: dict[str, np.ndarray]) -> None:
            law.write_back(x_final[-nl:], signals, strategy, adapted, dt)

        return dataclasses.replace(step, finish=finish, expand=False)

    def signals(self) -> Mapping[str, Any]:
        """Signals of the last step.

        ``e`` (q,), ``V`` (q, n + 1: v and its derivatives), ``v`` (q,), ``features``
        (q, n + 1: what the inverse saw), ``u`` (q,: applied), ``u_command`` (q,: the
        inverse's output before the limits), ``saturated`` (q,: a limit acted), ``a``,
        ``y_model`` (the output
        the feedback compares y with: v, or y_m in the classic structure, so
        d_k = y_k - y_model_k), ``y_m`` (classic structure) and the adaptation law's
        signals (``pcf``, ``adapting``, ``event_mask`` for §3.8's strategy); with an
        inverse evaluated on a state, ``x_model`` (n,: the internal model's state at
        t_{k-1}).
        """
        return self._last

    def desired_output(self, r: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """Compute y_d = F(r) from rest at ``y0``, with a fresh copy of the discretised filter.

        Parameters
        ----------
        r : array_like of shape (N + 1, q)
            The reference on the run's time grid (row 0 is not used).
        y0 : array_like of shape (q,)
            The outputs at rest at the start.

        Returns
        -------
        numpy.ndarray of shape (N + 1, q)
            y_d; row 0 is ``y0``.

        Raises
        ------
        InvalidParameterError
            Before the first :meth:`reset` (the filter is discretised there).
        """
        if self.discrete_filter is None:
            raise InvalidParameterError("desired_output needs a reset(dt, y0) first")
        return desired_response(self.discrete_filter, r, y0)

    @property
    def events(self) -> list[Event]:
        """The adaptation law's decisions in the last run (empty without adaptation)."""
        return list(self.law.events) if self.law is not None else []

    def __repr__(self) -> str:
        extra = ", adaptive" if self.adaptation is not None else ""
        if self.estimator is not None:
            extra += f", estimator={self.estimator!r}"
        if self.limits.active:
            extra += f", {self.limits.describe()}"
        if not self.anti_windup:
            extra += ", anti_windup=False"
        return (
            f"NIMC({self.inverse!r}, formulation={self.formulation.value!r}, a={self.a0:g}, "
            f"structure={self.structure.value!r}{extra})"
        )


def _check_filter(channels: int, order: int, q: int, n: int) -> None:
    if channels != q:
        raise InvalidParameterError(f"filter has {channels} channels for {q} plant outputs")
    if order != n:
        raise InvalidParameterError(
            f"filter order {order} differs from the plant order {n}; §3.7 asks for equal orders"
        )
