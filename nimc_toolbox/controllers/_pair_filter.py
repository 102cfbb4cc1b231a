"""Learning pairs that do not differentiate the measurement: a state-variable filter.

The seed's pairs (eq 3.26, and the robust formulation's window of
:class:`~nimc_toolbox.controllers._learning.LearningPairs`) are finite differences of
the measured output: the n-th derivative's noise grows as σ / Δt^n (on Table 4.2 at
1e-3 rad: about 24 rad/s² against a signal near 1). Here the measured y and the
applied u pass through the same stable low-pass

    F(s) = w^k / (s + w)^k,   k = n + 1,

realised with the states ξ_i = y_f^(i) / w^i (i = 0 .. k-1), so y_f, y_f', ..., y_f^(n)
are *states* of the filter (no differencing; k = n + 1 keeps s^n F(s) strictly proper,
so white noise reaches the top derivative through one first-order lag). The pair is
(y_f, ..., y_f^(n)) -> u_f (a state-variable filter, or Poisson-moment, pair).

Discretisation (exact for the sampled signals): u is held on each interval (zero-order
hold), y is interpolated linearly between its samples (first-order hold), each through
the matrix exponential of the realisation (:func:`filter_matrices`).

What it costs: a linear inverse u = c^T D holds for the filtered pair exactly (F
commutes with differentiation); a nonlinear one u = g(D) does not, F[g(D)] - g(F[D]) =
k / (2 w²) Ḋ^T ∇²g(D) Ḋ + O(w⁻³) (the first-order terms of F ≈ 1 - k s / w cancel),
second order in (rate of the motion / w) and proportional to g's curvature. Noise:
σ g_i(w) on y_f^(i), g_i from :func:`pair_noise_gains` (for white noise of sd σ per
sample, ≈ σ sqrt(Δt) w^(i + 1/2) sqrt(B(i + 1/2, k - i - 1/2) / (2π)) while w Δt is
small, :func:`continuous_noise_gain`). So w trades noise (small w) against the
curvature mismatch (large w); :func:`pair_filter_rule` picks it in the loop's scales.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..exceptions import InvalidParameterError

__all__ = [
    "PAIR_FILTER_CEILING",
    "PAIR_FILTER_FLOOR",
    "PAIR_FILTER_MULTIPLE",
    "PAIR_FILTER_NOISE_RATIO",
    "PAIR_FILTER_STEP_LIMIT",
    "FilteredPairs",
    "continuous_noise_gain",
    "filter_matrices",
    "pair_filter_rule",
    "pair_noise_gains",
]

PAIR_FILTER_MULTIPLE = 10.0
"""w / ω of the pair filter on a clean sensor (ω the reference filter's fastest pole)."""

PAIR_FILTER_FLOOR = 2.0
"""Smallest w / ω the noise rule may choose (the curvature mismatch grows as (ω / w)²)."""

PAIR_FILTER_CEILING = 10.0
"""Largest w / ω the noise rule may choose (as on a clean sensor)."""

PAIR_FILTER_NOISE_RATIO = 0.05
"""Largest σ g_n(w) / (s ω^n): noise on the pair's top derivative over its own scale."""

PAIR_FILTER_STEP_LIMIT = 1.0
"""Largest w Δt (the filter stays well below the sampling rate's Nyquist frequency)."""


def _realisation(k: int) -> tuple[np.ndarray, np.ndarray]:
    """(Ā, B̄) with ξ' = w (Ā ξ + B̄ y) for ξ_i = y_f^(i) / w^i, shape (k, k), (k, 1)."""
    A = np.diag(np.ones(k - 1), 1)
    A[-1, :] = [-math.comb(k, i) for i in range(k)]
    B = np.zeros((k, 1))
    B[-1, 0] = 1.0
    return A, B


def filter_matrices(k: int, w_dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One sample of F(s) = w^k / (s + w)^k in the scaled states ξ_i = y_f^(i) / w^i.

    Parameters
    ----------
    k : int
        Filter order, >= 1.
    w_dt : float
        w Δt, > 0.

    Returns
    -------
    Phi, G0, G1 : numpy.ndarray of shape (k, k), (k, 1), (k, 1)
        ξ_{j+1} = Phi ξ_j + G0 x_j + G1 (x_{j+1} - x_j) for an input linear between
        its samples x_j, x_{j+1} (first-order hold; G1 = 0 is the zero-order hold).
    """
    A, B = _realisation(k)
    M = np.zeros((k + 2, k + 2))
    M[:k, :k] = A * w_dt
    M[:k, k : k + 1] = B * w_dt
    M[k, k + 1] = 1.0
    E = scipy.linalg.expm(M)
    return E[:k, :k], E[:k, k : k + 1], E[:k, k + 1 : k + 2]


def pair_noise_gains(order: int, w: float, dt: float, k: int | None = None) -> np.ndarray:
    """Standard deviation of y_f^(i), i = 0 .. n, for unit white noise on the samples of y.

    Exact for the discretisation of :func:`filter_matrices` (the stationary covariance of
    the first-order-hold filter driven by independent samples, a discrete Lyapunov
    equation).

    Parameters
    ----------
    order : int
        Plant order n.
    w : float
        Filter speed (1 / time unit).
    dt : float
        Sampling period.
    k : int, optional
        Filter order (default n + 1).

    Returns
    -------
    numpy.ndarray of shape (n + 1,)
    """
    k = order + 1 if k is None else k
    Phi, G0, G1 = filter_matrices(k, w * dt)
    G = Phi @ G1 + G0 - G1  # η_j = ξ_j - G1 ε_j is driven by ε_j through G
    P = scipy.linalg.solve_discrete_lyapunov(Phi, G @ G.T) + G1 @ G1.T
    return np.sqrt(np.diag(P)[: order + 1]) * w ** np.arange(order + 1)


def continuous_noise_gain(i: int, k: int, w: float, dt: float) -> float:
    """σ-free sd of y_f^(i) for white noise of unit sd per sample, while w Δt << 1.

    The noise as continuous white noise of spectral density Δt:
    sqrt(Δt / (2π) ∫ x^(2i) w^(2i+1) / (1 + x²)^k dx) = sqrt(Δt) w^(i+1/2)
    sqrt(B(i + 1/2, k - i - 1/2) / (2π)); finite for i < k - 1/2.
    """
    beta = math.gamma(i + 0.5) * math.gamma(k - i - 0.5) / math.gamma(k)
    return math.sqrt(dt) * w ** (i + 0.5) * math.sqrt(beta / (2.0 * math.pi))


def pair_filter_rule(
    order: int, dt: float, filter_speed: float, relative_sd: float | None, multiple: float | None
) -> float:
    """The pair filter's speed w in the loop's scales.

    Parameters
    ----------
    order : int
        Plant order n.
    dt : float
        Sampling period.
    filter_speed : float
        ω, the reference filter's fastest pole (1 / time unit).
    relative_sd : float or None
        σ / s, the sensor's noise over the output scale (None or 0: a clean sensor).
    multiple : float or None
        w / ω given by the caller (None: the rule).

    Returns
    -------
    float
        ``multiple`` ω if given; on a clean sensor ``PAIR_FILTER_MULTIPLE`` ω; else the
        largest w in [``PAIR_FILTER_FLOOR`` ω, ``PAIR_FILTER_CEILING`` ω] whose top
        derivative's noise σ g_n(w) is at most ``PAIR_FILTER_NOISE_RATIO`` s ω^n
        (:func:`continuous_noise_gain`); never above ``PAIR_FILTER_STEP_LIMIT`` / Δt.
    """
    cap = PAIR_FILTER_STEP_LIMIT / dt
    if multiple is not None:
        return min(multiple * filter_speed, cap)
    if not relative_sd:
        return min(PAIR_FILTER_MULTIPLE * filter_speed, cap)
    k = order + 1
    unit = continuous_noise_gain(order, k, 1.0, dt)  # g_n(w) = unit w^(n + 1/2)
    target = PAIR_FILTER_NOISE_RATIO * filter_speed**order / relative_sd
    w = (target / unit) ** (1.0 / (order + 0.5))
    w = min(max(w, PAIR_FILTER_FLOOR * filter_speed), PAIR_FILTER_CEILING * filter_speed)
    return min(w, cap)


class FilteredPairs:
    """(D, u) pairs from the state-variable filter F(s) = w^k / (s + w)^k (module docstring).

    The same interface as :class:`~nimc_toolbox.controllers._learning.LearningPairs`:
    :meth:`add_output` with y_{k-1} returns the newest pair, :meth:`add_input` keeps
    u_k (held until the next output). The pair is complete at once (``lead`` 0): both
    sides carry the filter's lag.

    Parameters
    ----------
    order : int
        Plant order n.
    dt : float
        Sampling period.
    y0 : numpy.ndarray of shape (q,)
        Initial outputs (the output filter starts at rest there).
    speed : float
        w, > 0 (1 / time unit; :func:`pair_filter_rule`).
    filter_order : int, optional
        k, >= n + 1 (default n + 1; n + 2 passes the top derivative's noise through two
        lags; the curvature mismatch grows as k).

    Notes
    -----
    No pair is handed out until the filters have forgotten their start (``memory``
    samples, (k + 3 sqrt(k)) / w), nor while an input marked unusable (a limit acted
    on it) is within the last ``memory`` samples.
    """

    lead = 0

    def __init__(
        self, order: int, dt: float, y0: np.ndarray, speed: float, filter_order: int | None = None
    ) -> None:
        if not (np.isfinite(speed) and speed > 0):
            raise InvalidParameterError(f"speed must be finite and > 0, got {speed!r}")
        k = order + 1 if filter_order is None else int(filter_order)
        if k < order + 1:
            raise InvalidParameterError(
                f"filter_order must be >= order + 1 = {order + 1}, got {filter_order!r}"
            )
        self.order, self.dt, self.speed = order, dt, float(speed)
        self.k = k
        self._Phi, self._G0, self._G1 = filter_matrices(k, self.speed * dt)
        self._scale = self.speed ** np.arange(order + 1)
        y0 = np.asarray(y0, dtype=float).reshape(-1)
        self._xy = np.zeros((k, y0.size))
        self._xy[0] = y0
        self._xu: np.ndarray | None = None
        self._y_prev = y0.copy()
        self._u: np.ndarray | None = None
        self.memory = math.ceil((k + 3.0 * math.sqrt(k)) / (self.speed * dt))
        self._wait = self.memory

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Phi, G0, G1) of :func:`filter_matrices` for this w Δt (copies)."""
        return self._Phi.copy(), self._G0.copy(), self._G1.copy()

    @property
    def scale(self) -> np.ndarray:
        """w^i, i = 0 .. n: D_i = w^i ξ_i, shape (n + 1,) (a copy)."""
        return self._scale.copy()

    def state(self) -> np.ndarray:
        """The window's state for the compiled step, shape (2 k q + 2 q + 2,).

        In order: ξ of the output filter (k x q, column by column), y_{k-1}, ξ of the
        input filter (zeros before the first input), the input held now, samples left
        to wait, and whether an input has acted (1.0 or 0.0).
        """
        q = self._xy.shape[1]
        xu = np.zeros((self.k, q)) if self._xu is None else self._xu
        u = np.zeros(q) if self._u is None else self._u
        return np.concatenate(
            [
                self._xy.ravel(order="F"),
                self._y_prev,
                xu.ravel(order="F"),
                u,
                [float(self._wait), 0.0 if self._u is None else 1.0],
            ]
        )

    def noise_gains(self) -> np.ndarray:
        """Sd of each derivative of the pair per unit white noise on y, shape (n + 1,)."""
        return pair_noise_gains(self.order, self.speed, self.dt, self.k)

    def add_output(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Advance both filters over the last interval; return the pair at its end.

        Parameters
        ----------
        y : numpy.ndarray of shape (q,)
            Measured outputs y_{k-1}.

        Returns
        -------
        (D, u) or None
            D of shape (q, n + 1) (y_f, ..., y_f^(n)) and u_f of shape (q,); None while
            the filters remember their start or an unusable input.
        """
        y = np.asarray(y, dtype=float).reshape(-1)
        if self._u is None or self._xu is None:  # no input acted yet
            self._y_prev = y.copy()
            return None
        Phi, G0, G1 = self._Phi, self._G0, self._G1
        self._xy = Phi @ self._xy + G0 @ self._y_prev[None, :] + G1 @ (y - self._y_prev)[None, :]
        self._xu = Phi @ self._xu + G0 @ self._u[None, :]
        self._y_prev = y.copy()
        if self._wait > 0:
            self._wait -= 1
            return None
        D = (self._xy[: self.order + 1] * self._scale[:, None]).T
        return D, self._xu[0].copy()

    def add_input(self, u: np.ndarray, usable: bool = True) -> None:
        """Keep the input u_k applied now (its filter starts at rest at the first one).

        Parameters
        ----------
        u : numpy.ndarray of shape (q,)
            The input applied to the plant.
        usable : bool, default True
            False: no pair until the filters have forgotten it (``memory`` samples).
        """
        u = np.asarray(u, dtype=float).reshape(-1)
        if self._xu is None:
            self._xu = np.zeros((self.k, u.size))
            self._xu[0] = u
        self._u = u.copy()
        if not usable:
            self._wait = max(self._wait, self.memory)
