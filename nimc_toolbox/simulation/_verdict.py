"""What a closed-loop run did, judged against the plant's operating range: :class:`Verdict`.

The maths are plain functions of the recorded signals (tested on hand-made signals);
:func:`judge` puts them together. Every measure is relative: distances in spans of the
operating range, tracking errors relative to how much y_d moves, so the same run of a
plant in hours and metres or in milliseconds and millimetres gets the same verdict.

The kinds, in the order :func:`judge` decides them:

``diverged``
    The run ended early (the simulation stopped it: integrator failure, an inverse
    without a finite input, a non-finite input, y far outside the range), or an output
    or input is NaN / infinite, or an input **exploded**: it passed
    :data:`INPUT_EXPLODED` times its scale (below). NaN is never tracking.
``left_region``
    Some output went further than :data:`REGION_MARGIN` spans outside its operating
    region (the operating range, widened to contain y_d where the reference itself
    leaves it); the verdict says by how much and when it first left. Or, with the
    outputs inside, some input went beyond :data:`INPUT_RUNAWAY` times its scale (the
    span of the plant's input range, else the size of the inputs that hold the outputs
    at rest over the operating range: :mod:`~nimc_toolbox.simulation._input_scale`): an
    input that runs away behind a ``tanh`` or a saturation is not a working loop.
``growing``
    The tracking error's envelope grows: the peaks of |y - y_d| over
    :data:`GROWTH_WINDOWS` equal windows rise (a line fitted to their logarithm) by
    :data:`GROWTH_RATIO` or more over the run, the last :data:`GROWTH_PART` of the run
    holds the largest error, above :data:`GROWTH_FLOOR` spans, and the error swings over
    the run's second half (at least :data:`MIN_SWINGS` reversals across a quarter of
    its peak-to-peak: an oscillation about an offset or on top of y_d's steps counts,
    a damped step transient does not): a growing oscillation is not bounded, whatever its MSE.
``tracking``
    The rms of y - y_d is at most :data:`TRACKING_ERROR` times the spread of y_d (its
    rms about its mean; at least :data:`REGULATION_SPREAD` spans, for a constant y_d).
``saturated``
    Not tracking, and an input limit acted at :data:`SATURATED_SHARE` of the samples or
    more: the loss of tracking is the input's.
``stuck``
    Not tracking, not saturated, and y does not follow y_d: the least-squares gain of
    y on y_d (``follow``: 1 for an output that follows, near 0 for one that does not
    move with it) is below :data:`FOLLOW_GAIN`.
``inaccurate``
    Not tracking, not saturated, but y follows y_d (gain at least :data:`FOLLOW_GAIN`):
    bounded, with an error above the tracking tolerance.

Where the plant gives no operating range the region is the span of the reference and
y_d (a constant reference without a range leaves no scale: the span is then the
reference's magnitude, or 1).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

__all__ = [
    "BOUNDED_KINDS",
    "BOUNDED_VERDICTS",
    "FOLLOW_GAIN",
    "GROWTH_FLOOR",
    "GROWTH_PART",
    "GROWTH_RATIO",
    "GROWTH_WINDOWS",
    "INPUT_EXPLODED",
    "INPUT_RUNAWAY",
    "MIN_SWINGS",
    "REGION_MARGIN",
    "REGULATION_SPREAD",
    "SATURATED_SHARE",
    "TRACKING_ERROR",
    "Verdict",
    "VerdictKind",
    "envelope_growth",
    "follow_gain",
    "judge",
    "region_excursion",
    "relative_error",
    "swings",
]

REGION_MARGIN = 0.25
"""Spans of the operating range an output may pass beyond its region before it has
left it (a transient overshoot at the range's ends stays inside)."""

TRACKING_ERROR = 0.05
"""Largest rms(y - y_d) / spread(y_d) of a tracking run."""

FOLLOW_GAIN = 0.5
"""Smallest least-squares gain of y on y_d of an output that follows y_d."""

REGULATION_SPREAD = 0.05
"""Smallest spread (in spans) the tracking error is compared with: a constant y_d is
tracked when rms(y - y_d) <= TRACKING_ERROR x 0.05 spans."""

SATURATED_SHARE = 0.05
"""Share of samples with an input limit acting from which a loss of tracking is
called ``saturated``."""

GROWTH_PART = 0.25
"""The last part of the run whose error envelope is compared with the part before."""

GROWTH_RATIO = 1.5
"""Fitted rise of the error's envelope over the run from which the error grows (on the
Table 4.3 pendulum of the realistic reproduction setting, the exact-inverse loop's
envelope rose 1.09 times, the fuzzy loop's growing oscillation 2.0 times)."""

GROWTH_WINDOWS = 8
"""Windows of the error's envelope."""

GROWTH_FLOOR = 0.02
"""Smallest peak error (spans) of the last part that can count as growing (round-off
and noise that grow stay below it)."""

MIN_SWINGS = 4
"""Reversals (:func:`swings`, across a quarter of its peak-to-peak) the error must make
in the run's second half to count as an oscillation: two periods."""


INPUT_RUNAWAY = 1e6
"""Multiple of an input's scale beyond which the input has run away (left_region):
far beyond any input a plant is operated with, so that the transient kicks of a
near-integrator (a tiny holding input, inputs thousands of times larger while y moves)
stay inside; the runaways it is for reach 1e11 and more."""

INPUT_EXPLODED = 1e9
"""Multiple of an input's scale beyond which the input has exploded (diverged, whatever
the outputs do): a thousand times past :data:`INPUT_RUNAWAY`. Measured: an adaptive
loop on a plant behind a ``tanh`` grew its input to 4e155 while the output stayed two
spans outside its range (left_region before this rule); a loop that merely runs away
stays below."""


class VerdictKind(str, Enum):
    """What a run did (see the module docstring)."""

    TRACKING = "tracking"
    STUCK = "stuck"
    INACCURATE = "inaccurate"
    SATURATED = "saturated"
    GROWING = "growing"
    LEFT_REGION = "left_region"
    DIVERGED = "diverged"


BOUNDED_KINDS = frozenset(
    {VerdictKind.TRACKING, VerdictKind.STUCK, VerdictKind.INACCURATE, VerdictKind.SATURATED}
)
"""The kinds of a bounded run (in its region, without a growing error)."""

BOUNDED_VERDICTS = ("tracking", "inaccurate", "stuck", "saturated")
"""The values of :data:`BOUNDED_KINDS` (for tables that store the kind as text)."""


@dataclass(frozen=True)
class Verdict:
    """The verdict on one run.

    Attributes
    ----------
    kind : VerdictKind
    reason : str
        One sentence with the numbers behind the kind.
    t : float or None
        When: the run's end (diverged), the first sample outside the region
        (left_region), the peak of the growing error (growing); else None.
    channel : str or None
        The output (or, for a runaway input, the input) that decided the kind (None for
        tracking).
    excursion : float
        Largest distance of an output outside its operating region, in spans
        (0 inside); NaN when an output is not finite.
    t_left : float or None
        First sample beyond :data:`REGION_MARGIN` spans outside the region.
    error : float
        Largest rms(y - y_d) / spread(y_d) over the channels (the tracking measure).
    follow : float
        Smallest least-squares gain of y on y_d over the channels (NaN where y_d is
        constant).
    growth : float
        Largest envelope ratio over the channels (NaN for short runs).
    saturated : float
        Share of samples where an input limit acted (0 without limits).
    region : tuple of (float, float)
        The operating region per output.
    region_source : str
        "operating_range" or "reference".
    """

    kind: VerdictKind
    reason: str
    t: float | None = None
    channel: str | None = None
    excursion: float = 0.0
    t_left: float | None = None
    error: float = math.nan
    follow: float = math.nan
    growth: float = math.nan
    saturated: float = 0.0
    region: tuple[tuple[float, float], ...] = ()
    region_source: str = "operating_range"

    @property
    def bounded(self) -> bool:
        """True when the run stayed in its region without a growing error."""
        return self.kind in BOUNDED_KINDS

    @property
    def tracking(self) -> bool:
        """True for the ``tracking`` kind."""
        return self.kind is VerdictKind.TRACKING

    def __str__(self) -> str:
        return f"{self.kind.value}: {self.reason}"

    def to_dict(self) -> dict[str, Any]:
        """The verdict as JSON-able values (non-finite numbers as None)."""

        def num(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else float(x)

        return {
            "kind": self.kind.value,
            "reason": self.reason,
            "bounded": self.bounded,
            "t": num(self.t),
            "channel": self.channel,
            "excursion": num(self.excursion),
            "t_left": num(self.t_left),
            "error": num(self.error),
            "follow": num(self.follow),
            "growth": num(self.growth),
            "saturated": num(self.saturated),
            "region": [list(map(float, r)) for r in self.region],
            "region_source": self.region_source,
        }


def region_excursion(y: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Distance of each sample outside [low, high], in spans (0 inside).

    Parameters
    ----------
    y : numpy.ndarray of shape (n_samples, q)
    low, high : numpy.ndarray of shape (q,)
        The region per output, low < high.

    Returns
    -------
    numpy.ndarray of shape (n_samples, q)
        max(low - y, y - high, 0) / (high - low); NaN where y is NaN, inf where it is
        infinite.
    """
    y = np.asarray(y, dtype=float)
    span = np.asarray(high, dtype=float) - np.asarray(low, dtype=float)
    with np.errstate(invalid="ignore"):
        out = np.maximum(np.maximum(low - y, y - high), 0.0) / span
    out[np.isnan(y)] = np.nan
    return out


def relative_error(y: np.ndarray, y_d: np.ndarray, span: np.ndarray) -> np.ndarray:
    """rms(y - y_d) over the spread of y_d, per channel.

    The spread is the rms of y_d about its mean, at least :data:`REGULATION_SPREAD`
    spans.

    Parameters
    ----------
    y, y_d : numpy.ndarray of shape (n_samples, q)
    span : numpy.ndarray of shape (q,)

    Returns
    -------
    numpy.ndarray of shape (q,)
    """
    y, y_d = np.asarray(y, dtype=float), np.asarray(y_d, dtype=float)
    if y.shape[0] == 0:
        return np.zeros(y.shape[1])
    rms = np.sqrt(np.mean((y - y_d) ** 2, axis=0))
    spread = np.sqrt(np.mean((y_d - y_d.mean(axis=0)) ** 2, axis=0))
    return rms / np.maximum(spread, REGULATION_SPREAD * np.asarray(span, dtype=float))


def follow_gain(y: np.ndarray, y_d: np.ndarray) -> np.ndarray:
    """The least-squares gain g of y - mean(y) on y_d - mean(y_d), per channel.

    Parameters
    ----------
    y, y_d : numpy.ndarray of shape (n_samples, q)

    Returns
    -------
    numpy.ndarray of shape (q,)
        1 for an output that follows y_d, near 0 for one that does not move with it;
        NaN where y_d is constant.
    """
    y, y_d = np.asarray(y, dtype=float), np.asarray(y_d, dtype=float)
    dy, dd = y - y.mean(axis=0), y_d - y_d.mean(axis=0)
    var = np.sum(dd * dd, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.sum(dy * dd, axis=0) / var
    return np.where(var > 0, g, np.nan)


def envelope_growth(
    e: np.ndarray,
    part: float = GROWTH_PART,
    windows: int = GROWTH_WINDOWS,
    floor: float = 0.0,
) -> tuple[float, float, int, float]:
    """How the envelope of |e| grows over a run, and the last part's peak against before.

    The envelope is the peak of |e| in each of ``windows`` equal windows; a straight
    line is fitted to its logarithm from the second window on (the first holds the
    start's transient), and ``ratio`` is the line's rise from the second window to the
    last (1: flat; a loop whose error doubles every window has 2^(windows - 2)).

    Parameters
    ----------
    e : numpy.ndarray of shape (n_samples,)
        The tracking error of one channel.
    part : float, default GROWTH_PART
        Fraction of the samples that is the last part, in (0, 1).
    windows : int, default GROWTH_WINDOWS
        Number of windows of the envelope, >= 3.
    floor : float, default 0.0
        Window peaks below it count as ``floor`` (an error too small to matter, e.g.
        :data:`GROWTH_FLOOR` spans, does not make a rise out of round-off).

    Returns
    -------
    ratio : float
        The fitted rise (NaN for fewer than 8 samples per window).
    peak : float
        The peak of |e| over the last part.
    index : int
        Index of that peak in ``e`` (-1 when ratio is NaN).
    before : float
        The peak of |e| before the last part.
    """
    a = np.abs(np.asarray(e, dtype=float))
    n = a.size
    cut = n - round(part * n)
    if n < 8 * windows or cut < 1 or cut >= n:
        return math.nan, math.nan, -1, math.nan
    edges = np.linspace(0, n, windows + 1).astype(int)
    peaks = np.array([a[i:j].max() for i, j in itertools.pairwise(edges)])
    peaks = np.maximum(peaks, floor)
    top = peaks.max()
    if top == 0.0:
        ratio = 1.0
    else:
        logs = np.log(np.maximum(peaks[1:], 1e-9 * top))
        slope = np.polyfit(np.arange(logs.size, dtype=float), logs, 1)[0]
        ratio = float(np.exp(slope * (logs.size - 1)))
    last = a[cut:]
    index = cut + int(np.argmax(last))
    return ratio, float(last.max()), index, float(a[:cut].max())


def swings(e: np.ndarray, hysteresis: float) -> int:
    """Reversals of ``e``: turns after a rise or a fall of at least ``hysteresis``.

    A zigzag count, free of offsets and of slow level changes: a monotonic move (a step
    of y_d) is no reversal, a damped transient gives one or two, a sustained
    oscillation two per period.

    Parameters
    ----------
    e : numpy.ndarray of shape (n_samples,)
    hysteresis : float
        > 0.

    Returns
    -------
    int
    """
    x = np.asarray(e, dtype=float)
    if x.size == 0:
        return 0
    count, direction = 0, 0
    low = high = ext = float(x[0])
    for v in x[1:]:
        v = float(v)
        if direction == 0:  # no move of a full hysteresis yet
            low, high = min(low, v), max(high, v)
            if v - low >= hysteresis:
                direction, ext = 1, v
            elif high - v >= hysteresis:
                direction, ext = -1, v
        elif direction == 1:
            if v > ext:
                ext = v
            elif ext - v >= hysteresis:
                direction, ext, count = -1, v, count + 1
        else:
            if v < ext:
                ext = v
            elif v - ext >= hysteresis:
                direction, ext, count = 1, v, count + 1
    return count


def judge(
    t: np.ndarray,
    y: np.ndarray,
    y_d: np.ndarray,
    *,
    operating_range: Any = None,
    r: np.ndarray | None = None,
    u: np.ndarray | None = None,
    saturated: np.ndarray | None = None,
    diverged: bool = False,
    t_diverged: float | None = None,
    cause: str = "",
    outputs: list[str] | None = None,
    input_scale: Any = None,
    inputs: list[str] | None = None,
    time_unit: str | None = None,
) -> Verdict:
    """The verdict on a run (see the module docstring for the rules).

    Parameters
    ----------
    t : numpy.ndarray of shape (N + 1,)
    y, y_d : numpy.ndarray of shape (N + 1, q)
        Row 0 is the start (not judged for tracking).
    operating_range : sequence of (low, high) per output, optional
        The plant's operating range; default the span of ``r`` and ``y_d``.
    r : numpy.ndarray of shape (N + 1, q), optional
        The reference (widens the fallback region).
    u : numpy.ndarray of shape (N + 1, p), optional
        Inputs (a non-finite one makes the run diverged).
    saturated : numpy.ndarray of shape (N, p), optional
        Where an input limit acted.
    diverged, t_diverged, cause
        The simulation's own record of an early end.
    outputs : list of str, optional
        Channel names (default y0, y1, ...).
    input_scale : sequence of float of length p, optional
        Per input, the scale :data:`INPUT_RUNAWAY` multiplies (None: inputs unjudged).
    inputs : list of str, optional
        Input names (default u0, u1, ...).

    time_unit : str, optional
        The plant's time unit, written after the reason's times when it is not "s"
        (a run in seconds keeps the text of earlier releases).

    Returns
    -------
    Verdict
    """
    unit = "" if time_unit in (None, "s") else f" {time_unit}"
    t = np.asarray(t, dtype=float)
    y = np.atleast_2d(np.asarray(y, dtype=float).reshape(len(t), -1))
    y_d = np.asarray(y_d, dtype=float).reshape(y.shape)
    q = y.shape[1]
    names = list(outputs) if outputs is not None else [f"y{j}" for j in range(q)]
    low, high, source = _region(operating_range, y_d, r, q)
    span = high - low
    region = tuple((float(a), float(b)) for a, b in zip(low, high, strict=True))
    sat = 0.0
    if saturated is not None and np.size(saturated):
        sat = float(np.mean(np.asarray(saturated, dtype=bool).any(axis=-1)))
    exc = region_excursion(y, low, high)
    finite = bool(np.all(np.isfinite(y)) and (u is None or np.all(np.isfinite(u))))
    outside = ~(exc <= REGION_MARGIN)  # NaN counts as outside
    bad = np.flatnonzero(outside.any(axis=1))
    t_left = float(t[bad[0]]) if bad.size else None
    peak_exc = float(np.nanmax(exc)) if np.any(np.isfinite(exc)) else math.nan
    if not finite:
        peak_exc = math.nan
    rest = slice(1, None)
    judged = finite and len(t) > 1  # a run that ended at its first sample has no error
    err = relative_error(y[rest], y_d[rest], span) if judged else np.full(q, math.nan)
    fol = follow_gain(y[rest], y_d[rest]) if judged else np.full(q, math.nan)
    common = {
        "excursion": peak_exc,
        "t_left": t_left,
        "error": float(np.nanmax(err)) if q and np.any(np.isfinite(err)) else math.nan,
        "follow": float(np.nanmin(fol)) if np.any(np.isfinite(fol)) else math.nan,
        "saturated": sat,
        "region": region,
        "region_source": source,
    }
    growth, g_t, g_ch = math.nan, None, None
    if finite and len(t) > 1:
        for j in range(q):
            e = y[1:, j] - y_d[1:, j]
            ratio, peak, idx, before = envelope_growth(e, floor=GROWTH_FLOOR * span[j])
            if math.isnan(ratio):
                continue
            if math.isnan(growth) or ratio > growth:
                growth = ratio
            if (
                ratio >= GROWTH_RATIO
                and peak >= before
                and peak >= GROWTH_FLOOR * span[j]
                and _oscillates(e[e.size // 2 :])
                and g_t is None
            ):
                g_t, g_ch = float(t[1 + idx]), names[j]
    common["growth"] = growth
    blown = (
        None
        if diverged or not finite
        else _input_runaway(t, u, input_scale, inputs, unit, INPUT_EXPLODED)
    )
    if blown is not None:  # an input far past any physical one: the loop is unstable
        diverged, t_diverged = True, blown[0]
        cause = blown[2]
    if diverged or not finite:
        when = t_diverged if t_diverged is not None else None
        if not finite and when is None:
            rows = ~np.all(np.isfinite(y), axis=1)
            if u is not None:
                rows |= ~np.all(np.isfinite(np.asarray(u, dtype=float).reshape(len(t), -1)), axis=1)
            when = float(t[np.flatnonzero(rows)[0]])
        why = cause or "an output or input is not finite"
        at = f" at t = {when:.4g}{unit}" if when is not None else ""
        text = why if blown is not None else f"ended{at} ({why})"
        return Verdict(VerdictKind.DIVERGED, text, t=when, **common)
    if bad.size:
        k = int(bad[0])
        j = int(np.flatnonzero(outside[k])[0])
        jp = int(np.nanargmax(np.nanmax(exc, axis=0)))
        reason = (
            f"{names[j]} left its region {_fmt(region[j])} at t = {t_left:.4g}{unit}; "
            f"{names[jp]} went {peak_exc:.3g} spans outside"
        )
        return Verdict(VerdictKind.LEFT_REGION, reason, t=t_left, channel=names[j], **common)
    runaway = _input_runaway(t, u, input_scale, inputs, unit)
    if runaway is not None:
        when, channel, reason = runaway
        return Verdict(VerdictKind.LEFT_REGION, reason, t=when, channel=channel, **common)
    if g_t is not None:
        reason = (
            f"the error of {g_ch} oscillates with a growing envelope: it rises {growth:.3g} "
            f"times over the run, its largest swing at t = {g_t:.4g}{unit}"
        )
        return Verdict(VerdictKind.GROWING, reason, t=g_t, channel=g_ch, **common)
    worst = int(np.argmax(err))
    if err[worst] <= TRACKING_ERROR:
        extra = f"; input limits acted at {sat:.1%} of the samples" if sat > 0 else ""
        reason = f"rms(y - y_d) is {err[worst]:.2%} of y_d's spread{extra}"
        return Verdict(VerdictKind.TRACKING, reason, **common)
    if sat >= SATURATED_SHARE:
        reason = (
            f"the input was held at a limit at {sat:.0%} of the samples (the controller's "
            f"u_limit, or where the inverse found no input the plant accepts); "
            f"rms(y - y_d) of "
            f"{names[worst]} is {err[worst]:.0%} of y_d's spread"
        )
        return Verdict(VerdictKind.SATURATED, reason, channel=names[worst], **common)
    low_gain = [j for j in range(q) if not fol[j] >= FOLLOW_GAIN]
    if low_gain:
        j = low_gain[0]
        reason = (
            f"{names[j]} does not follow y_d: gain of y on y_d {fol[j]:.2g}, rms(y - y_d) "
            f"{err[j]:.0%} of y_d's spread"
        )
        return Verdict(VerdictKind.STUCK, reason, channel=names[j], **common)
    reason = (
        f"{names[worst]} follows y_d (gain {fol[worst]:.2g}) with rms(y - y_d) "
        f"{err[worst]:.0%} of y_d's spread"
    )
    return Verdict(VerdictKind.INACCURATE, reason, channel=names[worst], **common)


def _input_runaway(
    t: np.ndarray,
    u: np.ndarray | None,
    scale: Any,
    names: list[str] | None,
    unit: str = "",
    limit: float = INPUT_RUNAWAY,
) -> tuple[float, str, str] | None:
    """(when, input, reason) of the first input beyond ``limit`` x its scale, or None."""
    if u is None or scale is None:
        return None
    uu = np.asarray(u, dtype=float).reshape(len(t), -1)
    sc = np.asarray(scale, dtype=float).reshape(-1)
    if sc.size != uu.shape[1] or not np.all(np.isfinite(sc) & (sc > 0)):
        return None
    with np.errstate(invalid="ignore"):
        over = np.abs(uu) > limit * sc
    rows = np.flatnonzero(over.any(axis=1))
    if not rows.size:
        return None
    k = int(rows[0])
    j = int(np.flatnonzero(over[k])[0])
    label = names[j] if names is not None and j < len(names) else f"u{j}"
    peak = float(np.max(np.abs(uu[:, j])))
    exploded = limit >= INPUT_EXPLODED  # whatever the outputs did
    reason = (
        f"input {label} {'exploded' if exploded else 'ran away'}: |{label}| passed "
        f"{limit:g} times its scale {sc[j]:.3g} at t = {t[k]:.4g}{unit} and reached "
        f"{peak:.3g}" + ("" if exploded else ", while the outputs stayed in their region")
    )
    return float(t[k]), label, reason


def _oscillates(e: np.ndarray) -> bool:
    """At least MIN_SWINGS reversals across a quarter of e's peak-to-peak."""
    h = 0.25 * float(np.ptp(e)) if e.size else 0.0
    return h > 0 and swings(e, h) >= MIN_SWINGS


def _region(
    operating_range: Any, y_d: np.ndarray, r: np.ndarray | None, q: int
) -> tuple[np.ndarray, np.ndarray, str]:
    """(low, high, source): the operating range widened to y_d, or the reference's span."""
    ref = y_d if r is None else np.vstack([y_d, np.asarray(r, dtype=float).reshape(-1, q)])
    fin = np.where(np.isfinite(ref), ref, np.nan)
    with np.errstate(all="ignore"):
        rlo = np.nanmin(fin, axis=0) if fin.size else np.zeros(q)
        rhi = np.nanmax(fin, axis=0) if fin.size else np.zeros(q)
    rlo, rhi = np.nan_to_num(rlo), np.nan_to_num(rhi)
    if operating_range is not None:
        arr = np.asarray(operating_range, dtype=float).reshape(-1, 2)
        arr = np.broadcast_to(arr, (q, 2))
        return np.minimum(arr[:, 0], rlo), np.maximum(arr[:, 1], rhi), "operating_range"
    low, high = rlo.copy(), rhi.copy()
    flat = ~(high > low)
    size = np.where(np.abs(low) > 0, np.abs(low), 1.0)
    low[flat] -= 0.5 * size[flat]
    high[flat] += 0.5 * size[flat]
    return low, high, "reference"


def _fmt(r: tuple[float, float]) -> str:
    return f"[{r[0]:.4g}, {r[1]:.4g}]"
