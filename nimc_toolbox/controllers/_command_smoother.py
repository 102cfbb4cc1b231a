"""A low-pass on the NIMC's command under a noisy sensor, and why chatter needs one.

Why lowering λ alone does not stop the chatter. White measurement noise reaches the
command through a linear path (estimator, inner-loop gains, feedback filter) of impulse
response h (:func:`~nimc_toolbox.controllers._noise_bandwidth.command_noise_response`).
Its per-sample change Δu is then a stationary Gaussian sequence, and two neighbouring
values of a zero-mean Gaussian pair of correlation ρ have opposite signs with
probability arccos(ρ)/π (Sheppard 1899). So the noise flips the input's rate at

    P_flip = arccos(ρ₁)/π,   ρ₁ = Σ g_k g_{k+1} / Σ g_k²,   g = Δh,

of the samples (:func:`flip_probability`; the chatter metric of
``simulation._metrics`` also asks |Δu| > 1e-3 max|u|, which P_flip ignores, so it is
an upper bound while the noise dominates Δu). P_flip depends on the *shape* of h, not
on its size: the noise rule of ``_noise_bandwidth`` shrinks ||Δh|| but leaves ρ₁ near
-0.4. Measured on Table 4.2 at 1e-3 rad (``noise_sd``, λΔt 0.125): P_flip 0.62, the
run's chatter 0.61.

The remedy is a low-pass that makes successive Δu correlated: :class:`CommandSmoother`,
two first-order sections with the pole e^{-ω_c Δt} (a critically damped second-order
low-pass, unit gain at rest, started at the first command), on the command u before
the input limits, ω_c = ``SMOOTHER_MULTIPLE`` λ. On that h it gives P_flip 0.33 and the
run's chatter 0.24. A first-order section does not suffice (P_flip 0.48 at 4 λ): Δ of a
first-order low-passed white sequence is still nearly white. The smoother is a lag in
the loop: ``NIMC(noise_sd=σ)`` puts it on fixed inverses and on the adaptive NIMC of
order n >= 2 it supervises (``check_smooth(with_law=True)``), at the cutoff of
:func:`smoother_multiple` (at c = 4 the adaptive Table 4.3 run at 1e-3 rad went
6.4e-4 -> 6.6e-2; at the rule's c = 5.02 it is 1.0e-2, the fixed NIMC 6.4e-2;
docs/sensors.md). ``SMOOTHER_MULTIPLE`` (4 λ, the cutoff without an estimator) was
the measured choice before that rule: 2 λ and 3 λ cost more MSE on every case of
``benchmarks/noise_goals.py``.

What is smoothed (``smooth_command``, :data:`SMOOTH_MODES`). ``"command"`` low-passes
the whole command, so the feedforward the inverse computes for y_d lags too: on Table
4.2 with a right model (the plant's own parameters) and a clean sensor that lag alone
took the MSE from 1.2e-7 to 1.1e-6. ``"feedback"`` (the default) splits the command as
a two-degree-of-freedom loop does: u_ff = F⁻¹(V_r), the inverse at the levels of the
reference filter driven by r alone (a copy of the NIMC's filter without the feedback:
no measurement in it), and smooths only what the measurement adds,

    u = u_ff + S(z) (u_cmd - u_ff),

so the noise is smoothed as before while the reference's command passes without lag
(:func:`feedforward_command`; u_ff = 0 where the inverse has no input at V_r). Where
the inverse solves for its root from the previous one (an exact inverse not affine in
u) the mode is ``"command"``, and it is the default under an adaptation law: there the
learnt inverse changes at every RLS step, and an unsmoothed u_ff passes each change
to the input at once (the micro-stage's adaptive run of
``tests/controllers/test_noise_scales.py``: chatter 0.29 -> 0.32). Measured with the
right model (Table 4.2 at the plant's own m and l, ``noise_sd=1e-3``): MSE 1.1e-6 ->
2.0e-7 on a clean sensor and 1.6e-6 -> 6.9e-7 at 1e-3 rad, chatter 0.22 -> 0.23; on
the drifted cases of ``benchmarks/noise_smoother_modes.py`` -26 % to +18 % (docs/
sensors.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import casadi as ca
import numpy as np
from scipy.signal import lfilter

from ..exceptions import InvalidParameterError, NotInvertibleError
from ..filters import DiscreteFilter
from ._noise_bandwidth import command_noise_response

__all__ = [
    "FLIP_TARGET",
    "MULTIPLE_RANGE",
    "MULTIPLE_STEP",
    "SMOOTHER_MULTIPLE",
    "SMOOTHER_ORDER",
    "SMOOTH_MODES",
    "CommandSmoother",
    "check_smooth",
    "feedforward_command",
    "flip_probability",
    "smoothed_response",
    "smoother",
    "smoother_multiple",
]

SMOOTHER_MULTIPLE = 4.0
"""ω_c / λ of the command smoother ``noise_sd`` gives a fixed NIMC."""

SMOOTHER_ORDER = 2
"""Its number of first-order sections."""

FLIP_TARGET = 0.3
"""The largest :func:`flip_probability` :func:`smoother_multiple` accepts."""

MULTIPLE_RANGE = (2.0, 16.0)
"""The smallest and largest ω_c / λ :func:`smoother_multiple` tries."""

MULTIPLE_STEP = 0.9
"""Factor between the multiples it tries (from the largest down)."""

SMOOTH_MODES = ("feedback", "command")
"""What ``smooth_command`` low-passes: the measurement's part of the command, or all of it."""


