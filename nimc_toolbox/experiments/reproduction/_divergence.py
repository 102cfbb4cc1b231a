"""When a reproduction run counts as unstable: per channel, relative to the operating range.

Each output j has an operating range [lo_j, hi_j] (``Plant.operating_range``, the levels
of the standard references). A run is unstable from the first sample where some output
leaves its **band**

    |y_j - m_j| > BAND_SPANS (hi_j - lo_j),     m_j = (lo_j + hi_j) / 2,

or where :func:`~nimc_toolbox.simulation.simulate` stops it (the integrator fails, the
inverse is singular, the input is not finite). With ``BAND_SPANS = 1.5`` the band of a
±0.5 output is |y| <= 1.5 (the first release's absolute bound), the inverted pendulum's
(±0.2 rad) is |theta| <= 0.6 rad and the robot's r (0.7-1.3 m) is 0.1 <= r <= 1.9 m;
one absolute |y| <= 1.5 for every channel let the inverted pendulum lean 7.5 times its
reference amplitude and left the robot's r only 0.2 m above its top level.

``simulate`` takes one absolute bound for every channel, so the run is simulated with
the widest band's absolute reach (:func:`absolute_bound`) and then cut at the first
sample outside its band (:func:`apply_band`): the cut result is the one ``simulate``
would have returned had it stopped there.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...plants import Plant
from ...simulation import SimResult

__all__ = ["BAND_SPANS", "Band", "absolute_bound", "apply_band", "band"]

BAND_SPANS = 1.5
"""Half-width of the band, in spans (hi - lo) of each output's operating range."""


@dataclasses.dataclass(frozen=True)
class Band:
    """The band each output must stay in.

    Attributes
    ----------
    middle : numpy.ndarray of shape (q,)
        Middle of each output's operating range.
    half_width : numpy.ndarray of shape (q,)
        ``BAND_SPANS`` times the range's span.
    outputs : tuple of str
    """

    middle: np.ndarray
    half_width: np.ndarray
    outputs: tuple[str, ...]

    def describe(self) -> list[str]:
        """One ``"name in [low, high]"`` per output."""
        return [
            f"{n} in [{m - w:.3g}, {m + w:.3g}]"
            for n, m, w in zip(self.outputs, self.middle, self.half_width, strict=True)
        ]


def band(plant: Plant, spans: float = BAND_SPANS) -> Band:
    """The band of ``plant``'s outputs (see the module docstring).

    Parameters
    ----------
    plant : Plant
    spans : float, default BAND_SPANS

    Returns
    -------
    Band
    """
    lo, hi = np.array(plant.operating_range, dtype=float).T
    return Band(0.5 * (lo + hi), spans * (hi - lo), tuple(plant.outputs))


def absolute_bound(plant: Plant, spans: float = BAND_SPANS) -> float:
    """The smallest |y| bound that contains every output's band (for ``simulate``).

    Parameters
    ----------
    plant : Plant
    spans : float, default BAND_SPANS

    Returns
    -------
    float
    """
    b = band(plant, spans)
    return float(np.max(np.abs(b.middle) + b.half_width))


def apply_band(res: SimResult, plant: Plant, spans: float = BAND_SPANS) -> SimResult:
    """``res`` cut at the first sample where an output leaves its band (else ``res``).

    Parameters
    ----------
    res : SimResult
        A run of ``plant`` simulated with a bound of at least :func:`absolute_bound`.
    plant : Plant
    spans : float, default BAND_SPANS

    Returns
    -------
    SimResult
        With ``diverged=True``, ``t_diverged`` the time of the first sample outside,
        ``cause`` naming the channel, ``mse`` infinite and ``mse_until`` over the samples
        kept; every array and recorded signal cut to those samples.
    """
    b = band(plant, spans)
    outside = np.abs(res.y - b.middle) > b.half_width
    bad = np.flatnonzero(outside.any(axis=1))
    if bad.size == 0:
        return res
    k = int(bad[0])
    t_bad = float(res.t[k])
    if res.diverged and res.t_diverged is not None and res.t_diverged < t_bad - 1e-12:
        return res  # it ended earlier for another reason
    j = int(np.flatnonzero(outside[k])[0])
    cause = (
        f"{b.outputs[j]} = {res.y[k, j]:.4g} left its band "
        f"[{b.middle[j] - b.half_width[j]:.4g}, {b.middle[j] + b.half_width[j]:.4g}] "
        f"({spans:g} spans of the operating range about its middle)"
    )
    keep = k + 1
    signals = {}
    for name, arr in res.signals.items():
        if name in ("event_time", "event_kind"):
            continue
        signals[name] = arr[: keep - 1]
    times = res.signals.get("event_time", np.array([], dtype=float))
    kinds = res.signals.get("event_kind", np.array([], dtype=int))
    inside = times <= t_bad + 1e-9
    signals["event_time"], signals["event_kind"] = times[inside], kinds[inside]
    err = (res.y[1:keep] - res.y_d[1:keep]) ** 2
    q = res.y.shape[1]
    mse_until = err.mean(axis=0) if keep > 1 else np.zeros(q)
    return dataclasses.replace(
        res,
        t=res.t[:keep],
        r=res.r[:keep],
        y_d=res.y_d[:keep],
        v=res.v[:keep],
        y=res.y[:keep],
        u=res.u[:keep],
        d=res.d[:keep],
        a=res.a[:keep],
        mse=np.full(q, math.inf),
        mse_until=mse_until,
        diverged=True,
        t_diverged=t_bad,
        cause=cause,
        signals=signals,
    )
