"""Moving-window (FIR) differentiators: finite differences and Savitzky–Golay.

Both fit a polynomial of degree ``degree`` to the newest ``window`` samples by least
squares and differentiate it (Savitzky & Golay 1964). With ``window = degree + 1`` the
fit interpolates and the estimate is the backward finite difference the robust NIMC
has always used (:func:`~nimc_toolbox.controllers._features.derivative_weights`); a
longer window averages the noise away at the price of a lag. The estimate is linear,
x̂^(i) = Σ_s W[i, s] y_s / Δt^i, so its error has two parts with closed forms:

* noise: for white noise of standard deviation σ, sd(x̂^(i)) = σ ||W[i]|| / Δt^i;
* bias: for a signal whose derivative of order ``degree + 1`` is bounded by M,
  |bias^(i)| <= M Δt^(degree+1-i) Σ_s |W[i, s]| |τ_s|^(degree+1) / (degree + 1)!
  (Taylor's remainder; τ_s is sample s's time from the evaluation point in samples).

:func:`window_error_bound` returns both.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .._validation import check_finite_scalar, check_int, check_positive
from ..exceptions import InvalidParameterError

__all__ = [
    "FiniteDifference",
    "SavitzkyGolay",
    "polynomial_weights",
    "window_error_bound",
]


def polynomial_weights(levels: int, window: int, degree: int, at: float = 0.0) -> np.ndarray:
    """Least-squares polynomial derivative weights over equally spaced samples.

    Parameters
    ----------
    levels : int
        Derivatives 0 ... levels - 1 are returned.
    window : int
        Number of samples; sample s (0 = oldest) is at time (s - window + 1) in units
        of Δt, so the newest sample is at 0.
    degree : int
        Degree of the fitted polynomial, ``degree < window``.
    at : float, default 0.0
        Evaluation time in units of Δt (0: the newest sample; -0.5: the middle of the
        newest hold interval; positive values extrapolate).

    Returns
    -------
    numpy.ndarray of shape (levels, window)
        Row i applied to the samples (oldest first) gives Δt^i y^(i)(at) of the fit.
    """
    if degree >= window:
        raise InvalidParameterError(
            f"degree must be < window, got degree {degree} and window {window}"
        )
    tau = np.arange(window, dtype=float) - (window - 1) - at
    V = np.vander(tau, degree + 1, increasing=True)  # (window, degree + 1)
    # least-squares coefficients from samples (interpolation when the window is minimal)
    coef = np.linalg.inv(V) if window == degree + 1 else np.linalg.pinv(V)
    W = np.zeros((levels, window))
    for i in range(min(levels, degree + 1)):
        W[i] = math.factorial(i) * coef[i]
    return W


def window_error_bound(
    W: np.ndarray, dt: float, at: float, degree: int, noise_sd: float, bound: float
) -> tuple[np.ndarray, np.ndarray]:
    """(noise sd, bias bound) per derivative of a window estimate (see the module docstring).

    Parameters
    ----------
    W : numpy.ndarray of shape (levels, window)
        :func:`polynomial_weights`.
    dt : float
    at : float
        The evaluation time the weights were made for.
    degree : int
        Their polynomial degree.
    noise_sd : float
        σ of white measurement noise.
    bound : float
        M >= max |y^(degree + 1)| over the window.

    Returns
    -------
    sd, bias : numpy.ndarray of shape (levels,)
    """
    levels, window = W.shape
    i = np.arange(levels)
    tau = np.abs(np.arange(window, dtype=float) - (window - 1) - at)
    sd = noise_sd * np.linalg.norm(W, axis=1) / dt**i
    rem = np.abs(W) @ tau ** (degree + 1) / math.factorial(degree + 1)
    bias = bound * rem * dt ** (degree + 1 - i)
    return sd, bias


class _Window:
    """A FIR estimator: the newest ``window`` samples, one weight matrix."""

    def __init__(self, order: int, window: int, degree: int) -> None:
        self.order = check_int(order, "order", minimum=1)
        self.window = check_int(window, "window", minimum=order + 1)
        self.degree = check_int(degree, "degree", minimum=order)
        if self.degree >= self.window:
            raise InvalidParameterError(
                f"degree must be < window, got degree {degree} and window {window}"
            )
        self.weights = polynomial_weights(order + 1, self.window, self.degree)

    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Start a run with every past sample at ``y0`` (shape (q,))."""
        self.dt = check_positive(dt, "dt")
        self._scaled = self.weights * (self.dt ** -np.arange(self.order + 1))[:, None]
        self._buf = np.tile(np.asarray(y0, dtype=float).reshape(-1), (self.window, 1))

    def update(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Append y (q,) and return the levels 0 ... n at its time, shape (n + 1, q)."""
        buf = self._buf
        buf[:-1] = buf[1:]
        buf[-1] = y
        return self._scaled @ buf

    def casadi_update(self, q: int) -> tuple[ca.Function, np.ndarray]:
        """The update as ``(x, y, u) -> (x_next, X)`` and the window :meth:`reset` left.

        x is the window of samples, oldest first, row by row (shape (window q,)); X is
        (n + 1, q); u is not used.
        """
        w = self.window
        x = ca.SX.sym("x", w * q)
        y = ca.SX.sym("y", q)
        u = ca.SX.sym("u", q)
        buf = ca.reshape(x, q, w).T  # (window, q), oldest first
        new = ca.vertcat(buf[1:, :], y.T) if w > 1 else y.T
        X = ca.mtimes(ca.DM(self._scaled), new)
        f = ca.Function(
            "window_differentiator",
            [x, y, u],
            [ca.reshape(new.T, w * q, 1), X],
            ["x", "y", "u"],
            ["x_next", "X"],
        )
        return f, self._buf.ravel().copy()

    def fir(self, dt: float) -> np.ndarray:
        """Weights of shape (n + 1, window) on the samples newest first, Δt folded in."""
        return (self.weights * (dt ** -np.arange(self.order + 1))[:, None])[:, ::-1].copy()


class FiniteDifference(_Window):
    """The polynomial through the newest n + 1 samples: today's estimate, no smoothing.

    Parameters
    ----------
    order : int
        Plant order n.
    """

    def __init__(self, order: int) -> None:
        super().__init__(order, order + 1, order)

    def __repr__(self) -> str:
        return f"FiniteDifference(order={self.order})"


class SavitzkyGolay(_Window):
    """Causal Savitzky–Golay differentiator: a least-squares polynomial over a window.

    Parameters
    ----------
    order : int
        Plant order n.
    window : int, optional
        Samples in the window; default from ``span`` at the run's Δt.
    degree : int, optional
        Degree of the fit, default n (the lowest that has an n-th derivative).
    span : float, optional
        The window's length in seconds, used when ``window`` is not given; default
        ``6 (n + 1)`` samples.
    """

    def __init__(
        self,
        order: int,
        window: int | None = None,
        *,
        degree: int | None = None,
        span: float | None = None,
    ) -> None:
        order = check_int(order, "order", minimum=1)
        deg = order if degree is None else check_int(degree, "degree", minimum=order)
        self.span = None if span is None else check_positive(span, "span")
        w = 6 * (order + 1) if window is None else window
        super().__init__(order, max(w, deg + 1) if window is None else w, deg)
        self._given_window = window is not None

    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Start a run (the window follows ``span`` at this Δt if it was given)."""
        if self.span is not None and not self._given_window:
            w = max(self.degree + 2, round(check_finite_scalar(self.span, "span") / dt) + 1)
            if w != self.window:
                self.window = w
                self.weights = polynomial_weights(self.order + 1, w, self.degree)
        super().reset(dt, y0)

    def __repr__(self) -> str:
        return f"SavitzkyGolay(order={self.order}, window={self.window}, degree={self.degree})"
