"""A sensor as large as the output's operating span is named before the run (a unit slip).

A noise sd of 0.04 on an output that lives in [0.008, 0.012] (a span of 0.004) ran
without a word in a user trial: the measured output was noise, the summary advised
``noise_sd=0.04``, and nothing said the number was ten times the span. Such a sensor
cannot be meant as a measurement: :func:`sensor_scale_warnings` names each output whose
noise sd (measured on the drawn sequence), quantiser step or controller ``noise_sd``
reaches :data:`SPAN_SHARE` of its operating span, and the run goes ahead.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..exceptions import SensorScaleWarning

__all__ = ["SPAN_SHARE", "sensor_scale_messages", "warn_sensor_scale"]

SPAN_SHARE = 1.0
"""A sensor figure at or above this share of the output's operating span is reported."""


def sensor_scale_messages(
    noise: np.ndarray,
    qsteps: np.ndarray,
    operating_range: Sequence[tuple[float, float]],
    outputs: Sequence[str],
    controller_noise_sd: object = None,
) -> list[str]:
    """Per output, the sensor figures that reach :data:`SPAN_SHARE` of its span.

    Parameters
    ----------
    noise : numpy.ndarray of shape (n_samples, q)
        The drawn measurement noise (zeros without noise).
    qsteps : numpy.ndarray of shape (q,)
        Quantiser steps (0 where none).
    operating_range : sequence of (low, high), length q
        The plant's operating range.
    outputs : sequence of str, length q
        Output names.
    controller_noise_sd : float or sequence of float, optional
        The controller's ``noise_sd`` (None: not given).

    Returns
    -------
    list of str
        One sentence per figure, e.g. "measurement noise sd 0.04 of output 'c' is 10x
        its operating span 0.004 [0.008, 0.012]: check its units"; empty when none.
    """
    span = np.array([hi - lo for lo, hi in operating_range], dtype=float)
    q = len(span)
    figures = [
        ("measurement noise sd", np.std(noise, axis=0) if len(noise) else np.zeros(q)),
        ("quantization step", np.broadcast_to(np.asarray(qsteps, dtype=float), (q,))),
    ]
    if controller_noise_sd is not None:
        nsd = np.broadcast_to(np.asarray(controller_noise_sd, dtype=float).ravel(), (q,))
        figures.append(("the controller's noise_sd", nsd))
    words = []
    for what, values in figures:
        for j in range(q):
            if np.isfinite(span[j]) and span[j] > 0 and values[j] >= SPAN_SHARE * span[j]:
                lo, hi = operating_range[j]
                words.append(
                    f"{what} {values[j]:.3g} of output {outputs[j]!r} is "
                    f"{values[j] / span[j]:.3g}x its operating span {span[j]:.3g} "
                    f"[{lo:.6g}, {hi:.6g}]: check its units"
                )
    return words


def warn_sensor_scale(noise: np.ndarray, qsteps: np.ndarray, plant: Any, controller: Any) -> None:
    """Warn (:class:`~nimc_toolbox.exceptions.SensorScaleWarning`) per sensor figure too large.

    The figures of :func:`sensor_scale_messages` with the plant's range and output names
    and the controller's ``noise_sd`` where it has one.
    """
    words = sensor_scale_messages(
        noise, qsteps, plant.operating_range, plant.outputs, getattr(controller, "noise_sd", None)
    )
    for text in words:
        warnings.warn(text, SensorScaleWarning, stacklevel=4)
