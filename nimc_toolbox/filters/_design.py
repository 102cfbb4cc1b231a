"""Reference filters F(s) from a settling-time and damping spec (§3.7, eq 3.28-3.30, 4.2-4.3).

In the NIMC structure the plant output follows the filter output (eq 3.27), so the
filter *is* the performance spec. :func:`design_filter` returns a unit-DC-gain
``control.TransferFunction`` ``b0 / (s^n + ... + b0)``:

* ``rule="dissertation"``: the dissertation's envelope rule ``wn = 4 / (zeta ts)``
  (§4.1). It reproduces the dissertation's
  filters (8.778/(s² + 5.33 s + 8.778) for ts = 1.5 s, zeta = 0.9) but the 2 % settling
  time it gives is not ts: for zeta = 0.9 it settles 5.6 % late (1.584 s for 1.5 s),
  for zeta = 0.5 about 2 % late, for zeta = 0.7 about 25 % early.
* ``rule="exact"`` (default): the same shape, time-scaled so the *measured* 2 % settling
  time of the step response equals ts. The prototype (wn = 1) is simulated once with
  python-control on a fine grid and the last exit from the 2 % band is located by
  linear interpolation; scaling s by a factor scales time by its inverse, so
  ``wn = T_s(prototype) / ts`` exactly.

Orders above two (§3.7: the filter's order should equal the plant's) add ``order - 2``
real poles at ``EXTRA_POLE_RATIO`` (5) times the dominant poles' decay rate; with the
exact rule the whole filter is then rescaled so the spec still holds. Order one is
``1 / (tau s + 1)`` (no damping to specify).

Specs whose coefficients would leave ``[COEFFICIENT_LIMIT**-1, COEFFICIENT_LIMIT]``
(1e-150 ... 1e150, so that they and their squares are normal float64 numbers) are
refused with the ts (or zeta) range that is representable; python-control's
simulations already warn about conditioning far inside it (beyond ts ~ 1e-6 ... 1e6 s).
"""

from __future__ import annotations

import math
from enum import Enum
from typing import Any

import control
import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from .._validation import check_choice, check_int, check_real
from ..exceptions import InvalidParameterError, NumericalError

__all__ = [
    "COEFFICIENT_LIMIT",
    "EXTRA_POLE_RATIO",
    "SETTLING_BAND",
    "DesignRule",
    "design_filter",
    "overshoot_from_zeta",
    "settling_time",
    "zeta_from_overshoot",
]

SETTLING_BAND = 0.02
"""Settling band of the spec: the 2 % criterion of §4.1."""

EXTRA_POLE_RATIO = 5.0
"""Extra real poles of filters of order > 2 sit this many times faster than the dominant pair."""

COEFFICIENT_LIMIT = 1e150
"""Filter coefficients must lie in [1 / COEFFICIENT_LIMIT, COEFFICIENT_LIMIT] in magnitude."""


class DesignRule(str, Enum):
    """How ``design_filter`` turns ts into a natural frequency."""

    EXACT = "exact"
    """wn such that the simulated 2 % settling time equals ts."""
    DISSERTATION = "dissertation"
    """wn = 4 / (zeta ts): the dissertation's envelope estimate (§4.1)."""


def _design_rule(rule: Any) -> DesignRule:
    """``check_choice`` for DesignRule."""
    return check_choice(DesignRule, rule, "rule")


def zeta_from_overshoot(overshoot: float) -> float:
    """Damping ratio of a second-order system with the given percent overshoot.

    Parameters
    ----------
    overshoot : float
        Maximum overshoot in percent, in [0, 100). Zero gives critical damping (1.0).

    Returns
    -------
    float
        ``-ln(M) / sqrt(pi^2 + ln(M)^2)`` with ``M = overshoot / 100``.
    """
    os_ = check_real(overshoot, "overshoot", ge=0.0, lt=100.0)
    if os_ == 0.0:
        return 1.0
    lm = math.log(os_ / 100.0)
    return -lm / math.sqrt(math.pi**2 + lm * lm)