def flip_probability(response: np.ndarray) -> float:
    """arccos(ρ₁)/π: how often white noise through ``response`` flips the rate's sign.

    Parameters
    ----------
    response : numpy.ndarray of shape (K,)
        Impulse response h of the command to the measurement (0 before and after).

    Returns
    -------
    float
        The probability that Δu_k Δu_{k-1} < 0 for u = h * n, n white Gaussian
        (module docstring); NaN for a zero response.
    """
    h = np.asarray(response, dtype=float).reshape(-1)
    g = np.diff(h, prepend=0.0, append=0.0)  # h is 0 before and after it
    energy = float(g @ g)
    if energy == 0.0:
        return math.nan
    rho = float(g[1:] @ g[:-1]) / energy
    return math.acos(min(1.0, max(-1.0, rho))) / math.pi


class CommandSmoother:
    """``order`` first-order sections x ← a x + (1 - a) u, a = exp(-ω_c Δt).

    Parameters
    ----------
    cutoff_dt : float
        ω_c Δt, > 0.
    order : int, default ``SMOOTHER_ORDER``
    feedforward : bool, default False
        Smooth only u - u_ff (``smooth_command="feedback"``, module docstring): the
        NIMC then gives :meth:`step` its feedforward.

    Notes
    -----
    The sections start at the first command (no transient from zero), so a constant
    command passes unchanged.
    """

    def __init__(
        self, cutoff_dt: float, order: int = SMOOTHER_ORDER, feedforward: bool = False
    ) -> None:
        if not (math.isfinite(cutoff_dt) and cutoff_dt > 0.0):
            raise InvalidParameterError(f"cutoff_dt must be finite and > 0, got {cutoff_dt!r}")
        if not (isinstance(order, int) and order >= 1):
            raise InvalidParameterError(f"order must be an int >= 1, got {order!r}")
        self.cutoff_dt = float(cutoff_dt)
        self.order = order
        self.pole = math.exp(-self.cutoff_dt)
        self.feedforward = bool(feedforward)
        self._x: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the state: the next command starts the sections."""
        self._x = None

    def step(self, u: np.ndarray, u_ff: np.ndarray | None = None) -> np.ndarray:
        """The smoothed command for the command ``u`` (shape (q,)); ``u`` is not mutated.

        With a feedforward ``u_ff`` (q,): u_ff + the smoothed u - u_ff.
        """
        u = np.asarray(u, dtype=float)
        if u_ff is not None:
            return u_ff + self.step(u - u_ff)
        if self._x is None:
            self._x = np.tile(u, (self.order, 1))
        a, x, inp = self.pole, self._x, u
        for i in range(self.order):
            x[i] = a * x[i] + (1.0 - a) * inp
            inp = x[i]
        return x[-1].copy()

    def state(self, q: int) -> np.ndarray:
        """The sections and a started flag, flat: shape (order q + 1,) (the compiled step's)."""
        if self._x is None:
            return np.zeros(self.order * q + 1)
        return np.concatenate([self._x.ravel(), [1.0]])


def smooth_symbolic(s: ca.MX, u: ca.MX, pole: float, order: int) -> tuple[ca.MX, ca.MX]:
    """:meth:`CommandSmoother.step` on the state :meth:`CommandSmoother.state` lays out.

    Parameters
    ----------
    s : casadi.MX of shape (order q + 1, 1)
        The sections, section by section, and the started flag.
    u : casadi.MX of shape (q, 1)
        The command.
    pole, order : float, int
        The smoother's ``pole`` (exp(-ω_c Δt)) and ``order``.

    Returns
    -------
    (s_next, u_smoothed) : casadi.MX
        The same operations as the Python step (bit for bit).
    """
    q = u.size1()
    started = s[order * q] > 0
    inp, sections = u, []
    for i in range(order):
        x = ca.if_else(started, s[i * q : (i + 1) * q], u)  # from the first command
        inp = pole * x + (1.0 - pole) * inp
        sections.append(inp)
    return ca.vertcat(*sections, ca.MX(1.0)), inp


def check_smooth(
    smooth_command: bool | str | None,
    noise_sd: np.ndarray | None,
    law: object,
    robust: bool,
    with_law: bool = False,
) -> str | None:
    """``NIMC(smooth_command=)``, checked: the mode of :data:`SMOOTH_MODES`, or None (off).

    The default (None) is on under a positive ``noise_sd`` in the robust formulation
    without an adaptation law, or with one when ``with_law`` (module docstring); on
    (None or True) means ``"feedback"`` for a fixed inverse and ``"command"`` under a
    law, whose learnt inverse would move the unsmoothed feedforward at every RLS step.

    Raises
    ------
    InvalidParameterError
        Not a bool, a mode or None, or on outside the robust formulation (it needs λ).
    """
    if smooth_command is None:
        noisy = noise_sd is not None and bool(np.any(np.asarray(noise_sd) > 0))
        on = noisy and (law is None or with_law) and robust
        return None if not on else "feedback" if law is None else "command"
    if not (isinstance(smooth_command, bool) or smooth_command in SMOOTH_MODES):
        raise InvalidParameterError(
            f"smooth_command must be True, False, None or one of {SMOOTH_MODES}, got "
            f"{smooth_command!r}"
        )
    if smooth_command is False:
        return None
    if not robust:
        raise InvalidParameterError(
            f"smooth_command={smooth_command!r} needs formulation='robust' (its cutoff is "
            "4 λ), got the dissertation's formulation"
        )
    if smooth_command is True:
        return "feedback" if law is None else "command"
    return str(smooth_command)


def smoothed_response(response: np.ndarray, cutoff_dt: float, order: int = SMOOTHER_ORDER):
    """``response`` through :class:`CommandSmoother` (from rest), its tail included.

    Parameters
    ----------
    response : numpy.ndarray of shape (K,)
    cutoff_dt : float
        ω_c Δt.
    order : int, default ``SMOOTHER_ORDER``

    Returns
    -------
    numpy.ndarray of shape (K + T,)
        T samples more, until the sections' pole has decayed to 1e-16 (times the order).
    """
    a = math.exp(-cutoff_dt)
    tail = math.ceil(order * 37.0 / cutoff_dt)
    g = np.concatenate([np.asarray(response, dtype=float).reshape(-1), np.zeros(tail)])
    for _ in range(order):
        g = lfilter([1.0 - a], [1.0, -a], g)
    return g


def smoother_multiple(response: np.ndarray, inner_bandwidth: float) -> float:
    """ω_c / λ: the largest multiple whose smoothed noise flips at most ``FLIP_TARGET``.

    Parameters
    ----------
    response : numpy.ndarray of shape (K,)
        The command's response to the measurement
        (:func:`~nimc_toolbox.controllers._noise_bandwidth.command_noise_response`).
    inner_bandwidth : float
        λΔt.

    Returns
    -------
    float
        The largest c = 16 · 0.9^j >= 2 with :func:`flip_probability` of the response
        through the smoother at ω_c = c λ at most ``FLIP_TARGET``; if none is, the c of
        the smallest flip probability.
    """
    low, c = MULTIPLE_RANGE
    tried = []
    while c >= low:
        p = flip_probability(smoothed_response(response, c * inner_bandwidth))
        if p <= FLIP_TARGET:
            return c
        tried.append((p, c))
        c *= MULTIPLE_STEP
    return min(tried)[1]


def smoother(
    mode: str | None, inner_bandwidth: float | None, path: tuple = ()
) -> CommandSmoother | None:
    """The run's smoother, or None when off (``mode`` from :func:`check_smooth`).

    ω_c Δt = c λΔt, c the smallest over the outputs of :func:`smoother_multiple` on the
    command's noise response through ``path`` = (n, Δt, estimator, filter, a, feedback)
    (:func:`~nimc_toolbox.controllers._noise_bandwidth.command_noise_response`), or
    ``SMOOTHER_MULTIPLE`` without an estimator.
    """
    if not mode or inner_bandwidth is None:
        return None
    c = SMOOTHER_MULTIPLE
    if path and path[2] is not None:
        n, dt, estimator, filt, a, feedback = path
        h = command_noise_response(n, dt, inner_bandwidth / dt, estimator, filt, a, feedback)
        c = min(smoother_multiple(h[:, j], inner_bandwidth) for j in range(h.shape[1]))
    return CommandSmoother(c * inner_bandwidth, feedforward=mode == "feedback")


def feedforward_command(
    inverse: Callable[[np.ndarray], np.ndarray], reference_filter: DiscreteFilter, r: np.ndarray
) -> np.ndarray:
    """u_ff = F⁻¹(V_r): the inverse at the reference filter's levels after one step with r.

    Parameters
    ----------
    inverse : callable
        D (q, n + 1) -> u (q,), the NIMC's active inverse.
    reference_filter : DiscreteFilter
        The copy of the NIMC's filter that only r drives; stepped here.
    r : numpy.ndarray of shape (q,)
        The reference r_k.

    Returns
    -------
    numpy.ndarray of shape (q,)
        u_ff, or zeros where the inverse has no finite input at V_r.
    """
    V_r = reference_filter.step_unchecked(r)
    try:
        u_ff = np.asarray(inverse(V_r), dtype=float).reshape(r.shape)
    except NotInvertibleError:
        return np.zeros(r.shape)
    return u_ff if np.all(np.isfinite(u_ff)) else np.zeros(r.shape)
