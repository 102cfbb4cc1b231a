"""Steady-state Kalman differentiator on a chain of integrators (model-free).

Per output the state is x = (y, y', ..., y^(n)) and its (n + 1)-th derivative is white
noise of intensity s²; the measurement is y plus white noise of variance σ². Sampled
exactly at Δt:

    x_{k+1} = A x_k + w_k,   A = the Taylor matrix of the chain,
    Q[i, j] = s² Δt^(2m-1-i-j) / ((m-1-i)! (m-1-j)! (2m-1-i-j)),   m = n + 1,
    y_k = x_k[0] + v_k,      R = σ².

The stationary filter x̂_k = A x̂_{k-1} + K (y_k - (A x̂_{k-1})[0]) uses the gain
K = P Cᵀ (C P Cᵀ + R)⁻¹ of the prior covariance P that python-control's
``dlqe(A, I, C, Q, R)`` returns (its L = A K is the predictor form's gain).

Only the ratio s²/σ² matters. It is set by a bandwidth ω (rad/s): s² = ω^(2m) σ² Δt,
for which the continuous-time limit of the filter has its m poles on a Butterworth
pattern of radius ω. The posterior covariance of the error, σ² times
:attr:`KalmanDifferentiator.error_covariance`'s unit matrix, is the estimate's error
covariance for signals that follow the model (a polynomial of degree n is followed
exactly, so its estimate is unbiased once the start has died out).
"""

from __future__ import annotations

import math

import casadi as ca
import control
import numpy as np
from scipy.linalg import solve_discrete_lyapunov

from .._validation import check_int, check_positive
from ..exceptions import InvalidParameterError

__all__ = ["MATCH_CAP", "KalmanDifferentiator", "chain_model", "kalman_gain"]

MATCH_CAP = 1.2
"""Largest ωΔt :meth:`KalmanDifferentiator.match_bandwidth` sets."""


