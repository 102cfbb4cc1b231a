"""Controller inputs of the two NIMC formulations: pure functions of the loop's signals.

**Seed formulation (eq 3.26).** The inverse is fed v_k and backward differences that
mix v_k with past outputs: D^(i) = ∇^i(v_k; y_{k-1}, ..., y_{k-i}) / Δt^i, e.g.
(v_k, (v_k - y_{k-1})/Δt, (v_k - 2 y_{k-1} + y_{k-2})/Δt²). It is a one-step
(dead-beat) inverse: exact when the plant is the dissertation's backward-difference
discretisation, but under a zero-order hold with an accurate integrator the sampled
plant of relative degree two has a zero near -1 that the dead-beat inverse cancels,
and the input rings and grows (docs/differences.md).

**Robust formulation (ZOH).** Estimate the state at t_{k-1} from the measured outputs
(derivatives of the polynomial through the last n + 1 samples), predict it to t_k with
the previous command, and command the highest derivative

    w_k = v^(n)_k + sum_{i<n} K_i (v^(i)_k - x̂^(i)_k),   K_i = C(n, i) λ^(n-i),

i.e. error dynamics (s + λ)^n. The inverse is evaluated at the state predicted for
the middle of the hold interval with that w_k, so u_k = C(x̂_mid, w_k). The
d-feedback path and the gain ``a`` are unchanged.

The inner bandwidth λ (:func:`inner_bandwidth_rule`) is ten times the filter's fastest
pole, capped at ``INNER_BANDWIDTH`` · min(1, (2/n)²) / Δt. The first release used the
cap alone (0.3 rad per sample for every order); measured with the exact inverse under
cvodes at Δt = 0.01 s on plants of order 1-4 (square wave ±0.5, filters with ts 1.5 and
3 s): orders 1 and 2 give smooth inputs at 0.3 (chatter ≤ 0.015), but order 3 chatters
(44 % of the samples flip the input's rate at 0.3, 1.4-1.9 % at 0.2) and order 4
diverges at 0.2-0.3 (chatter 1.1-1.5 % at 0.1, 0.3-0.4 % at 0.05). The cap keeps
orders 1-2 where they were and gives 0.133 (order 3) and 0.075 (order 4); the filter
term makes λ follow the spec instead of Δt when the sampling is fast.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..filters import NumberedBlock

__all__ = [
    "INNER_BANDWIDTH",
    "INNER_TO_FILTER",
    "FeatureMap",
    "derivative_weights",
    "dissertation_features",
    "error_gains",
    "inner_bandwidth_rule",
    "robust_features",
    "taylor_matrix",
]

INNER_BANDWIDTH = 0.3
"""Largest λΔt of the robust formulation's inner loop (rad per sample), orders 1 and 2."""

INNER_TO_FILTER = 10.0
"""The inner loop's bandwidth as a multiple of the filter's fastest pole."""


def inner_bandwidth_rule(order: int, dt: float, filter_speed: float) -> float:
    """λΔt of the robust formulation's inner loop (see the module docstring).

    Parameters
    ----------
    order : int
        Plant order n.
    dt : float
        Sampling period (s).
    filter_speed : float
        The magnitude of the reference filter's fastest pole (rad/s).

    Returns
    -------
    float
        λΔt = min(``INNER_TO_FILTER`` · filter_speed · Δt,
        ``INNER_BANDWIDTH`` · min(1, (2/n)²)).
    """
    cap = INNER_BANDWIDTH * min(1.0, (2.0 / order) ** 2)
    return min(INNER_TO_FILTER * filter_speed * dt, cap)