def overshoot_from_zeta(zeta: float) -> float:
    """Percent overshoot of a standard second-order system (0 for zeta >= 1).

    Parameters
    ----------
    zeta : float
        Damping ratio, >= 0 (100 % at 0).

    Returns
    -------
    float
        ``100 exp(-pi zeta / sqrt(1 - zeta^2))`` for zeta < 1, else 0.
    """
    zeta = check_real(zeta, "zeta", ge=0.0)
    if zeta >= 1.0:
        return 0.0
    return 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta))


def settling_time(sys: control.TransferFunction, band: float = SETTLING_BAND) -> float:
    """Time of the step response's last exit from the ``band`` around its final value.

    The response is simulated by python-control on a uniform grid long enough to
    contain the exit (60 time constants of the slowest pole); the last sample outside
    the band brackets the exit, which is then located to machine precision on the exact
    step response ``y(t) = C Gamma(t) B + D`` (a matrix exponential, scipy's ``expm``).

    Parameters
    ----------
    sys : control.TransferFunction
        A stable SISO system with non-zero DC gain.
    band : float, default 0.02
        Relative half-width of the band.

    Returns
    -------
    float

    Raises
    ------
    InvalidParameterError
        If ``sys`` is not a stable continuous-time SISO system with non-zero DC gain, or
        ``band`` is not in (0, 1).
    NumericalError
        If the simulated response is still outside the band at the end of the grid.
    """
    band = check_real(band, "band", gt=0.0, lt=1.0)
    if not isinstance(sys, control.TransferFunction | control.StateSpace):
        raise InvalidParameterError(
            f"sys must be a control.TransferFunction or StateSpace, got {type(sys).__name__}"
        )
    if sys.ninputs != 1 or sys.noutputs != 1 or not sys.isctime(strict=True):
        raise InvalidParameterError("sys must be a continuous-time SISO system")
    key = _settling_key(sys, band)
    if key is not None and key in _SETTLING:
        return _SETTLING[key]
    value = _settling_time(sys, band)
    if key is not None:
        if len(_SETTLING) >= 256:
            _SETTLING.pop(next(iter(_SETTLING)))
        _SETTLING[key] = value
    return value


_SETTLING: dict[tuple, float] = {}
"""Settling times already measured, by (numerator, denominator, band): a filter's is
asked for by its design, the identification, the tuners and the reports (0.2-0.7 s
each: a 20,001-point step response)."""


def _settling_key(sys: control.TransferFunction | control.StateSpace, band: float) -> tuple | None:
    """The cache key of a transfer function (None for a state-space system: not cached)."""
    if not isinstance(sys, control.TransferFunction):
        return None
    num = np.asarray(sys.num[0][0], dtype=float)
    den = np.asarray(sys.den[0][0], dtype=float)
    return (num.tobytes(), num.size, den.tobytes(), den.size, float(band))


RESCALE_OUTSIDE = (2.0**-10, 2.0**10)
"""Slowest-pole rates (rad per time unit) outside which :func:`_settling_time` measures
the time-scaled system (the same filter written in another time unit)."""


def _time_scaled(sys: control.TransferFunction, alpha: float) -> control.TransferFunction:
    """``G(s / alpha)``, whose step response is ``y(alpha t)``: poles times ``alpha``.

    Numerator and denominator are multiplied by ``alpha^n`` (n the denominator's degree),
    so the coefficient of ``s^i`` is scaled by ``alpha^(n - i)``; a power of two makes
    that exact.
    """
    num = np.asarray(sys.num[0][0], dtype=float)
    den = np.asarray(sys.den[0][0], dtype=float)
    n = den.size - 1

    def scaled(c: np.ndarray) -> np.ndarray:  # c[0] multiplies s^(size - 1)
        powers = np.arange(c.size)[::-1]
        return c * alpha ** (n - powers).astype(float)

    return control.tf(scaled(num), scaled(den))


