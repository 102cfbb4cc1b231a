"""The noise level of a measured signal, estimated from the signal itself."""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_real_array, check_int
from ..exceptions import InvalidParameterError

__all__ = ["MAD_TO_SD", "TRIM", "estimate_noise_sd"]

MAD_TO_SD = 1.0 / 0.6744897501960817
"""Standard deviation of a Gaussian over its median absolute deviation."""

TRIM = 4.0
"""Differences beyond this many robust standard deviations are left out of the RMS."""


def estimate_noise_sd(signal: np.ndarray, *, difference: int = 3) -> np.ndarray:
    """Standard deviation of white measurement noise on a smooth signal, per channel.

    The ``difference``-th backward difference of a sampled smooth signal is of order
    Δt^difference and nearly vanishes, while that of white noise of standard deviation
    σ has standard deviation σ sqrt(C(2m, m)) (m = ``difference``). The estimate is the
    root mean square of the differences, leaving out those beyond ``TRIM`` times a
    robust first estimate (1.4826 median|∇^m y|: the few samples where the signal
    itself jumps), over sqrt(C(2m, m)). (The median alone is coarse on a quantised
    signal, whose differences are whole multiples of the step.)

    Quantisation of step Δ alone reads as σ ≈ Δ / sqrt(12) when the signal moves across
    many levels, and as 0 on a signal that rests on one level.

    Parameters
    ----------
    signal : array_like of shape (N,) or (N, q)
        Measured samples (at least ``difference + 8``).
    difference : int, default 3
        m: 2 or 3 suits signals sampled fast against their own dynamics.

    Returns
    -------
    numpy.ndarray of shape (q,)

    Raises
    ------
    InvalidParameterError
        If the signal is too short or ``difference`` < 1.
    """
    m = check_int(difference, "difference", minimum=1)
    y = as_real_array(signal, "signal")
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2 or y.shape[0] < m + 8:
        raise InvalidParameterError(
            f"signal must have shape (N,) or (N, q) with N >= {m + 8}, got {y.shape}"
        )
    dm = np.diff(y, n=m, axis=0)
    scale = math.sqrt(math.comb(2 * m, m))
    rough = MAD_TO_SD * np.median(np.abs(dm), axis=0)  # robust, but coarse on quantised data
    out = np.zeros(y.shape[1])
    for j in range(y.shape[1]):
        keep = np.abs(dm[:, j]) <= TRIM * rough[j]
        if rough[j] > 0 and keep.any():
            out[j] = math.sqrt(float(np.mean(dm[keep, j] ** 2)))
    return out / scale
