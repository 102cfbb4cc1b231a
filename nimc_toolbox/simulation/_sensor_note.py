"""The sentence a run through a sensor gets when its controller was not told the noise.

A NIMC built without ``noise_sd`` differentiates the measured output as if it were
exact: under measurement noise or a quantiser its input chatters (measured in trial 7:
a quantised positioner's input bang-bang, saturated at 90 % of the samples) and
nothing said why. :func:`sensor_note` says it from the run's own numbers (its input's
total variation and chatter) and gives the value to pass: the noise's sd, or a
quantiser's Δ/√12 (the sd of a uniform rounding error, Sheppard). It changes no run.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["sensor_note", "suggested_noise_sd"]


def suggested_noise_sd(sensor: Mapping[str, Any]) -> tuple[list[float] | None, str]:
    """The ``noise_sd`` a sensor calls for, per output, and how it was found.

    Parameters
    ----------
    sensor : mapping
        A run's ``meta["sensor"]``: ``measurement_noise`` (a number, a list of them, or
        a description) and ``quantization`` (steps per output, 0 where none).

    Returns
    -------
    (list of float or None, str)
        The sd per output (None when the noise is a callable or a long sequence whose
        level the note cannot read) and the words that explain it, e.g.
        "a quantiser of step Δ: Δ/√12 = 2.89e-05".
    """
    noise = sensor.get("measurement_noise")
    steps = np.atleast_1d(np.asarray(sensor.get("quantization") or 0.0, dtype=float))
    quant = steps / math.sqrt(12.0)
    sd: np.ndarray | None
    if noise is None:
        sd = np.zeros_like(quant)
    elif isinstance(noise, int | float) or (
        isinstance(noise, list) and all(isinstance(v, int | float) for v in noise)
    ):
        sd = np.atleast_1d(np.asarray(noise, dtype=float))
    else:
        sd = None
    words = []
    if np.any(steps > 0):
        q = ", ".join(f"{v:.3g}" for v in quant)
        d = ", ".join(f"{v:.3g}" for v in steps)
        words.append(f"a quantiser of step Δ = {d}: Δ/√12 = {q}")
    if sd is None:
        return None, "; ".join([*words, "the noise's sd: estimation.estimate_noise_sd"])
    if np.any(sd > 0):
        words.append(f"the noise's sd {', '.join(f'{v:.3g}' for v in sd)}")
    total = np.sqrt(sd**2 + quant**2)  # independent errors add in variance
    return [float(v) for v in total], " and ".join(words)


def sensor_note(
    meta: Mapping[str, Any], u_tv: Sequence[float], chatter: Sequence[float]
) -> str | None:
    """One sentence for a run through a sensor whose controller had ``noise_sd=None``.

    Parameters
    ----------
    meta : mapping
        The run's ``meta``: ``sensor`` (present when a sensor was simulated) and
        ``controller_noise_sd`` (present for a controller with a ``noise_sd``; None
        when it was not given).
    u_tv, chatter : sequence of float
        Per input, the total variation of u and the fraction of samples that flip
        its rate (:func:`~nimc_toolbox.simulation._metrics.effort_metrics`).

    Returns
    -------
    str or None
        E.g. "the controller was not given noise_sd: u's total variation 755, its rate
        flips at 44% of the samples (chatter); NIMC(..., noise_sd=2.89e-05) (a quantiser
        of step Δ = 0.0001: Δ/√12 = 2.89e-05)". None without a sensor, for a controller that has no
        ``noise_sd`` or was given one.
    """
    sensor = meta.get("sensor")
    if not sensor or "controller_noise_sd" not in meta or meta["controller_noise_sd"] is not None:
        return None
    sd, how = suggested_noise_sd(sensor)
    tv = ", ".join(f"{v:.3g}" for v in u_tv)
    ch = ", ".join(f"{c:.0%}" if np.isfinite(c) else "(too few samples)" for c in chatter)
    if sd is None:
        arg = "<sd>"
    else:
        arg = f"{sd[0]:.3g}" if len(sd) == 1 else str([float(f"{v:.3g}") for v in sd])
    return (
        f"the controller was not given noise_sd: u's total variation {tv}, its rate flips "
        f"at {ch} of the samples (chatter); NIMC(..., noise_sd={arg}) ({how})"
    )
