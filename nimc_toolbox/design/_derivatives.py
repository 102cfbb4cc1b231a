"""Derivatives of logged noisy samples: a centred Savitzky-Golay window chosen from the data.

Off line the whole log is known, so the window can be centred: the estimate of the i-th
derivative at time tau is the i-th derivative of the least-squares polynomial of
degree ``degree`` through the ``window`` samples around tau
(:func:`~nimc_toolbox.estimation.polynomial_weights`, the estimator block's own
weights, evaluated mid-window). With an *even* window the centre falls half-way between
two samples, t_{k-1/2}: the middle of the hold interval over which the logged u_k acted,
where :func:`~nimc_toolbox.controllers.interval_features` puts the features the robust
NIMC feeds its inverse. The estimate is linear in the samples, so its error has the two
closed-form parts of :func:`~nimc_toolbox.estimation.window_error_bound`: noise
sd = sigma ||W_i|| / dt^i and a bias below M dt^(p+1-i) sum_s |W_is| |tau_s|^(p+1) / (p+1)!
(M >= |y^(p+1)|).

The window: generalised cross-validation of the smoothed signal,
GCV(w) = mean((y - s_w)^2) / (1 - h_w)^2 with h_w the weight of the sample itself in its
own (odd, centred) smoother, the standard choice for linear smoothers; the noise level
is estimated from the signal's differences (:func:`~nimc_toolbox.estimation.estimate_noise_sd`).
This is PySINDy's ``SmoothedFiniteDifference`` with the window chosen, not fixed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike

from ..estimation import estimate_noise_sd, polynomial_weights, window_error_bound
from ..exceptions import InvalidParameterError

__all__ = ["SmoothedDerivatives", "centred_weights", "choose_window", "smooth_derivatives"]


def centred_weights(levels: int, window: int, degree: int) -> np.ndarray:
    """Weights (levels, window) of the polynomial fit evaluated at the window's centre.

    Row i applied to the samples (oldest first) gives dt^i y^(i) at the centre (half-way
    between the two middle samples for an even window).
    """
    return polynomial_weights(levels, window, degree, at=-(window - 1) / 2.0)


def _smooth(y: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Apply weights (levels, w) over every full window of y (N,): (N - w + 1, levels)."""
    return sliding_window_view(y, W.shape[1]) @ W.T


