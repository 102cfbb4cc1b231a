"""The status cell of a comparison row: what happened, with the cause where it is known.

Pure functions of a row's recorded numbers and its run's ``cause``: a run the exact
inverse could not start ("no inverse: u = 8.88 outside input_range [0, 4] at t =
0.02 h; give u_limit") and a bounded run whose input left the limits in force
("tracking; u reached 6.35 outside [0, 4]") say so in the table, not only in the notes,
and so does an input driven from limit to limit ("tracking; relay: q at a limit 99.7%
of the samples, 159 reversals in 120 min"), whose ``chatter`` can read 0 (a relay holds
each limit for several samples).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np

from ...simulation import SimResult, direction_reversals

__all__ = [
    "RELAY_REVERSALS",
    "RELAY_SHARE",
    "no_inverse_text",
    "outside_text",
    "relay_text",
    "u_outside",
]

_ROOTS = re.compile(r"^NotInvertibleError:.*found only roots outside it, e\.g\. u = \[([^\]]*)\]")


def _interval(pair: Sequence[float]) -> str:
    return f"[{pair[0]:g}, {pair[1]:g}]"


def no_inverse_text(
    cause: str,
    input_range: Sequence[Sequence[float]],
    t: float | None,
    unit: str,
    inputs: Sequence[str] = (),
) -> str | None:
    """The status of a run whose exact inverse demanded an input outside ``input_range``.

    Parameters
    ----------
    cause : str
        The run's :attr:`~nimc_toolbox.simulation.SimResult.cause`.
    input_range : sequence of (low, high), one per input
        The plant's ``input_range`` (where the inverse's Newton search looks).
    t : float or None
        When the run ended.
    unit : str
        The plant's time unit.
    inputs : sequence of str, optional
        Input names (default "u" for one input, u0, u1, ... otherwise).

    Returns
    -------
    str or None
        E.g. "no inverse: u = 8.88 outside input_range [0, 4] at t = 0.02 h; give
        u_limit"; None when the cause is not that ``NotInvertibleError``.
    """
    m = _ROOTS.match(cause or "")
    if m is None:
        return None
    try:
        u = [float(v) for v in m.group(1).split(",")]
    except ValueError:
        return None
    names = list(inputs) or (["u"] if len(u) == 1 else [f"u{i}" for i in range(len(u))])
    parts = []
    for i, v in enumerate(u):
        rng = input_range[i] if i < len(input_range) else (-math.inf, math.inf)
        if not rng[0] <= v <= rng[1]:
            parts.append(f"{names[i]} = {v:.3g} outside input_range {_interval(rng)}")
    what = ", ".join(parts) or f"u = {', '.join(f'{v:.3g}' for v in u)}"
    at = f" at t = {t:.3g} {unit}" if t is not None else ""
    return f"no inverse: {what}{at}; give u_limit"


def u_outside(u: np.ndarray, low: np.ndarray, high: np.ndarray) -> tuple[float, ...]:
    """Per input, the applied value farthest outside ``[low, high]`` (NaN: never outside).

    Parameters
    ----------
    u : numpy.ndarray of shape (N, p)
        The applied inputs (samples 1 ... N).
    low, high : numpy.ndarray of shape (p,)
        The limits in force.

    Returns
    -------
    tuple of float of length p
    """
    out = []
    for j in range(u.shape[1]):
        col = u[:, j][np.isfinite(u[:, j])]
        excess = np.concatenate([low[j] - col, col - high[j]])
        if not excess.size or not excess.max() > 0:
            out.append(math.nan)
            continue
        k = int(np.argmax(excess))
        out.append(float(col[k % col.size]))
    return tuple(out)


def outside_text(
    values: Sequence[float], limits: Sequence[Sequence[float]], inputs: Sequence[str] = ()
) -> str:
    """Per input that left its limits, "u reached 6.35 outside [0, 4]" ("" when none).

    Parameters
    ----------
    values : sequence of float
        :func:`u_outside` of the run.
    limits : sequence of (low, high)
        The limits in force, one per input.
    inputs : sequence of str, optional
        Input names (default "u" for one input, u0, u1, ... otherwise).
    """
    names = list(inputs) or (["u"] if len(values) == 1 else [f"u{i}" for i in range(len(values))])
    parts = [
        f"{names[i]} reached {v:.3g} outside {_interval(limits[i])}"
        for i, v in enumerate(values)
        if not math.isnan(v)
    ]
    return ", ".join(parts)


RELAY_SHARE = 0.5
"""An input at a limit at least this share of the samples ..."""
RELAY_REVERSALS = 10
"""... that changes direction at least this often drives the plant as a relay."""


def relay_text(res: SimResult, metrics: Sequence[dict], time_unit: str) -> str:
    """The status cell's "; relay: ..." part of an input driven from limit to limit, or "".

    Parameters
    ----------
    res : SimResult
    metrics : list of dict
        ``res.metrics()``'s values, one per input (their ``saturated`` share).
    time_unit : str
        The plant's time unit.

    Returns
    -------
    str
        E.g. "; relay: q at a limit 99.7% of the samples, 159 reversals in 120 min".
    """
    parts = []
    for j, name in enumerate(res.inputs):
        share = float(metrics[j].get("saturated", math.nan))
        if not share >= RELAY_SHARE:
            continue
        n = direction_reversals(res.u[1:, j])
        if n >= RELAY_REVERSALS:
            parts.append(f"{name} at a limit {share:.1%} of the samples, {n} reversals")
    if not parts:
        return ""
    span = float(res.t[-1] - res.t[0])
    return f"; relay: {'; '.join(parts)} in {span:.3g} {time_unit}"