def dissertation_features(v: np.ndarray, past: np.ndarray, dt: float) -> np.ndarray:
    """Eq 3.26's controller inputs.

    Parameters
    ----------
    v : numpy.ndarray of shape (q,)
        Filter output v_k.
    past : numpy.ndarray of shape (n, q)
        Past outputs, newest first: y_{k-1}, ..., y_{k-n}.
    dt : float

    Returns
    -------
    numpy.ndarray of shape (q, n + 1)
        Column i is ∇^i(v_k; y_{k-1}, ...) / Δt^i.
    """
    n = past.shape[0]
    seq = np.vstack([v[None, :], past])  # v_k, y_{k-1}, ..., y_{k-n}
    cols = []
    for i in range(n + 1):
        coef = np.array([(-1) ** m * math.comb(i, m) for m in range(i + 1)])
        cols.append(coef @ seq[: i + 1] / dt**i)
    return np.column_stack(cols)


def derivative_weights(n: int) -> np.ndarray:
    """Weights of derivatives 0..n-1 at the newest of n + 1 equally spaced samples.

    Row i applied to (y_0, y_{-1}, ..., y_{-n}) (newest first) gives h^i y^(i)(t_0) of
    the degree-n polynomial through the samples (exact for polynomials of degree n).

    Returns
    -------
    numpy.ndarray of shape (n, n + 1)
    """
    tau = -np.arange(n + 1, dtype=float)  # sample times in units of h
    vander = np.vander(tau, n + 1, increasing=True)  # p(tau) = sum c_j tau^j
    inv = np.linalg.inv(vander)  # coefficients c from samples
    # derivative i at tau = 0 is i! c_i
    return np.array([math.factorial(i) * inv[i] for i in range(n)])