def chain_model(levels: int, dt: float, intensity: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, Q) of the sampled chain of ``levels`` integrators (see the module docstring)."""
    m = levels
    A = np.zeros((m, m))
    Q = np.zeros((m, m))
    for i in range(m):
        for j in range(i, m):
            A[i, j] = dt ** (j - i) / math.factorial(j - i)
        for j in range(m):
            p = 2 * m - 1 - i - j
            Q[i, j] = (
                intensity * dt**p / (math.factorial(m - 1 - i) * math.factorial(m - 1 - j) * p)
            )
    return A, Q


def kalman_gain(A: np.ndarray, Q: np.ndarray, R: float) -> tuple[np.ndarray, np.ndarray]:
    """Stationary filter gain K (m,) and posterior covariance (m, m) for y = x[0] + v."""
    m = A.shape[0]
    C = np.zeros((1, m))
    C[0, 0] = 1.0
    _, P, _ = control.dlqe(A, np.eye(m), C, Q, np.array([[R]]))
    P = np.asarray(P, dtype=float)
    S = float(P[0, 0] + R)
    K = P[:, 0] / S
    post = P - np.outer(K, P[0, :])
    return K, 0.5 * (post + post.T)


class KalmanDifferentiator:
    """Model-free state estimator: a stationary Kalman filter on a chain of integrators.

    Parameters
    ----------
    order : int
        Plant order n: the levels 0 ... n are estimated.
    bandwidth : float, optional
        ω (rad/s): the filter's poles (see the module docstring). Default
        ``bandwidth_samples / Δt``.
    bandwidth_samples : float, default 0.1
        ωΔt when ``bandwidth`` is not given (0.1 rad per sample).
    noise_sd : float or array of shape (q,), optional
        σ: only scales :attr:`error_covariance` (the gain depends on ω alone).
    inner_multiple : float, optional
        Follow the controller: a NIMC calls :meth:`match_bandwidth` with its inner
        bandwidth λ at every reset, and ω becomes ``inner_multiple`` λ (capped at
        ``MATCH_CAP`` / Δt). Measured: ω at or below about 2 λ destabilised the robust
        NIMC's inner loop once its inverse was accurate (docs/sensors.md).
    """

    def __init__(
        self,
        order: int,
        *,
        bandwidth: float | None = None,
        bandwidth_samples: float = 0.1,
        noise_sd: float | None = None,
        inner_multiple: float | None = None,
    ) -> None:
        self.order = check_int(order, "order", minimum=1)
        self.inner_multiple = (
            None if inner_multiple is None else check_positive(inner_multiple, "inner_multiple")
        )
        self._matched: float | None = None
        self.bandwidth = None if bandwidth is None else check_positive(bandwidth, "bandwidth")
        self.bandwidth_samples = check_positive(bandwidth_samples, "bandwidth_samples")
        if self.bandwidth is None and self.bandwidth_samples >= 1.5:
            raise InvalidParameterError(
                f"bandwidth_samples must be < 1.5 rad per sample, got {bandwidth_samples!r}"
            )
        self.noise_sd = None if noise_sd is None else check_positive(noise_sd, "noise_sd")

    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Start a run at rest at ``y0`` (shape (q,)): y = y0, every derivative zero."""
        self.dt = dt = check_positive(dt, "dt")
        if self._matched is not None:
            self.bandwidth_used = min(self._matched, MATCH_CAP / dt)
        elif self.bandwidth is not None:
            self.bandwidth_used = self.bandwidth
        else:
            self.bandwidth_used = self.bandwidth_samples / dt
        m = self.order + 1
        A, Q = chain_model(m, dt, self.bandwidth_used ** (2 * m) * dt)
        self.A = A
        self.K, self._post = kalman_gain(A, Q, 1.0)
        y0 = np.asarray(y0, dtype=float).reshape(-1)
        self._x = np.zeros((m, y0.size))
        self._x[0] = y0

    def match_bandwidth(self, inner: float) -> None:
        """Told the controller's inner bandwidth λ (rad/s) before a reset.

        With ``inner_multiple`` the next :meth:`reset` uses ω = ``inner_multiple`` λ;
        without it, nothing changes.
        """
        if self.inner_multiple is not None:
            self._matched = self.inner_multiple * check_positive(inner, "inner")

    @property
    def error_covariance(self) -> np.ndarray:
        """Stationary error covariance of the levels, shape (n + 1, n + 1).

        For σ = 1, times ``noise_sd²`` when it is given.
        """
        s = 1.0 if self.noise_sd is None else self.noise_sd**2
        return s * self._post

    @property
    def noise_covariance(self) -> np.ndarray:
        """Stationary covariance of the error caused by the measurement noise alone.

        The error of a signal the model follows without process noise (a polynomial of
        degree <= n): e = M e_prev - K v with M = (I - K C) A, so Σ = M Σ Mᵀ + σ² K Kᵀ
        (a discrete Lyapunov equation). For σ = 1, times ``noise_sd²`` when given.
        Shape (n + 1, n + 1).
        """
        m = self.A.shape[0]
        C = np.zeros((1, m))
        C[0, 0] = 1.0
        M = (np.eye(m) - np.outer(self.K, C)) @ self.A
        sigma = solve_discrete_lyapunov(M, np.outer(self.K, self.K))
        s = 1.0 if self.noise_sd is None else self.noise_sd**2
        return s * sigma

    def update(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Predict one sample, correct with ``y`` (q,); the levels, shape (n + 1, q)."""
        x = self.A @ self._x
        x += np.outer(self.K, np.asarray(y, dtype=float).reshape(-1) - x[0])
        self._x = x
        return x.copy()

    def casadi_update(self, q: int) -> tuple[ca.Function, np.ndarray]:
        """The update as ``(x, y, u) -> (x_next, X)`` and the state :meth:`reset` left.

        x holds the levels row by row (shape ((n + 1) q,)); X is (n + 1, q); u is not
        used (model-free).
        """
        m = self.order + 1
        x = ca.SX.sym("x", m * q)
        y = ca.SX.sym("y", q)
        u = ca.SX.sym("u", q)
        X = ca.reshape(x, q, m).T
        pred = ca.mtimes(ca.DM(self.A), X)
        new = pred + ca.mtimes(ca.DM(self.K[:, None]), (y - pred[0, :].T).T)
        f = ca.Function(
            "kalman_differentiator",
            [x, y, u],
            [ca.reshape(new.T, m * q, 1), new],
            ["x", "y", "u"],
            ["x_next", "X"],
        )
        return f, self._x.ravel().copy()

    def __repr__(self) -> str:
        bw = (
            f"bandwidth={self.bandwidth:g}"
            if self.bandwidth
            else (f"bandwidth_samples={self.bandwidth_samples:g}")
        )
        return f"KalmanDifferentiator(order={self.order}, {bw})"