def _settling_time(sys: control.TransferFunction | control.StateSpace, band: float) -> float:
    """:func:`settling_time` measured (arguments checked).

    A transfer function whose slowest pole lies outside :data:`RESCALE_OUTSIDE` (a
    filter in hours written in seconds: poles near 1e-6) is measured as ``G(s / alpha)``
    with ``alpha`` the power of two nearest ``1 / slowest``, and the time scaled back:
    its coefficients span ``wn^order`` (1e-24 at order 4), and the simulated response
    of the unscaled one missed its band exit (user trial: ts = 7.2e6 s at order 4
    failed where 2 h and 7200 s worked).
    """
    poles = control.poles(sys)
    if np.any(poles.real >= 0):
        raise InvalidParameterError(f"settling time needs a stable system; poles {poles}")
    slowest = float(np.min(-poles.real))
    low, high = RESCALE_OUTSIDE
    if isinstance(sys, control.TransferFunction) and not low <= slowest <= high:
        alpha = 2.0 ** round(-math.log2(slowest))
        return alpha * _settling_time(_time_scaled(sys, alpha), band)
    final = float(np.real(control.dcgain(sys)))
    if not (final != 0.0 and math.isfinite(final)):
        raise InvalidParameterError(
            f"settling time needs a system with non-zero DC gain, got {final!r}"
        )
    t = np.linspace(0.0, 60.0 / slowest, 20_001)
    resp = control.step_response(sys, T=t)
    err = np.abs(np.asarray(resp.outputs).ravel() - final) - band * abs(final)
    outside = np.flatnonzero(err > 0)
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])
    if k + 1 >= t.size:
        raise NumericalError(
            f"the step response does not settle within the simulated {t[-1]:.4g} s (60 time "
            "constants of the slowest pole): the system is too badly conditioned to measure"
        )
    ss = control.ss(sys)
    n = ss.nstates
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n:] = ss.A, ss.B

    def excess(tau: float) -> float:
        gamma = expm(aug * tau)[:n, n:]  # state after a unit step held for tau
        y = float((ss.C @ gamma + ss.D)[0, 0])
        return abs(y - final) - band * abs(final)

    lo, hi = excess(t[k]), excess(t[k + 1])
    if not (lo >= 0.0 >= hi) or not (math.isfinite(lo) and math.isfinite(hi)):
        fastest = float(np.max(np.abs(poles)))
        raise NumericalError(
            "the settling time cannot be resolved: the step response leaves the 2 % band "
            f"between samples of a {t.size}-point grid (poles {fastest / slowest:.3g} times "
            "apart); use a damping nearer 1 or a lower order"
        )
    return float(brentq(excess, t[k], t[k + 1], xtol=1e-14, rtol=4 * np.finfo(float).eps))


def _prototype_den(order: int, zeta: float | None) -> np.ndarray:
    """Denominator of the wn = 1 prototype of the given order (monic, in s)."""
    if order == 1:
        return np.array([1.0, 1.0])
    assert zeta is not None
    den = np.array([1.0, 2.0 * zeta, 1.0])
    if order > 2:
        # decay rate of the slowest dominant pole: zeta (underdamped) or
        # zeta - sqrt(zeta^2 - 1), written 1 / (zeta + sqrt(zeta^2 - 1)) (no cancellation,
        # and zeta * sqrt(1 - zeta^-2) does not overflow)
        decay = zeta if zeta < 1.0 else 1.0 / (zeta + zeta * math.sqrt(1.0 - 1.0 / (zeta * zeta)))
        p = EXTRA_POLE_RATIO * decay
        for _ in range(order - 2):
            den = np.polymul(den, [1.0, p])
    return den


def _scaled(den: np.ndarray, wn: float) -> control.TransferFunction:
    """Prototype den(s / wn), made monic, with unit DC gain."""
    n = den.size - 1
    coeffs = den * wn ** np.arange(0, n + 1)  # s^(n-i) coefficient times wn^i
    return control.tf([coeffs[-1]], coeffs)


def _wn_range(den: np.ndarray) -> tuple[float, float]:
    """The wn for which every coefficient ``den[i] wn^i`` of den(s / wn) stays in range.

    ``den[i] wn^i`` in [1 / L, L] for every i >= 1 with L = COEFFICIENT_LIMIT, in logs.
    """
    i = np.arange(1, den.size)
    log_d = np.log10(den[1:])
    log_l = math.log10(COEFFICIENT_LIMIT)
    lo = float(np.max((-log_l - log_d) / i))
    hi = float(np.min((log_l - log_d) / i))
    return 10.0**lo, 10.0**hi


