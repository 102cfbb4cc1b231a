"""Metrics of a closed-loop run: step response, tracking and what the actuator sees."""

from __future__ import annotations

import math

import control
import numpy as np

__all__ = [
    "CHATTERING",
    "CHATTER_RELATIVE_THRESHOLD",
    "RANGE_TOLERANCE",
    "direction_reversals",
    "effort_metrics",
    "range_excess",
    "step_metrics",
]

CHATTER_RELATIVE_THRESHOLD = 1e-3
"""A sign flip of Δu counts as chatter only if |Δu_k| exceeds this times max |u|."""

CHATTERING = 0.1
"""A run whose input's rate flips at more than this share of the samples chatters: its
summary and compare's findings say so (the baseline tuner's penalty starts there too)."""


def step_metrics(t: np.ndarray, y: np.ndarray, r: np.ndarray) -> dict[str, float]:
    """Rise time, 2 % settling time and overshoot of ``y`` on the first step of ``r``.

    The segment runs from t_0 to the sample before ``r`` next changes; the step is
    measured from y_0 to the reference level (python-control ``step_info`` with
    ``yfinal``).

    Parameters
    ----------
    t : numpy.ndarray of shape (N + 1,)
    y, r : numpy.ndarray of shape (N + 1,)

    Returns
    -------
    dict
        ``settling_time``, ``overshoot`` (percent), ``rise_time`` and ``step``
        (``"none"`` when r does not step away from y_0, then the others are NaN;
        ``"unsettled"`` when y does not stay within 2 % before r changes again, then
        ``settling_time`` is ``inf``; ``"ok"`` otherwise).
    """
    nan = {"settling_time": math.nan, "overshoot": math.nan, "rise_time": math.nan}
    if len(t) < 3:
        return {**nan, "step": "none"}
    level = r[1]
    change = np.flatnonzero(np.abs(r[1:] - level) > 1e-12)
    end = int(change[0]) + 1 if change.size else len(t)
    if end < 3 or abs(level - y[0]) < 1e-12:
        return {**nan, "step": "none"}
    if not np.all(np.isfinite(y[:end])):
        return {**nan, "settling_time": math.inf, "step": "unsettled"}
    try:
        info = control.step_info(y[:end] - y[0], T=t[:end] - t[0], yfinal=level - y[0])
    except (IndexError, ValueError):  # the response never reaches the rise-time band
        return {**nan, "settling_time": math.inf, "step": "unsettled"}
    out = {
        "settling_time": float(info["SettlingTime"]),
        "overshoot": float(info["Overshoot"]),
        "rise_time": float(info["RiseTime"]),
        "step": "ok",
    }
    band = 0.02 * abs(level - y[0])
    if abs(y[end - 1] - level) > band:  # still outside the band when r changes again
        out["settling_time"] = math.inf
        out["step"] = "unsettled"
    return out


def direction_reversals(u: np.ndarray) -> int:
    """How often the input changes direction, holds between the moves ignored.

    ``chatter`` counts a flip only between adjacent differences, so a relay that holds
    each limit for a few samples has none; this counts the sign changes of the
    sequence of the input's moves (|Δu_k| > 1e-3 max |u|, the chatter's threshold).

    Parameters
    ----------
    u : numpy.ndarray of shape (N,)
        Applied inputs of one channel.

    Returns
    -------
    int
    """
    u = np.asarray(u, dtype=float)
    if u.size < 3:
        return 0
    du = np.diff(u)
    moves = du[np.abs(du) > CHATTER_RELATIVE_THRESHOLD * float(np.max(np.abs(u)))]
    return int(np.count_nonzero(moves[1:] * moves[:-1] < 0))


def effort_metrics(u: np.ndarray) -> dict[str, float]:
    """What the actuator sees over k = 1 ... N, for one input channel.

    Parameters
    ----------
    u : numpy.ndarray of shape (N,)
        Applied inputs u_1 ... u_N.

    Returns
    -------
    dict
        ``u_peak`` max |u|, ``u_rms``, ``u_tv`` total variation sum |Δu_k|, and
        ``chatter``: the fraction of samples k (of the N - 2 that have two differences)
        with Δu_k Δu_{k-1} < 0 and |Δu_k| > 1e-3 max |u| (a sign flip of the input's
        rate that is not round-off). NaN where there are too few samples.
    """
    u = np.asarray(u, dtype=float)
    if u.size == 0:
        return {"u_peak": math.nan, "u_rms": math.nan, "u_tv": math.nan, "chatter": math.nan}
    peak = float(np.max(np.abs(u)))
    du = np.diff(u)
    chatter = math.nan
    if du.size >= 2:
        flips = (du[1:] * du[:-1] < 0) & (np.abs(du[1:]) > CHATTER_RELATIVE_THRESHOLD * peak)
        chatter = float(np.mean(flips))
    return {
        "u_peak": peak,
        "u_rms": float(np.sqrt(np.mean(u * u))),
        "u_tv": float(np.sum(np.abs(du))),
        "chatter": chatter,
    }


RANGE_TOLERANCE = 1e-9
"""Relative tolerance of :func:`range_excess`: beyond a bound by more than
``RANGE_TOLERANCE * (1 + |u|)`` counts (round-off at a clipped bound does not)."""


def range_excess(u: np.ndarray, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far each input is beyond its bounds, and where that counts.

    Parameters
    ----------
    u : numpy.ndarray of shape (N, p)
        Applied inputs.
    low, high : numpy.ndarray of shape (p,)
        Bounds (``-inf`` / ``inf`` for none).

    Returns
    -------
    excess : numpy.ndarray of shape (N, p)
        Distance beyond the nearer bound (0 inside; ``inf`` for an infinite input
        beyond a bound, 0 for NaN, which the verdict judges).
    beyond : numpy.ndarray of shape (N, p), bool
        Excess above :data:`RANGE_TOLERANCE` ``* (1 + |u|)``.
    """
    u = np.asarray(u, dtype=float)
    with np.errstate(invalid="ignore"):
        excess = np.maximum(np.maximum(low - u, u - high), 0.0)
    excess = np.where(np.isfinite(excess), excess, np.where(np.isnan(u), 0.0, np.inf))
    tol = RANGE_TOLERANCE * (1.0 + np.abs(np.where(np.isfinite(u), u, 0.0)))
    return excess, excess > tol