def taylor_matrix(n: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact step of the chain of n integrators with constant top derivative w.

    Returns ``(Phi, Gamma)`` with x(t + h) = Phi x(t) + Gamma w for the levels
    x = (y, y', ..., y^(n-1)) of one output: shapes (n, n) and (n,).
    """
    Phi = np.zeros((n, n))
    Gamma = np.zeros(n)
    for i in range(n):
        for m in range(i, n):
            Phi[i, m] = h ** (m - i) / math.factorial(m - i)
        Gamma[i] = h ** (n - i) / math.factorial(n - i)
    return Phi, Gamma


def error_gains(n: int, lam: float) -> np.ndarray:
    """K_i = C(n, i) λ^(n-i), i = 0..n-1: the error polynomial (s + λ)^n."""
    return np.array([math.comb(n, i) * lam ** (n - i) for i in range(n)])


def robust_features(
    V: np.ndarray,
    past: np.ndarray,
    w_prev: np.ndarray,
    dt: float,
    weights: np.ndarray,
    gains: np.ndarray,
    full: tuple[np.ndarray, np.ndarray],
    half: tuple[np.ndarray, np.ndarray],
) -> np.ndarray:
    """The robust formulation's controller inputs (see the module docstring).

    Parameters
    ----------
    V : numpy.ndarray of shape (q, n + 1)
        Filter output and its derivatives at sample k.
    past : numpy.ndarray of shape (n + 1, q)
        Measured outputs y_{k-1}, ..., y_{k-1-n}, newest first.
    w_prev : numpy.ndarray of shape (q,)
        The previous commanded highest derivative w_{k-1}.
    dt : float
    weights : numpy.ndarray of shape (n, n + 1)
        :func:`derivative_weights`.
    gains : numpy.ndarray of shape (n,)
        :func:`error_gains`.
    full, half : (Phi, Gamma)
        :func:`taylor_matrix` for h = dt and h = dt / 2.

    Returns
    -------
    numpy.ndarray of shape (q, n + 1)
        (x̂_mid^(0..n-1), w_k) per output.
    """
    n = weights.shape[0]
    scale = dt ** -np.arange(n)
    x_prev = (weights @ past) * scale[:, None]  # (n, q): state at t_{k-1}
    x_pred = full[0] @ x_prev + np.outer(full[1], w_prev)  # state at t_k
    w = V[:, n] + gains @ (V[:, :n].T - x_pred)
    x_mid = half[0] @ x_prev + np.outer(half[1], w)
    return np.column_stack([x_mid.T, w])


_FUNCTIONS: dict[tuple, ca.Function] = {}
""":meth:`FeatureMap.casadi_function` by (q, the matrices' values): a loop builds its
step every run, and the same map gives the same function (so the step above it is
found in its cache too)."""

_MAX_FUNCTIONS = 64

_PARAMETRIC: dict[tuple, ca.Function] = {}
""":meth:`FeatureMap.casadi_block`'s functions, by (q and the matrices' shapes)."""

_MAPS: dict[tuple, FeatureMap] = {}
"""Feature maps by (formulation, n, dt, lam) (at most ``_MAX_FUNCTIONS``)."""


@dataclass(frozen=True)
class FeatureMap:
    """Both formulations as one linear map, for the loop's hot path.

    Per output channel the features are linear in the filter's derivatives V_j, the
    past outputs and the previous command: ``D_j = A_v V_j + A_p past_j + A_w w_j``.
    The matrices are obtained by applying :func:`robust_features` or
    :func:`dissertation_features` (the readable reference) to unit inputs, so the map is that
    reference, evaluated with three products instead of a dozen small array operations.

    Attributes
    ----------
    A_v : numpy.ndarray of shape (n + 1, n + 1)
    A_p : numpy.ndarray of shape (n + 1, n + 1)
        Acting on the n + 1 newest past outputs (the dissertation formulation uses n of them).
    A_w : numpy.ndarray of shape (n + 1,)
    """

    A_v: np.ndarray
    A_p: np.ndarray
    A_w: np.ndarray

    def __call__(self, V: np.ndarray, past: np.ndarray, w_prev: np.ndarray) -> np.ndarray:
        """Features of shape (q, n + 1) from V (q, n + 1), past (n + 1, q), w_prev (q,)."""
        # w_prev[:, None] * A_w is np.outer's own arithmetic without its wrapper
        return V @ self.A_v.T + past.T @ self.A_p.T + w_prev[:, None] * self.A_w

    def casadi_function(self, q: int) -> ca.Function:
        """:meth:`__call__` as a CasADi function for ``q`` channels (the compiled loop).

        Parameters
        ----------
        q : int
            Number of channels.

        Returns
        -------
        casadi.Function
            ``features(V, past, w) -> D`` with V of shape (q, n + 1), past (n + 1, q),
            w (q, 1) and D (q, n + 1).
        """
        key = (q, *((a.shape, a.tobytes()) for a in (self.A_v, self.A_p, self.A_w)))
        hit = _FUNCTIONS.get(key)
        if hit is not None:
            return hit
        m = self.A_v.shape[0]
        V = ca.SX.sym("V", q, m)
        past = ca.SX.sym("past", self.A_p.shape[1], q)
        w = ca.SX.sym("w", q)
        D = (
            ca.mtimes(V, ca.DM(self.A_v.T))
            + ca.mtimes(past.T, ca.DM(self.A_p.T))
            + ca.mtimes(w, ca.DM(self.A_w[None, :]))
        )
        fn = ca.Function("features", [V, past, w], [D], ["V", "past", "w"], ["D"])
        if len(_FUNCTIONS) >= _MAX_FUNCTIONS:
            _FUNCTIONS.pop(next(iter(_FUNCTIONS)))
        _FUNCTIONS[key] = fn
        return fn

    def casadi_block(self, q: int) -> NumberedBlock:
        """:meth:`casadi_function` with the matrices as an input (one function per shape).

        Parameters
        ----------
        q : int
            Number of channels.

        Returns
        -------
        NumberedBlock
            ``parametric(V, past, w, c) -> D`` with c = (A_v, A_p, A_w), each column by
            column; ``constant()`` is :meth:`casadi_function`.
        """
        shapes = (q, self.A_v.shape, self.A_p.shape, self.A_w.shape)
        fn = _PARAMETRIC.get(shapes)
        if fn is None:
            m = self.A_v.shape[0]
            V = ca.SX.sym("V", q, m)
            past = ca.SX.sym("past", self.A_p.shape[1], q)
            w = ca.SX.sym("w", q)
            sizes = [self.A_v.size, self.A_p.size, self.A_w.size]
            c = ca.SX.sym("c", sum(sizes))
            av, ap, aw = ca.vertsplit(c, list(np.cumsum([0, *sizes])))
            D = (
                ca.mtimes(V, ca.reshape(av, *self.A_v.shape).T)
                + ca.mtimes(past.T, ca.reshape(ap, *self.A_p.shape).T)
                + ca.mtimes(w, ca.reshape(aw, 1, self.A_w.size))
            )
            fn = _PARAMETRIC[shapes] = ca.Function(
                "features_c", [V, past, w, c], [D], ["V", "past", "w", "c"], ["D"]
            )
        numbers = np.concatenate([a.ravel(order="F") for a in (self.A_v, self.A_p, self.A_w)])
        return NumberedBlock(fn, numbers, lambda: self.casadi_function(q))

    @classmethod
    def robust(cls, n: int, dt: float, lam: float) -> FeatureMap:
        """The robust formulation with inner bandwidth ``lam`` (rad/s)."""
        args = (
            dt,
            derivative_weights(n),
            error_gains(n, lam),
            taylor_matrix(n, dt),
            taylor_matrix(n, dt / 2),
        )

        def f(V, past, w):
            return robust_features(V[None, :], past[:, None], np.array([w]), *args)[0]

        return cls._probe(n, f, key=("robust", dt, lam))

    @classmethod
    def robust_from_state(cls, n: int, dt: float, lam: float) -> FeatureMap:
        """The robust formulation fed a state estimate instead of past outputs.

        ``past`` is then (y, y', ..., y^(n-1)) at t_{k-1} from a
        :class:`~nimc_toolbox.estimation.StateEstimator`, shape (n, q); A_p is (n + 1, n).
        """
        args = (
            dt,
            np.diag(dt ** np.arange(n, dtype=float)),  # weights @ x * dt^-i = x
            error_gains(n, lam),
            taylor_matrix(n, dt),
            taylor_matrix(n, dt / 2),
        )

        def f(V, x, w):
            return robust_features(V[None, :], x[:, None], np.array([w]), *args)[0]

        return cls._probe(n, f, n_past=n, key=("robust_from_state", dt, lam))

    @classmethod
    def dissertation(cls, n: int, dt: float) -> FeatureMap:
        """The dissertation's formulation (eq 3.26)."""

        def f(V, past, w):
            return dissertation_features(np.array([V[0]]), past[:n, None], dt)[0]

        return cls._probe(n, f, key=("dissertation", dt))

    @classmethod
    def _probe(cls, n: int, f, n_past: int | None = None, key: tuple = ()) -> FeatureMap:
        # one map per (formulation, n, dt, lam): a loop resets its features every run
        key = (n, n_past, *key)
        hit = _MAPS.get(key)
        if hit is not None:
            return hit
        fm = cls._probe_anew(n, f, n_past)
        for a in (fm.A_v, fm.A_p, fm.A_w):
            a.setflags(write=False)  # shared by every run with these numbers
        if len(_MAPS) >= _MAX_FUNCTIONS:
            _MAPS.pop(next(iter(_MAPS)))
        _MAPS[key] = fm
        return fm

    @classmethod
    def _probe_anew(cls, n: int, f, n_past: int | None = None) -> FeatureMap:
        m = n + 1 if n_past is None else n_past
        eye, zero = np.eye(n + 1), np.zeros(n + 1)
        eye_p, zero_p = np.eye(m), np.zeros(m)
        A_v = np.column_stack([f(eye[i], zero_p, 0.0) for i in range(n + 1)])
        A_p = np.column_stack([f(zero, eye_p[i], 0.0) for i in range(m)])
        A_w = f(zero, zero_p, 1.0)
        return cls(A_v, A_p, A_w)


def realized_weights(n: int, formulation: str) -> tuple[np.ndarray, int]:
    """Weights that turn measured outputs into the features that *did* produce an input.

    For the interval (t_{k-1}, t_k], on which u_k acted, the features are computed from
    a window of output samples ending ``lead`` samples after t_k:

    * ``"dissertation"``: y_{k-n} ... y_k, backward differences at t_k (eq 3.26 with
      v_k = y_k), ``lead = 0``; under the dissertation's discretisation they satisfy
      f(D, u_k) = 0 exactly;
    * ``"robust"``: y_{k-n} ... y_{k+1}, the degree-(n+1) polynomial through them and its
      derivatives 0..n at the middle of the interval, t_{k-1/2}, ``lead = 1``.

    Parameters
    ----------
    n : int
        The plant order.
    formulation : {"dissertation", "robust"}
        Which features the inputs were computed from.

    Returns
    -------
    W : numpy.ndarray of shape (n + 1, window)
        ``D^(i) = sum_s W[i, s] y_{k-n+s} / dt^i`` (multiply by ``dt ** -i``).
    lead : int
    """
    if formulation == "dissertation":
        W = np.zeros((n + 1, n + 1))
        for i in range(n + 1):
            for m in range(i + 1):
                W[i, n - m] = (-1) ** m * math.comb(i, m)
        return W, 0
    m = n + 2
    # sample s is y_{k-n+s}, at (s - n + 1/2) dt from t_{k-1/2}
    tau = np.arange(m, dtype=float) - n + 0.5
    inv = np.linalg.inv(np.vander(tau, m, increasing=True))
    W = np.array([math.factorial(i) * inv[i] for i in range(n + 1)])
    return W, 1


def realized_features(Y: np.ndarray, dt: float, n: int, formulation: str) -> np.ndarray:
    """Features of every sample interval from a measured output sequence (offline path).

    Parameters
    ----------
    Y : numpy.ndarray of shape (N + 1, q)
        Outputs y_0 ... y_N.
    dt : float
    n : int
        Plant order.
    formulation : {"dissertation", "robust"}

    Returns
    -------
    numpy.ndarray of shape (N - lead, q, n + 1)
        Row k - 1 belongs to u_k, k = 1 ... N - lead; samples before y_0 repeat y_0.
    """
    W, lead = realized_weights(n, formulation)
    window = W.shape[1]
    back = window - 1 - lead  # samples before t_k in the window
    padded = np.vstack([np.repeat(Y[:1], back, axis=0), Y])
    N = Y.shape[0] - 1
    scale = dt ** -np.arange(n + 1)
    out = np.empty((N - lead, Y.shape[1], n + 1))
    for k in range(1, N - lead + 1):
        seg = padded[k : k + window]  # y_{k-back} ... y_{k+lead}
        out[k - 1] = (W @ seg).T * scale
    return out


def interval_features(X: np.ndarray, dt: float, q: int, n: int) -> np.ndarray:
    """Features of every hold interval from the plant's *states* (offline identification).

    Under a zero-order hold the input u_k acts on (t_{k-1}, t_k]; the features that
    explain it are the state in the middle of the interval, (x_{k-1} + x_k) / 2, and the
    mean highest derivative over it, (y^(n-1)_k - y^(n-1)_{k-1}) / dt. Sampled outputs
    alone blend neighbouring intervals (a jump of the input smears over the window of
    :func:`realized_features`), so data generated from a model use its states.

    Parameters
    ----------
    X : numpy.ndarray of shape (N + 1, q * n)
        States (y, ..., y^(n-1)) level by level at t_0 ... t_N.
    dt : float
        Sample time.
    q : int
        Number of outputs.
    n : int
        Plant order.

    Returns
    -------
    numpy.ndarray of shape (N, q, n + 1)
    """
    N = X.shape[0] - 1
    levels = X.reshape(N + 1, n, q)
    mid = 0.5 * (levels[:-1] + levels[1:])  # (N, n, q)
    top = (levels[1:, n - 1] - levels[:-1, n - 1]) / dt  # (N, q)
    return np.concatenate([mid, top[:, None, :]], axis=1).transpose(0, 2, 1)
