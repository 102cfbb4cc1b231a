"""Sensor models: what a controller measures of the plant's true output.

The measurement of output j at sample k is

    y_meas,k = Q_j(y_k + n_k),       Q_j(x) = Δ_j floor(x / Δ_j + 1/2)   (Δ_j > 0)

with n the measurement noise (white Gaussian of a given standard deviation, seeded, or
a given sequence) and Q_j a uniform quantiser of step Δ_j (the identity where Δ_j = 0).
:func:`quantize` is written with the operations the compiled loops use (a division,
an addition of 1/2, ``floor`` and a product), so every engine measures the same bits.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .._validation import as_real_array, check_int
from ..exceptions import InvalidParameterError, ShapeError

__all__ = ["NoiseSpec", "measurement_noise", "quantization_steps", "quantize"]

NoiseSpec = float | np.ndarray | Callable[[float], Any] | None
"""A standard deviation (one for every output or one per output), a noise sequence on
the time grid, or a callable of t returning the noise (one value or one per output)."""


def _per_output(value: Any, q: int, name: str) -> np.ndarray:
    arr = as_real_array(value, name)
    if arr.ndim == 0:
        arr = np.full(q, float(arr))
    if arr.shape != (q,):
        raise ShapeError(f"{name} must be a number or one per output ({q}), got shape {arr.shape}")
    if np.any(arr < 0):
        raise InvalidParameterError(f"{name} must be >= 0, got {arr.tolist()}")
    return arr


def measurement_noise(
    spec: NoiseSpec, t: np.ndarray, q: int, seed: int | None = None
) -> np.ndarray:
    """The measurement noise n_k on the time grid.

    Parameters
    ----------
    spec : float, array, callable or None
        None: no noise. A number or an array of shape (q,): the standard deviation of
        white Gaussian noise per output. An array of shape (N + 1,) or (N + 1, q): the
        noise itself. A callable of t: evaluated on the grid (one value or one per
        output).
    t : numpy.ndarray of shape (N + 1,)
        The run's time grid.
    q : int
        Number of outputs.
    seed : int, optional
        Seed of ``numpy.random.default_rng`` for Gaussian noise; None means 0, so two
        runs with the same arguments measure the same noise.

    Returns
    -------
    numpy.ndarray of shape (N + 1, q)

    Raises
    ------
    ShapeError, InvalidParameterError, NonFiniteError
        For a sequence of the wrong length, a negative standard deviation, a non-finite
        value or a seed that is not a non-negative integer.
    """
    n = len(t)
    if spec is None:
        return np.zeros((n, q))
    seed = 0 if seed is None else check_int(seed, "seed", minimum=0)
    if callable(spec):
        values = np.array([np.asarray(spec(float(tk)), dtype=float).reshape(-1) for tk in t])
        return _sequence(values, n, q, "measurement_noise (callable)")
    arr = as_real_array(spec, "measurement_noise")
    if arr.ndim == 0 or (arr.ndim == 1 and arr.shape[0] == q and arr.shape[0] != n):
        sd = _per_output(arr, q, "measurement_noise")
        return np.random.default_rng(seed).standard_normal((n, q)) * sd
    return _sequence(arr, n, q, "measurement_noise")


def _sequence(values: np.ndarray, n: int, q: int, name: str) -> np.ndarray:
    if values.ndim == 1:
        values = values[:, None]
    if values.ndim == 2 and values.shape == (n, 1) and q > 1:
        values = np.repeat(values, q, axis=1)
    if values.shape != (n, q):
        raise ShapeError(
            f"{name} must be a standard deviation (a number or one per output, {q}) or "
            f"a sequence of shape ({n},) or ({n}, {q}) on the time grid, got {values.shape}"
        )
    if not np.all(np.isfinite(values)):
        raise InvalidParameterError(f"{name} must be finite")
    return np.array(values, dtype=float)


def quantization_steps(spec: float | np.ndarray | None, q: int) -> np.ndarray:
    """Quantiser steps Δ_j per output (0: no quantisation).

    Parameters
    ----------
    spec : float, array of shape (q,) or None
    q : int

    Returns
    -------
    numpy.ndarray of shape (q,)
    """
    if spec is None:
        return np.zeros(q)
    return _per_output(spec, q, "quantization")


def quantize(y: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Δ floor(y / Δ + 1/2) per output where Δ > 0, y itself where Δ = 0.

    Parameters
    ----------
    y : numpy.ndarray of shape (..., q)
    steps : numpy.ndarray of shape (q,)

    Returns
    -------
    numpy.ndarray of the shape of ``y``
    """
    y = np.asarray(y, dtype=float)
    on = steps > 0
    if not on.any():
        return y.copy()
    safe = np.where(on, steps, 1.0)
    return np.where(on, np.floor(y / safe + 0.5) * safe, y)