def choose_window(y: ArrayLike, degree: int, *, max_window: int | None = None) -> int:
    """The odd window (> ``degree`` + 1) that minimises GCV of the smoothed ``y``.

    Parameters
    ----------
    y : array_like of shape (n_samples,)
    degree : int
        Polynomial degree of the smoother.
    max_window : int, optional
        Largest window tried; default a tenth of the samples, at most 401.

    Returns
    -------
    int
    """
    y = np.asarray(y, dtype=float).ravel()
    top = max_window or min(401, max(degree + 4, y.size // 10))
    w = degree + 2 if (degree + 2) % 2 else degree + 3
    best, best_w = math.inf, w
    while w <= top:
        W = centred_weights(1, w, degree)
        s = _smooth(y, W)[:, 0]
        h = float(W[0, w // 2])
        resid = y[w // 2 : y.size - w // 2] - s
        gcv = float(np.mean(resid**2)) / (1.0 - h) ** 2
        if gcv < best:
            best, best_w = gcv, w
        w += 2 if w < 41 else 2 * max(1, w // 40)  # even steps keep w odd
    return best_w


@dataclass(frozen=True)
class SmoothedDerivatives:
    """Outputs and their derivatives at the middle of every hold interval of a log.

    Attributes
    ----------
    levels : numpy.ndarray of shape (N, order + 1, q)
        ``levels[k - 1, i, j]``: the i-th derivative of output j at t_{k-1/2}, for the
        intervals k = 1 ... N (NaN where the window does not fit in the log).
    valid : numpy.ndarray of bool, shape (N,)
        Intervals whose window lies inside the log.
    window : tuple of int
        The (even) window per output.
    degree : int
    noise_sd : tuple of float
        Noise level estimated per output.
    error_sd : numpy.ndarray of shape (order + 1, q)
        The noise part of each estimate's error (its standard deviation).
    """

    levels: np.ndarray
    valid: np.ndarray
    window: tuple[int, ...]
    degree: int
    noise_sd: tuple[float, ...]
    error_sd: np.ndarray

    def bias_bound(self, dt: float, bound: float, output: int = 0) -> np.ndarray:
        """Bias bound per derivative for |y^(degree + 1)| <= ``bound``.

        Parameters
        ----------
        dt : float
            The sample time the derivatives were estimated at.
        bound : float
            A bound on |y^(degree + 1)| over the window.
        output : int, default 0
            Which output's window.

        Returns
        -------
        numpy.ndarray of shape (order + 1,)
        """
        w = self.window[output]
        levels = self.levels.shape[1]
        W = centred_weights(levels, w, self.degree)
        return window_error_bound(W, dt, -(w - 1) / 2.0, self.degree, 0.0, bound)[1]


def smooth_derivatives(
    y: ArrayLike,
    dt: float,
    order: int,
    *,
    window: int | None = None,
    degree: int | None = None,
) -> SmoothedDerivatives:
    """Estimate y, y', ..., y^(order) at the middle of every hold interval.

    Parameters
    ----------
    y : array_like of shape (N + 1,) or (N + 1, q)
        Measured outputs at t_0 ... t_N.
    dt : float
        Sample time, > 0.
    order : int
        Highest derivative, >= 0.
    window : int, optional
        Samples per window (made even: the centre is mid-interval); default one more
        than the GCV choice (:func:`choose_window`) per output.
    degree : int, optional
        Polynomial degree, > ``order``; default ``order + 2``.

    Returns
    -------
    SmoothedDerivatives

    Raises
    ------
    InvalidParameterError
        For a bad ``dt``, ``order``, ``window`` or ``degree``, or too few samples.
    """
    Y = np.asarray(y, dtype=float)
    Y = Y[:, None] if Y.ndim == 1 else Y
    if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        raise InvalidParameterError(f"dt must be a positive number, got {dt!r}")
    if not (isinstance(order, int) and order >= 0):
        raise InvalidParameterError(f"order must be an integer >= 0, got {order!r}")
    p = order + 2 if degree is None else int(degree)
    if p <= order:
        raise InvalidParameterError(f"degree must exceed order {order}, got {p}")
    n1 = Y.shape[0]
    if n1 < 4 * (p + 2):
        raise InvalidParameterError(f"{n1} samples are too few for a degree-{p} window")
    if window is not None and not (isinstance(window, int) and p + 1 < window <= n1 // 2):
        raise InvalidParameterError(
            f"window must be an integer in ({p + 1}, {n1 // 2}], got {window!r}"
        )
    N, q = n1 - 1, Y.shape[1]
    levels = np.full((N, order + 1, q), np.nan)
    valid = np.zeros(N, dtype=bool)
    windows, err = [], np.empty((order + 1, q))
    noise = estimate_noise_sd(Y)
    scale = dt ** -np.arange(order + 1)
    for j in range(q):
        w = window if window is not None else choose_window(Y[:, j], p) + 1
        w += w % 2
        W = centred_weights(order + 1, w, p)
        est = _smooth(Y[:, j], W) * scale  # windows starting at sample s: centre s + (w-1)/2
        # interval k (centre k - 1/2) has its window start at k - w/2
        first = w // 2
        levels[first - 1 : first - 1 + est.shape[0], :, j] = est
        windows.append(int(w))
        err[:, j] = window_error_bound(W, dt, -(w - 1) / 2.0, p, float(noise[j]), 0.0)[0]
    valid = np.isfinite(levels).all(axis=(1, 2))
    return SmoothedDerivatives(levels, valid, tuple(windows), p, tuple(map(float, noise)), err)
