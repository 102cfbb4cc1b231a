"""The decisions of §3.8's adaptive strategy (Fig. 3.10-3.11): settings, events, monitor.

The law that acts on them (learning included) is
:class:`~nimc_toolbox.controllers.AdaptiveStrategy`; this module holds the pure
decision logic.

Per sample, with d_{k-1} and e_{k-1} the feedback signal and filter input of the last
sample:

1. **Pseudo gain** (eq 3.35): maxd = max(maxd, max_i |d_i|), maxe = max(maxe, max_i |e_i|)
   (updated *before* the check), pcf = maxd / max(maxe, ``maxe_floor``). The floor is
   this toolbox's: with maxd0 = maxe0 the printed ratio is 1 at the first sample, and
   eq 3.33 fires at t = dt on round-off (``maxe_floor=None`` is eq 3.35 as printed).
   For several outputs there is one scalar pcf and one ``a`` (the max over channels of
   eq 3.35).
2. **Stability criterion** (eq 3.33): a pcf K < 1. When it fails, a = 1 / (pcf K)
   (eq 3.34) is held for ``hold_steps`` samples while the fuzzy inverse adapts, then
   a = 1 again. During the hold eq 3.33 is not evaluated (the seed: "a is reduced and
   stays the same for a number of consecutive time steps"); ``recheck=True`` evaluates
   it at every sample of the hold too, so ``a`` follows a growing pcf down (and the
   hold restarts).
3. **Large-error criterion**: the inverse also adapts while max_i |d_i| / s_i >
   ``error_threshold`` (``None``: the criterion is off, and only eq 3.33's holds start
   learning), with s_i the output scale below.
   A **dead zone** (``dead_zone``, off by default) suppresses learning while
   max_i |d_i| / s_i <= ``dead_zone``: an error within the noise level is not learned.
4. **Learning** (Fig. 3.9, general learning architecture): the features rebuilt from the
   measured outputs of a past interval
   (:func:`~nimc_toolbox.controllers._features.realized_weights`) and the input applied
   on it form one RLS step with forgetting (eq 2.51) of every FBF model. A pair whose
   input was saturated, or (``input_guard``, this toolbox's) lay outside the plant's
   input range, is not learned from.
5. **Resets**: maxd, maxe (and so pcf) return to their small initial values once per
   adaptation episode, when a stretch of adapting samples ends (``reset="episode"``), or
   after every update as the seed literally says (``reset="update"``); the latter blinds
   the monitor while it adapts.

Why eq 3.33 rarely acts in chapter 4's runs (measured by ``nimc reproduce``, see its
report): in the modified structure e = r - a d, so while d is small pcf is about
|d| / |r|, and once d dominates |e| is about a |d| and a pcf tends to 1. The criterion
therefore fails only when |d| has grown to about |r| / K; the large-error criterion
(1e-3) starts RLS far earlier.

**Units.** d, e, the thresholds, ``maxd0``, ``maxe0`` and ``maxe_floor`` are in units
of each output's *operating span* s_i (``scale``; default the width of the loop's
operating range, which the inverse states: :class:`~nimc_toolbox.controllers.ExactInverse`
has its plant's, an identified :class:`~nimc_toolbox.controllers.FuzzyInverse` the
range it was identified for; 1 when it states none). The dissertation's values
(1e-3 and 0.05, in output units for plants whose spans are 1) are the defaults as
fractions of the span; ``scale=1.0`` gives them in output units, which is what
``nimc reproduce`` runs (its inverted pendulum has a span of 0.4 and its robot's r 0.6,
so the relative defaults would differ there). With one output (or equal spans) the
decisions in relative units are those of the absolute thresholds ``threshold * s``.

Every event (criterion, sample, time, a, pcf) is recorded.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from .._validation import check_choice, check_finite_scalar, check_int, check_positive
from ..exceptions import InvalidParameterError

__all__ = [
    "EVENT_CODES",
    "PAIR_KINDS",
    "Adaptation",
    "Event",
    "EventKind",
    "ResetMode",
    "StabilityMonitor",
    "output_scale",
]

PAIR_KINDS = ("window", "filter")
"""``Adaptation.pairs``: differences of the measurement, or a state-variable filter."""


class ResetMode(str, Enum):
    """When the pseudo-gain maxima are reset."""

    EPISODE = "episode"
    UPDATE = "update"


@dataclass(frozen=True)
class Adaptation:
    """Settings of the adaptive strategy (see the module docstring).

    Attributes
    ----------
    K : float, default 1.05
        Sensitivity of the stability criterion (eq 3.33), >= 1.
    hold_steps : int, default 100
        Samples a reduced ``a`` is held while the inverse adapts.
    error_threshold : float or None, default 1e-3
        Large-error criterion on max_i |d_i| / s_i (a fraction of the operating span);
        None switches it off.
    forgetting : float, default 0.995
        RLS forgetting factor lambda during adaptation.
    maxd0, maxe0 : float, default 1e-6
        Initial (and reset) values of maxd and maxe. With ``maxe_floor=None`` and
        maxd0 = maxe0 the first pcf is 1 and eq 3.33 fails at the first sample; the seed
        asks for "small values" of maxd, maxe *and* pcf, i.e. maxd0 << maxe0.
    maxe_floor : float or None, default 0.05
        Lower bound on maxe in pcf = maxd / maxe (a fraction of the operating span);
        None: eq 3.35 as printed.
    reset : {"episode", "update"}, default "episode"
    learn : bool, default True
        Adapt the inverse by RLS (False: only ``a`` acts, to see which mechanism helps).
    reduce_a : bool, default True
        Reduce ``a`` when the criterion fails (False: only RLS acts).
    covariance : float or None, default 1000.0
        At the start of a run the RLS covariance of every FBF model is reset to
        ``covariance * I`` (a covariance reset). None keeps the batch fit's
        ``(P^T P + delta I)^-1``, whose weakly excited directions have variances near
        1/delta, so the first on-line samples swing rules far from where they are
        measured (measured: it made every Table 4.2 run worse, see the README).
    recheck : bool, default False
        Evaluate eq 3.33 during the hold as well: ``a`` is lowered again (and the hold
        restarted) whenever a pcf K exceeds 1 while ``a`` is held. False is the seed's
        reading (``a`` "stays the same for a number of consecutive time steps").
    scale : float, sequence of float or None, default None
        The output span s_i the relative settings are fractions of, one per output (or
        one for all), > 0. None: the loop's operating span (module docstring);
        ``scale=1.0``: the settings are in output units (the dissertation's reading).
    dead_zone : float or None, default None
        No learning while max_i |d_i| / s_i <= ``dead_zone`` (e.g. a few times the
        measurement noise's standard deviation over the span), >= 0. None: off (the
        dissertation's strategy).
    pairs : {"window", "filter"}, default "window"
        Where the learning pairs' derivatives come from. "window": differences of the
        measured outputs (eq 3.26, or the robust formulation's window, Savitzky–Golay
        smoothed by ``learning_smoothing``;
        :class:`~nimc_toolbox.controllers._learning.LearningPairs`). "filter": y and u
        through the same low-pass w^(n+1) / (s + w)^(n+1), derivatives read from its
        states, no differencing (:mod:`~nimc_toolbox.controllers._pair_filter`;
        ``learning_smoothing`` then has no effect). Compiled like the window.
    pair_bandwidth : float or None, default None
        w of the "filter" pairs as a multiple of the reference filter's fastest pole,
        > 0. None: :func:`~nimc_toolbox.controllers._pair_filter.pair_filter_rule`
        (from the sensor's noise when the NIMC is given ``noise_sd``).
    input_guard : bool, default True
        No learning from a sample whose input lies outside the plant's input range
        (the inverse's ``input_range``, which :func:`~nimc_toolbox.design.identify`
        sets; a saturated input is never learned from either way): there the plant
        does not take the input the pair would teach (it clips it, or its
        ``sqrt(fmax(u, 0))`` / ``tanh`` flattens it), so the pair is wrong. False: every
        unsaturated sample is learned from, the strategy as printed (the seed's plants
        have no input range, so ``nimc reproduce`` is the same either way).
    """

    K: float = 1.05
    hold_steps: int = 100
    error_threshold: float | None = 1e-3
    forgetting: float = 0.995
    maxd0: float = 1e-6
    maxe0: float = 1e-6
    maxe_floor: float | None = 0.05
    reset: ResetMode | str = ResetMode.EPISODE
    learn: bool = True
    reduce_a: bool = True
    covariance: float | None = 1000.0
    recheck: bool = False
    scale: float | tuple[float, ...] | None = None
    dead_zone: float | None = None
    pairs: str = "window"
    pair_bandwidth: float | None = None
    input_guard: bool = True

    def __post_init__(self) -> None:
        if self.pairs not in PAIR_KINDS:
            raise InvalidParameterError(f"pairs must be one of {PAIR_KINDS}, got {self.pairs!r}")
        if self.pair_bandwidth is not None:
            check_positive(self.pair_bandwidth, "pair_bandwidth")
        if self.scale is not None:
            values = np.atleast_1d(np.asarray(self.scale, dtype=float))
            if values.ndim != 1 or not np.all(np.isfinite(values)) or not np.all(values > 0):
                raise InvalidParameterError(
                    f"scale must be a positive number or one per output, got {self.scale!r}"
                )
            object.__setattr__(
                self, "scale", float(values[0]) if values.size == 1 else tuple(values.tolist())
            )
        if self.dead_zone is not None:
            if check_finite_scalar(self.dead_zone, "dead_zone") < 0:
                raise InvalidParameterError(
                    f"dead_zone must be >= 0 or None, got {self.dead_zone!r}"
                )
        if self.covariance is not None:
            check_positive(self.covariance, "covariance")
        if check_finite_scalar(self.K, "K") < 1.0:
            raise InvalidParameterError(f"K must be >= 1 (eq 3.33), got {self.K!r}")
        check_int(self.hold_steps, "hold_steps", minimum=1)
        if self.error_threshold is not None:
            if check_finite_scalar(self.error_threshold, "error_threshold") < 0:
                raise InvalidParameterError(
                    f"error_threshold must be >= 0 or None, got {self.error_threshold}"
                )
        lam = check_finite_scalar(self.forgetting, "forgetting")
        if not 0 < lam <= 1:
            raise InvalidParameterError(f"forgetting must lie in (0, 1], got {lam!r}")
        for name in ("maxd0", "maxe0"):
            check_positive(getattr(self, name), name)
        if self.maxe_floor is not None:
            check_positive(self.maxe_floor, "maxe_floor")
        object.__setattr__(self, "reset", check_choice(ResetMode, self.reset, "reset"))
        for name in ("learn", "reduce_a", "recheck", "input_guard"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidParameterError(
                    f"{name} must be True or False, got {getattr(self, name)!r}"
                )


class EventKind(str, Enum):
    """What the monitor decided."""

    STABILITY = "stability"
    """Eq 3.33 failed: ``a`` reduced by eq 3.34 and held."""
    LARGE_ERROR = "large_error"
    """Start of a stretch with max |d| above the large-error threshold."""
    EPISODE_END = "episode_end"
    """End of an adaptation episode (``a`` back to 1, maxima reset)."""

    @property
    def code(self) -> int:
        """Integer code (1, 2, 3) used in recorded signals."""
        return EVENT_CODES[self.value]

    @property
    def bit(self) -> int:
        """Bit of this kind in a per-sample ``event_mask`` (1, 2, 4)."""
        return 1 << (self.code - 1)


EVENT_CODES = {"stability": 1, "large_error": 2, "episode_end": 3}
"""Event kind -> integer code of recorded signals (``SimResult.signals["event_kind"]``)."""


@dataclass(frozen=True)
class Event:
    """One decision of the monitor.

    Attributes
    ----------
    k : int
        Sample index.
    t : float
        Time (s).
    kind : EventKind
    a : float
        The gain after the decision.
    pcf : float
        The pseudo gain (eq 3.35) at the decision.
    """

    k: int
    t: float
    kind: EventKind
    a: float
    pcf: float


class StabilityMonitor:
    """The decision logic of the adaptive strategy, one sample at a time.

    Parameters
    ----------
    settings : Adaptation
    """

    def __init__(self, settings: Adaptation) -> None:
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        """Start a run: a = 1, maxima at their initial values, no events."""
        self.a = 1.0
        self.hold_left = 0
        self.events: list[Event] = []
        self.event_mask = 0
        self._large = False
        self._adapting = False
        self.reset_maxima()

    def reset_maxima(self) -> None:
        """maxd, maxe back to their small initial values (and pcf with them)."""
        s = self.settings
        self.maxd = s.maxd0
        self.maxe = s.maxe0
        self.pcf = self.maxd / max(self.maxe, s.maxe_floor or 0.0)

    @property
    def large(self) -> bool:
        """Whether the last sample was above the large-error threshold."""
        return self._large

    @property
    def adapting(self) -> bool:
        """Whether the last sample adapted (the monitor's "adapt" decision)."""
        return self._adapting

    def restore(
        self,
        *,
        a: float,
        hold_left: int,
        maxd: float,
        maxe: float,
        large: bool,
        adapting: bool,
        events: list[Event],
        event_mask: int = 0,
    ) -> None:
        """Set the monitor's state, e.g. to where a compiled run left it.

        Parameters
        ----------
        a : float
        hold_left : int
        maxd, maxe : float
            The running maxima (pcf follows from them).
        large, adapting : bool
            See :attr:`large` and :attr:`adapting`.
        events : list of Event
            The run's decisions.
        event_mask : int, default 0
            Bits of the last sample's events.
        """
        self.a, self.hold_left = float(a), int(hold_left)
        self.maxd, self.maxe = float(maxd), float(maxe)
        self.pcf = self.maxd / max(self.maxe, self.settings.maxe_floor or 0.0)
        self._large, self._adapting = bool(large), bool(adapting)
        self.events = list(events)
        self.event_mask = int(event_mask)

    def observe(self, k: int, t: float, d: np.ndarray, e: np.ndarray) -> bool:
        """Update with the last d and e; set :attr:`a`; return whether to adapt now.

        ``d`` and ``e`` are in the settings' units (divided by the output scale).
        """
        s = self.settings
        self.event_mask = 0
        dmax = max(map(abs, d.tolist()))  # tiny vectors: Python beats numpy reductions
        self.maxd = max(self.maxd, dmax)
        self.maxe = max(self.maxe, max(map(abs, e.tolist())))
        self.pcf = self.maxd / max(self.maxe, s.maxe_floor or 0.0)
        holding = self.hold_left > 0
        if holding:
            self.hold_left -= 1
            if self.hold_left == 0:
                self.a = 1.0
        # a new failure during a hold must exceed 1 beyond the round-off of a = 1/(pcf K)
        limit = 1.0 + 1e-9 if holding else 1.0
        if s.reduce_a and (s.recheck or not holding) and self.a * self.pcf * s.K >= limit:
            self.a = 1.0 / (self.pcf * s.K)  # eq 3.34
            self.hold_left = s.hold_steps
            self._event(k, t, EventKind.STABILITY)
        large = s.error_threshold is not None and dmax > s.error_threshold
        if large and not self._large:
            self._event(k, t, EventKind.LARGE_ERROR)
        self._large = large
        adapt = s.learn and (large or self.hold_left > 0)
        if adapt and s.dead_zone is not None and dmax <= s.dead_zone:
            adapt = False  # within the noise level: nothing to learn
        if self._adapting and not adapt and self.hold_left == 0:
            self._event(k, t, EventKind.EPISODE_END)
            if s.reset is ResetMode.EPISODE:
                self.reset_maxima()
        self._adapting = adapt
        return adapt

    def _event(self, k: int, t: float, kind: EventKind) -> None:
        self.events.append(Event(k, t, kind, self.a, self.pcf))
        self.event_mask |= kind.bit

    def updated(self) -> None:
        """Called after each RLS update (the seed's literal reset, ``reset="update"``)."""
        if self.settings.reset is ResetMode.UPDATE:
            self.reset_maxima()


def output_scale(settings: Adaptation, span: np.ndarray | None, q: int) -> np.ndarray:
    """The output scale s_i of shape (q,) a run of ``settings`` uses (module docstring).

    Parameters
    ----------
    settings : Adaptation
    span : numpy.ndarray of shape (q,) or None
        The loop's operating span (width of its operating range per output), if known.
    q : int
        Number of outputs.

    Returns
    -------
    numpy.ndarray of shape (q,)
        ``settings.scale`` when given, else ``span`` where finite and positive, else 1.
    """
    if settings.scale is not None:
        return np.broadcast_to(np.asarray(settings.scale, dtype=float), (q,)).copy()
    if span is None:
        return np.ones(q)
    s = np.broadcast_to(np.asarray(span, dtype=float), (q,)).copy()
    s[~(np.isfinite(s) & (s > 0))] = 1.0
    return s
