"""§3.8's adaptive strategy as an :class:`~nimc_toolbox.controllers.AdaptationLaw`.

Per sample the :class:`~nimc_toolbox.controllers.StabilityMonitor` updates the pseudo
gain (eq 3.35), applies the stability criterion (eq 3.33, a = 1/(pcf K) by eq 3.34) and
the large-error criterion; while it says "adapt", every FBF model of the inverse takes
one RLS step with forgetting (eq 2.51) towards the newest learning pair
(:class:`~nimc_toolbox.controllers._learning.LearningPairs`). See
:class:`~nimc_toolbox.controllers.Adaptation` for the settings.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..exceptions import InvalidParameterError, UnitScaleWarning
from ._adaptation import Adaptation, Event, StabilityMonitor, output_scale
from ._learning import LearningPairs
from ._pair_filter import FilteredPairs, pair_filter_rule
from ._protocols import AdaptationContext, AdaptiveInverse, CovarianceReset

__all__ = ["AdaptiveStrategy", "input_guard_range", "learning_pairs"]


def input_guard_range(settings: Adaptation, context: AdaptationContext) -> np.ndarray | None:
    """The input range (q, 2) outside which no pair is learned from, or None.

    Parameters
    ----------
    settings : Adaptation
        ``input_guard`` False: None.
    context : AdaptationContext
        Its ``input_range`` (the plant's, as the inverse states it).

    Returns
    -------
    numpy.ndarray of shape (q, 2) or None
    """
    rng = getattr(context, "input_range", None)
    if not settings.input_guard or rng is None:
        return None
    q = np.asarray(context.y0).size
    pairs = np.asarray(rng, dtype=float).reshape(-1, 2)
    if pairs.shape[0] != q:
        raise InvalidParameterError(
            f"the inverse's input_range has {pairs.shape[0]} pairs; the loop has {q} inputs"
        )
    return pairs


def _in_output_units(settings: Adaptation, scale: np.ndarray) -> Adaptation:
    """The settings with one output scale folded into its thresholds (else unchanged)."""
    s0 = float(scale[0])
    if s0 == 1.0 or not np.all(scale == s0):
        return settings

    def times(v: float | None) -> float | None:
        return None if v is None else v * s0

    return dataclasses.replace(
        settings,
        error_threshold=times(settings.error_threshold),
        maxe_floor=times(settings.maxe_floor),
        maxd0=settings.maxd0 * s0,
        maxe0=settings.maxe0 * s0,
        dead_zone=times(settings.dead_zone),
        scale=1.0,
    )


def learning_pairs(
    settings: Adaptation, context: AdaptationContext, scale: np.ndarray
) -> LearningPairs | FilteredPairs:
    """The run's learning pairs: ``settings.pairs`` "window" or "filter" (its w by the rule).

    Parameters
    ----------
    settings : Adaptation
    context : AdaptationContext
    scale : numpy.ndarray of shape (q,)
        The output scale s_i (the noise rule's unit).

    Returns
    -------
    LearningPairs or FilteredPairs
    """
    if settings.pairs == "window":
        smoothing = getattr(context, "pair_smoothing", 0)
        return LearningPairs(
            context.order, context.formulation, context.dt, context.y0, smoothing=smoothing
        )
    speed = getattr(context, "filter_speed", None)
    if speed is None:
        raise InvalidParameterError(
            "Adaptation(pairs='filter') needs the reference filter's speed in the "
            "AdaptationContext (filter_speed), got None"
        )
    sd = getattr(context, "noise_sd", None)
    relative = None if sd is None else float(np.max(np.asarray(sd, dtype=float) / scale))
    w = pair_filter_rule(context.order, context.dt, speed, relative, settings.pair_bandwidth)
    return FilteredPairs(context.order, context.dt, context.y0, w)


class AdaptiveStrategy:
    """The adaptive strategy of §3.8 (Fig. 3.10-3.11).

    Parameters
    ----------
    settings : Adaptation, optional
        Default ``Adaptation()``.
    """

    def __init__(self, settings: Adaptation | None = None) -> None:
        self.settings = settings if settings is not None else Adaptation()
        self.monitor = StabilityMonitor(self.settings)
        self._adapting = False
        self.rls_update = False

    def reset(self, context: AdaptationContext) -> None:
        """Start a run: monitor at rest; covariance reset of the inverse if configured."""
        y0 = np.asarray(context.y0, dtype=float)
        self.scale = output_scale(self.settings, context.output_span, y0.size)
        if self.settings.scale is None and context.output_span is None:
            warnings.warn(
                f"the inverse {type(context.inverse).__name__} states no operating_range, "
                "so Adaptation's thresholds are in output units (scale 1): give "
                "Adaptation(scale=<the output's span>) or an inverse with an "
                "operating_range (identify and identify_from_data set it)",
                UnitScaleWarning,
                stacklevel=2,
            )
        self.monitor.settings = self.effective_settings = _in_output_units(
            self.settings, self.scale
        )
        # one scale for all outputs: the thresholds are scaled, the signals are not (the
        # same arithmetic in every engine); else d / s as d * (1 / s) in every engine
        uniform = bool(np.all(self.scale == self.scale[0]))
        self.inverse_scale = np.ones_like(self.scale) if uniform else 1.0 / self.scale
        self._unit = bool(np.all(self.inverse_scale == 1.0))
        self.monitor.reset()
        self.dt = context.dt
        self.inverse = context.inverse
        self._pairs = learning_pairs(self.settings, context, self.scale)
        self._e = np.zeros_like(y0)
        self._can_learn = isinstance(self.inverse, AdaptiveInverse)
        self._adapting = False
        self.input_range = input_guard_range(self.settings, context)
        if isinstance(self.inverse, CovarianceReset) and self.settings.covariance:
            self.inverse.reset_covariance(self.settings.covariance)

    def before_step(self, k: int, d: np.ndarray, y: np.ndarray) -> float:
        """Monitor d_{k-1} and the last e; learn from the newest pair while adapting."""
        mon = self.monitor
        pair = self._pairs.add_output(y)
        if self._unit:
            self._adapting = adapt = mon.observe(k, k * self.dt, d, self._e)
        else:
            w = self.inverse_scale
            self._adapting = adapt = mon.observe(k, k * self.dt, d * w, self._e * w)
        self.rls_update = bool(adapt and self._can_learn and pair is not None)
        if self.rls_update:
            self.inverse.update(pair[0], pair[1], self.settings.forgetting)
            mon.updated()
        return mon.a

    def after_step(self, e: np.ndarray, u: np.ndarray, saturated: bool) -> None:
        """Remember e_k (the monitor's next input) and u_k (a future target unless limited).

        u_k is not learned from when a limit acted or, with ``input_guard``, when it lies
        outside the plant's input range (:attr:`input_range`).
        """
        self._e = e
        usable = not saturated
        rng = self.input_range
        if usable and rng is not None:  # outside the plant's input range: a wrong pair
            usable = bool(np.all((u >= rng[:, 0]) & (u <= rng[:, 1])))
        self._pairs.add_input(u, usable=usable)

    @property
    def pairs(self) -> LearningPairs | FilteredPairs:
        """The learning-pair window of the current run (after :meth:`reset`)."""
        return self._pairs

    @property
    def last_error(self) -> np.ndarray:
        """e_{k-1}, the filter input the monitor sees at the next sample (a copy)."""
        return np.array(self._e, dtype=float)

    @property
    def can_learn(self) -> bool:
        """Whether the run's inverse can be adapted (it has ``update``)."""
        return self._can_learn

    def signals(self) -> Mapping[str, Any]:
        """``pcf``, ``adapting``, ``event_mask`` (bits of :class:`EventKind`), ``rls_update``.

        ``adapting`` is the monitor's decision of the sample (also under a supervisor,
        which asks the monitor itself), ``rls_update`` whether an RLS step was handed to
        the inverse.
        """
        mon = self.monitor
        return {
            "pcf": mon.pcf,
            "adapting": mon.adapting,
            "event_mask": mon.event_mask,
            "rls_update": self.rls_update,
        }

    @property
    def events(self) -> list[Event]:
        """The monitor's decisions in the current run."""
        return list(self.monitor.events)

    def __repr__(self) -> str:
        return f"AdaptiveStrategy({self.settings!r})"