def _check_prototype(den: np.ndarray, zeta: float | None) -> None:
    ok = np.abs(den[1:]) >= 1.0 / COEFFICIENT_LIMIT
    ok &= np.abs(den[1:]) <= COEFFICIENT_LIMIT
    if not (np.isfinite(den).all() and ok.all()):
        raise InvalidParameterError(
            f"zeta = {zeta!r} gives the filter coefficients beyond [{1 / COEFFICIENT_LIMIT:g}, "
            f"{COEFFICIENT_LIMIT:g}] at any ts (the prototype is {den.tolist()}); use a damping "
            "ratio nearer to 1"
        )


def design_filter(
    ts: float,
    zeta: float | None = None,
    *,
    overshoot: float | None = None,
    order: int = 2,
    rule: DesignRule | str = "exact",
) -> control.TransferFunction:
    """Design the reference filter F(s) of eq 3.28 from a settling-time spec.

    Parameters
    ----------
    ts : float
        2 % settling time in seconds, > 0.
    zeta : float, optional
        Damping ratio, > 0 (exactly one of ``zeta`` and ``overshoot`` for order >= 2).
    overshoot : float, optional
        Maximum overshoot in percent, in [0, 100); converted with
        :func:`zeta_from_overshoot`.
    order : int, default 2
        Filter order n >= 1 (§3.7: equal to the plant's order).
    rule : {"exact", "dissertation"}, default "exact"
        See the module docstring. ``"dissertation"`` uses wn = 4/(zeta ts) (pole 4/ts for
        order 1) and does not rescale for extra poles.

    Returns
    -------
    control.TransferFunction
        ``b0 / (s^n + a_{n-1} s^{n-1} + ... + b0)``, DC gain 1.

    Raises
    ------
    InvalidParameterError, NonFiniteError
        Naming the argument: a non-number, bool, NaN, infinity or out-of-range value, or
        a ts (or zeta) whose coefficients would over- or underflow, with the ts range
        that is representable for this order and damping.

    Examples
    --------
    >>> F = design_filter(1.5, 0.9, rule="dissertation")   # eq 4.3
    >>> [round(float(c), 3) for c in F.den[0][0]]
    [1.0, 5.333, 8.779]
    """
    ts = check_real(ts, "ts", gt=0.0)
    order = check_int(order, "order", minimum=1)
    rule = _design_rule(rule)
    if order == 1:
        if zeta is not None or overshoot is not None:
            raise InvalidParameterError(
                "an order-1 filter has no damping: leave zeta and overshoot unset"
            )
        z = None
    else:
        if (zeta is None) == (overshoot is None):
            raise InvalidParameterError(
                "give exactly one of zeta (damping ratio > 0) and overshoot (percent in "
                f"[0, 100)); got zeta={zeta!r}, overshoot={overshoot!r}"
            )
        z = (
            check_real(zeta, "zeta", gt=0.0) if zeta is not None else zeta_from_overshoot(overshoot)  # type: ignore[arg-type]
        )
    den = _prototype_den(order, z)
    _check_prototype(den, z)
    if rule is DesignRule.DISSERTATION:
        k = 4.0 if order == 1 else 4.0 / z  # type: ignore[operator]
    else:
        k = settling_time(_scaled(den, 1.0))
    wn_lo, wn_hi = _wn_range(den)
    spec = f"order {order}" + (f" and zeta = {z:.6g}" if z is not None else "")
    if not k / ts <= wn_hi:  # wn = k / ts
        raise InvalidParameterError(
            f"ts = {ts!r} s is too short: the filter's coefficients would overflow (exceed "
            f"{COEFFICIENT_LIMIT:g}); for {spec} with rule {rule.value!r} ts >= "
            f"{k / wn_hi:.6g} s"
        )
    if not k / ts >= wn_lo:
        raise InvalidParameterError(
            f"ts = {ts!r} s is too long: the filter's coefficients would underflow (fall "
            f"below {1 / COEFFICIENT_LIMIT:g}); for {spec} with rule {rule.value!r} ts <= "
            f"{k / wn_lo:.6g} s"
        )
    return _scaled(den, k / ts)
