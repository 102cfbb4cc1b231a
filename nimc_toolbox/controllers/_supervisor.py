"""A supervisor on §3.8's adaptive strategy: never worse than the identified model.

:class:`SupervisedStrategy` runs the dissertation's strategy (the same
:class:`~nimc_toolbox.controllers.StabilityMonitor`: eq 3.33-3.35, the large-error
criterion, RLS with forgetting eq 2.51) and guards every RLS step:

1. **Where it learns.** No step from a saturated input (its pair is unusable, as in
   the literal strategy), none while a feature of the pair lies outside the model's
   learned region (the FBF's data range, ``input_range_``: outside it the Gaussians are
   flat and RLS would move rules that never saw data) and none while max_i |d_i| / s_i
   exceeds ``max_error`` (the loop has lost the plant; learning then chases transients).
   With the sensor's ``noise_sd`` given, none from a pair whose input the model already
   predicts within the noise its features carry (a dead zone on the prediction error,
   the textbook robust-RLS dead zone).
2. **Bounded parameters.** After each step theta is projected on the box
   theta_0 +- ``radius`` * max|theta_0| around the identified parameters (projection
   keeps RLS's convergence inside the box and bounds the inverse everywhere).
3. **RLS health.** A step that leaves theta or Q non-finite, or Q's trace above
   ``trace_limit`` times its start, is undone and Q reset (``covariance``).
4. **Fallback.** The adapted and the identified model both predict every usable pair's
   input; exponentially weighted over ``window`` pairs, when the adapted model's squared
   prediction error exceeds ``fallback_ratio`` times the identified model's, theta
   returns to theta_0 (and Q is reset) and nothing is learned for ``cooldown`` pairs
   (the loop runs the identified inverse meanwhile): the identified model's error on the
   current plant is the fixed loop's expected error, so the adaptive loop's inverse is never
   worse than the fixed one's for long. The same happens when max_i |d_i| / s_i exceeds
   ``max_error`` (with learning frozen until it is back below).

The supervised step exists on the Python path only: ``simulate(engine="auto")`` runs a
loop with it there (its ``casadi_step`` raises
:class:`~nimc_toolbox.exceptions.NotCompilableError`). Every intervention is recorded
(:attr:`SupervisedStrategy.interventions`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import check_finite_scalar, check_int, check_positive
from ..exceptions import InvalidParameterError, NimcError
from ._adaptation import Adaptation, Event
from ._protocols import AdaptationContext, AdaptiveInverse
from ._strategy import AdaptiveStrategy

__all__ = ["Intervention", "SupervisedStrategy", "Supervision"]


@dataclass(frozen=True)
class Supervision:
    """Settings of :class:`SupervisedStrategy` (see the module docstring).

    Attributes
    ----------
    radius : float, default 20.0
        Half width of the projection box, as a multiple of max|theta_0| per model, > 0
        (measured: a 27-rule pendulum model tracking Table 4.3's plant needed
        max|theta| = 28 max|theta_0| on its weakly excited edge rules; a box of 5 made
        that run's MSE 2.5 instead of 4.9e-6, while blown-up runs reach 1e10).
    fallback_ratio : float, default 1.0
        Revert to theta_0 when the adapted model's weighted squared prediction error
        exceeds this many times the identified model's, > 0.
    window : int, default 50
        Pairs of the exponential weighting of the prediction errors (and the pairs
        learnt before the fallback may act), >= 1.
    max_error : float, default 2.0
        max_i |d_i| / s_i (s_i the operating span) above which the loop counts as lost:
        theta back to theta_0, no learning until it is below again, > 0 (measured: 0.5
        froze the learning a poor model needs on a drifted plant, MSE 0.1 instead of
        5.9e-7).
    trace_limit : float, default 1e3
        Largest trace(Q) relative to its start before a step is undone, > 1.
    in_region : bool, default True
        Learn only from pairs inside the models' learned region.
    region_margin : float, default 0.5
        The learned region: each feature's data range widened by this fraction of its
        span on each side (beyond it the Gaussians are flat), >= 0.
    noise_sd : float, sequence of float or None, default None
        The sensor's noise sd per output (output units). Given: a **dead zone on the
        prediction error** (step 1): no step from a pair whose input every model
        output already predicts within ``prediction_dead_zone`` times the noise that
        the pair's features carry, sqrt(sum_il (du_j/dD_il σ_i ||W_l||)²) (W the
        pairs' derivative weights, the derivative of the inverse by finite
        differences). None: off.
    prediction_dead_zone : float, default 3.0
        That multiple, >= 0 (measured with ``NIMC(noise_sd=)`` at 1e-3 rad: Table 4.3's
        adaptive MSE 1.4e-3 -> 6.4e-4, Table 4.2's 3.6e-5 -> 2.9e-5).
    cooldown : int, default 10
        Pairs after a fallback (or a "lost" restore) during which nothing is learned:
        the loop runs the identified inverse, as the fixed loop does, before RLS may
        move it again, >= 0. 0: learn again at once (the first release's supervisor).
        Measured (fixed loop: 0.0694 / 0.415 on a chattering fan in ms, nominal / its
        gain drifted 20 %): 0 gave 0.363 / diverged, 10 gave 0.080 / 0.624, 50 gave
        0.0725 / 0.482 but let Table 4.2's pendulum with lambda = 0.9 leave its band
        (MSE 0.0078; 0: 3.9e-5, 10: 3.9e-5).
    """

    radius: float = 20.0
    fallback_ratio: float = 1.0
    window: int = 50
    max_error: float = 2.0
    trace_limit: float = 1e3
    in_region: bool = True
    region_margin: float = 0.5
    noise_sd: float | tuple[float, ...] | None = None
    prediction_dead_zone: float = 3.0
    cooldown: int = 10

    def __post_init__(self) -> None:
        check_int(self.cooldown, "cooldown", minimum=0)
        if self.noise_sd is not None:
            sd = np.atleast_1d(np.asarray(self.noise_sd, dtype=float))
            if sd.ndim != 1 or not np.all(np.isfinite(sd)) or np.any(sd < 0):
                raise InvalidParameterError(
                    f"noise_sd must be a number >= 0 or one per output, got {self.noise_sd!r}"
                )
            object.__setattr__(
                self, "noise_sd", float(sd[0]) if sd.size == 1 else tuple(sd.tolist())
            )
        if not check_finite_scalar(self.prediction_dead_zone, "prediction_dead_zone") >= 0:
            raise InvalidParameterError(
                f"prediction_dead_zone must be >= 0, got {self.prediction_dead_zone!r}"
            )
        if not check_finite_scalar(self.region_margin, "region_margin") >= 0:
            raise InvalidParameterError(f"region_margin must be >= 0, got {self.region_margin!r}")
        for name in ("radius", "fallback_ratio", "max_error"):
            check_positive(getattr(self, name), name)
        check_int(self.window, "window", minimum=1)
        if not check_finite_scalar(self.trace_limit, "trace_limit") > 1:
            raise InvalidParameterError(f"trace_limit must be > 1, got {self.trace_limit!r}")
        if not isinstance(self.in_region, bool):
            raise InvalidParameterError(f"in_region must be True or False, got {self.in_region!r}")


@dataclass(frozen=True)
class Intervention:
    """One act of the supervisor.

    Attributes
    ----------
    k : int
        Sample.
    t : float
        Time (s).
    kind : str
        "fallback" (adapted model worse than the identified one), "lost" (error above
        ``max_error``), "health" (a step undone), "projection" (theta clipped; recorded
        once per episode of clipping).
    detail : str
    """

    k: int
    t: float
    kind: str
    detail: str


class SupervisedStrategy:
    """§3.8's adaptive strategy under a supervisor (an ``AdaptationLaw``).

    Parameters
    ----------
    adaptation : Adaptation, optional
        The strategy's settings (default ``Adaptation()``).
    supervision : Supervision, optional
        The supervisor's (default ``Supervision()``).

    Attributes
    ----------
    interventions : list of Intervention
        The supervisor's acts in the current run.
    n_skipped : dict of str to int
        Learning steps the supervisor did not take, by reason ("region", "lost", "cooldown",
        "noise").
    """

    def __init__(
        self, adaptation: Adaptation | None = None, supervision: Supervision | None = None
    ) -> None:
        if adaptation is not None and not isinstance(adaptation, Adaptation):
            raise InvalidParameterError(
                f"adaptation must be an Adaptation, got {type(adaptation).__name__}"
            )
        if supervision is not None and not isinstance(supervision, Supervision):
            raise InvalidParameterError(
                f"supervision must be a Supervision, got {type(supervision).__name__}"
            )
        self.settings = adaptation if adaptation is not None else Adaptation()
        self.supervision = supervision if supervision is not None else Supervision()
        self.strategy = AdaptiveStrategy(self.settings)
        self.interventions: list[Intervention] = []
        self.n_skipped = {"region": 0, "lost": 0}

    # ------------------------------------------------------------------ run
    def reset(self, context: AdaptationContext) -> None:
        """Start a run: the strategy's reset, theta_0 and Q_0 remembered.

        Parameters
        ----------
        context : AdaptationContext
            The run's sampling period, initial outputs, inverse and operating span.
        """
        self.strategy.reset(context)
        self.dt = context.dt
        self.inverse = context.inverse
        self.interventions = []
        self.n_skipped = {"region": 0, "lost": 0}
        self._can_learn = isinstance(self.inverse, AdaptiveInverse) and hasattr(
            self.inverse, "models"
        )
        self._fixed = copy.deepcopy(self.inverse) if self._can_learn else None
        if self._can_learn:
            models = self.inverse.models
            self._theta0 = [np.array(m.theta_, dtype=float) for m in models]
            self._Q0 = [np.array(m.Q_, dtype=float) for m in models]
            self._trace0 = [float(np.trace(Q)) for Q in self._Q0]
            r = self.supervision.radius
            self._box = [r * max(float(np.max(np.abs(t))), 1e-12) for t in self._theta0]
            self._ranges = []
            for m in models:
                rng = np.asarray(m.input_range_, dtype=float)
                pad = self.supervision.region_margin * (rng[:, 1] - rng[:, 0])
                self._ranges.append(np.column_stack([rng[:, 0] - pad, rng[:, 1] + pad]))
        self._feature_noise = None
        if self.supervision.noise_sd is not None:
            gains = self.strategy.pairs.noise_gains()  # (n + 1,): ||W_i|| for a window
            sd = np.broadcast_to(np.asarray(self.supervision.noise_sd, float), context.y0.shape)
            self._feature_noise = sd[:, None] * gains[None, :]  # (q, n+1)
            self.n_skipped["noise"] = 0
        self._err_adapted = 0.0
        self._err_fixed = 0.0
        self._n_pairs = 0
        self._lost = False
        self._projecting = False
        self._fallback = False
        self._updated = False
        self._cool = 0
        self.n_skipped["cooldown"] = 0

    def before_step(self, k: int, d: np.ndarray, y: np.ndarray) -> float:
        """Monitor d_{k-1}; learn from the newest pair when the supervisor allows it.

        Parameters
        ----------
        k : int
            The sample number, from 1.
        d : numpy.ndarray of shape (q,)
            Feedback signal d_{k-1}.
        y : numpy.ndarray of shape (q,)
            Measured outputs y_{k-1}.

        Returns
        -------
        float
            The gain ``a`` for e_k = r_k - a d_{k-1} (eq 3.34 while a hold lasts).
        """
        strat, mon, sup = self.strategy, self.strategy.monitor, self.supervision
        w = strat.inverse_scale
        pair = strat.pairs.add_output(y)
        adapt = mon.observe(k, k * self.dt, d * w, strat.last_error * w)
        dn = d / strat.scale
        self._fallback = False
        self._updated = False
        lost = float(np.max(np.abs(dn))) > sup.max_error
        if lost and not self._lost and self._can_learn:
            self._restore(k, "lost", f"max |d| / span = {float(np.max(np.abs(dn))):.3g}")
        self._lost = lost
        if pair is None or not self._can_learn:
            return mon.a
        D, u = pair
        self._track(k, D, u)
        if not adapt:
            return mon.a
        if lost:
            self.n_skipped["lost"] += 1
            return mon.a
        if self._cool > 0:  # after a fallback: the identified inverse for a while
            self._cool -= 1
            self.n_skipped["cooldown"] += 1
            return mon.a
        if sup.in_region and not self._inside(D):
            self.n_skipped["region"] += 1
            return mon.a
        if self._feature_noise is not None and self._within_noise(D, u):
            self.n_skipped["noise"] += 1
            return mon.a
        self._updated = self._learn(k, D, u)
        mon.updated()
        return mon.a

    def after_step(self, e: np.ndarray, u: np.ndarray, saturated: bool) -> None:
        """Remember e_k and u_k (a future learning target unless a limit acted).

        Parameters
        ----------
        e : numpy.ndarray of shape (q,)
            Filter input e_k.
        u : numpy.ndarray of shape (q,)
            The input the plant is given.
        saturated : bool
            Whether a limit acted; then ``u`` is never learned from.
        """
        self.strategy.after_step(e, u, saturated)

    # ------------------------------------------------------------------ guards
    def _inside(self, D: np.ndarray) -> bool:
        for k, rng in enumerate(self._ranges):
            x = self.inverse.features(D, k)
            if np.any(x < rng[:, 0]) or np.any(x > rng[:, 1]):
                return False
        return True

    def _within_noise(self, D: np.ndarray, u: np.ndarray) -> bool:
        """Whether every input's prediction error lies within the pair's noise (step 1)."""
        try:
            c0 = np.asarray(self.inverse(D), dtype=float).reshape(-1)
            var = np.zeros_like(c0)
            for i, j in np.ndindex(D.shape):
                h = 1e-6 * max(1.0, abs(float(D[i, j])))
                Dh = D.copy()
                Dh[i, j] += h
                jac = (np.asarray(self.inverse(Dh), dtype=float).reshape(-1) - c0) / h
                var += (jac * self._feature_noise[i, j]) ** 2
        except NimcError:
            return False
        limit = self.supervision.prediction_dead_zone * np.sqrt(var)
        return bool(np.all(np.abs(np.asarray(u, dtype=float).reshape(-1) - c0) <= limit))

    def _track(self, k: int, D: np.ndarray, u: np.ndarray) -> None:
        """Weighted squared prediction errors of the adapted and the identified model."""
        if self._fixed is None:
            return
        try:
            ea = float(np.sum((np.asarray(self.inverse(D)) - u) ** 2))
            ef = float(np.sum((np.asarray(self._fixed(D)) - u) ** 2))
        except NimcError:
            return
        w = 1.0 / self.supervision.window
        self._err_adapted += w * (ea - self._err_adapted)
        self._err_fixed += w * (ef - self._err_fixed)
        self._n_pairs += 1
        worse = self._err_adapted > self.supervision.fallback_ratio * self._err_fixed
        if self._n_pairs >= self.supervision.window and worse and self._moved():
            self._restore(
                k,
                "fallback",
                f"adapted model's prediction error {math.sqrt(self._err_adapted):.3g} > "
                f"identified model's {math.sqrt(self._err_fixed):.3g} (rms)",
            )
            self._err_adapted = self._err_fixed
            self._fallback = True

    def _moved(self) -> bool:
        return any(
            not np.array_equal(m.theta_, t0)
            for m, t0 in zip(self.inverse.models, self._theta0, strict=True)
        )

    def _learn(self, k: int, D: np.ndarray, u: np.ndarray) -> bool:
        models = self.inverse.models
        saved = [(m.theta_.copy(), m.Q_.copy()) for m in models]
        try:
            self.inverse.update(D, u, self.settings.forgetting)
            healthy = all(
                np.all(np.isfinite(m.theta_))
                and np.all(np.isfinite(m.Q_))
                and float(np.trace(m.Q_)) <= self.supervision.trace_limit * tr0
                for m, tr0 in zip(models, self._trace0, strict=True)
            )
            why = "theta or Q not finite, or trace(Q) above its limit"
        except NimcError as exc:
            healthy, why = False, str(exc)
        if not healthy:
            for m, (theta, _), Q0 in zip(models, saved, self._Q0, strict=True):
                m.theta_[...] = theta
                m.Q_[...] = Q0
            self._event(k, "health", f"RLS step undone, Q reset: {why}")
            return False
        clipped = False
        for m, t0, box in zip(models, self._theta0, self._box, strict=True):
            lo, hi = t0 - box, t0 + box
            if np.any(m.theta_ < lo) or np.any(m.theta_ > hi):
                np.clip(m.theta_, lo, hi, out=m.theta_)
                clipped = True
        if clipped and not self._projecting:
            self._event(k, "projection", "theta clipped to the box around theta_0")
        self._projecting = clipped
        return True

    def _restore(self, k: int, kind: str, detail: str) -> None:
        for m, t0, Q0 in zip(self.inverse.models, self._theta0, self._Q0, strict=True):
            m.theta_[...] = t0
            m.Q_[...] = Q0
        self._cool = self.supervision.cooldown
        self._event(k, kind, detail)

    def _event(self, k: int, kind: str, detail: str) -> None:
        self.interventions.append(Intervention(k, k * self.dt, kind, detail))

    # ------------------------------------------------------------------ records
    def signals(self) -> Mapping[str, Any]:
        """The strategy's signals, ``fallback`` (the supervisor reverted) and ``rls_update``.

        ``rls_update`` is whether the supervisor let an RLS step through this sample.
        """
        return {
            **self.strategy.signals(),
            "fallback": self._fallback,
            "rls_update": self._updated,
        }

    @property
    def events(self) -> list[Event]:
        """The strategy's decisions (the supervisor's acts are :attr:`interventions`)."""
        return self.strategy.events

    def __repr__(self) -> str:
        return f"SupervisedStrategy({self.settings!r}, {self.supervision!r})"
