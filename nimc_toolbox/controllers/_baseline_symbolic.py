"""The PID and PID-FLC steps of :mod:`.pid` and :mod:`.pidflc` as CasADi functions.

The same per-sample equations as :meth:`PID.step <nimc_toolbox.controllers.PID.step>`
and :meth:`PIDFLC.step <nimc_toolbox.controllers.PIDFLC.step>`, composed from named
blocks that stay functions of their own in the graph and in exported C:
``filter_step`` (the reference filter) and, for the PID-FLC, ``mamdani`` (the rule
base, called once per channel). With v_k the filter's output and e_k = v_k - y_{k-1}:

* PID: D_k = alpha D_{k-1} - Kd (1 - alpha) (y_{k-1} - y_{k-2}) / dt,
  I' = I_{k-1} + Ki dt e_k, u_raw = Kp e_k + I' + D_k, u_k = limits(u_raw, u_{k-1});
  I_k = I_{k-1} where a limit acted and e pushes further (anti-windup), else I'.
* PID-FLC: o_k = FLC(Ke e_k, Kd rate_k) per channel, u_raw = Ku o_k + A' with
  A' = A_{k-1} + Ki dt o_k (PD-type: no A, PI-type: no Ku o_k), the same limits and
  conditional accumulation.

State vectors, in order: PID (xi, I, D, y_{k-2}, u_{k-1}); PID-FLC (xi, y_{k-2},
e_{k-1}, started, A, u_{k-1}, Ke, Kd, Ku, Ki), ``started`` being 0 before the first
step (the error rate is then 0), the gains carried unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ._limits import InputLimits
from ._step_function import SignalSlot, StepFunction, split_state

__all__ = [
    "PIDFLCBlocks",
    "baseline_signals",
    "pid_step_function",
    "pidflc_step_function",
]


def baseline_signals(q: int) -> tuple[SignalSlot, ...]:
    """The recorded signals of both baselines: ``v``, ``e``, ``u_unsat``, ``saturated``.

    Parameters
    ----------
    q : int
        Number of channels.

    Returns
    -------
    tuple of SignalSlot
    """
    return (
        SignalSlot("v", (q,)),
        SignalSlot("e", (q,)),
        SignalSlot("u_unsat", (q,)),
        SignalSlot("saturated", (q,), "bool"),
    )


def _filter_output(filter_step: ca.Function, xi: ca.MX, r: ca.MX, q: int) -> tuple:
    """(xi_next, v): the filter's step and its output v = V[:, 0]."""
    xi_next, V = filter_step(xi, r)
    m = filter_step.size1_out(1) // q  # n + 1 outputs per channel
    return xi_next, ca.vertcat(*[V[j * m] for j in range(q)])


def _limited(limits: InputLimits, u_raw: ca.MX, u_prev: ca.MX, dt: float, q: int) -> tuple:
    if limits.active:
        return limits.apply_symbolic(u_raw, u_prev, dt)
    return u_raw, ca.MX.zeros(q)


def _function(name: str, x, r, y, x_next, u, signals, fault) -> ca.Function:
    return ca.Function(
        name,
        [x, r, y],
        [x_next, u, ca.vertcat(*signals), fault],
        ["x", "r", "y"],
        ["x_next", "u", "signals", "fault"],
    )


def pid_step_function(
    filter_step: ca.Function,
    gains: tuple[np.ndarray, np.ndarray, np.ndarray],
    alpha: float,
    dt: float,
    limits: InputLimits,
    anti_windup: bool,
    x0: np.ndarray,
) -> StepFunction:
    """Compose the PID step (see the module docstring).

    Parameters
    ----------
    filter_step : casadi.Function
        ``(xi, r) -> (xi_next, V)`` of the reference filter.
    gains : (numpy.ndarray, numpy.ndarray, numpy.ndarray)
        Kp, Ki, Kd, each of shape (q,).
    alpha : float
        The derivative filter's Tf / (Tf + dt).
    dt : float
        Sampling period (s).
    limits : InputLimits
        Magnitude and rate limits of the input.
    anti_windup : bool
        Conditional integration while a limit acts.
    x0 : numpy.ndarray of shape (n_states,)
        The state ``reset`` left, in the module docstring's order.

    Returns
    -------
    StepFunction
    """
    kp, ki, kd = (np.asarray(g, dtype=float) for g in gains)
    q = kp.size
    nf = filter_step.size1_in(0)
    x = ca.MX.sym("x", nf + 4 * q)
    r, y = ca.MX.sym("r", q), ca.MX.sym("y", q)
    xi, i_prev, d_prev, y_prev, u_prev = split_state(x, [nf, q, q, q, q])
    xi_next, v = _filter_output(filter_step, xi, r, q)
    e = v - y
    # the operations of PID.step in its order (kd (1 - a) and ki dt are numpy products)
    d = alpha * d_prev - ca.DM(kd * (1 - alpha)) * (y - y_prev) / dt
    i_new = i_prev + ca.DM(ki * dt) * e
    u_raw = ca.DM(kp) * e + i_new + d
    u, limited = _limited(limits, u_raw, u_prev, dt, q)
    i_next = []
    for j in range(q):
        pushing = ca.logic_and(limited[j], ca.sign(e[j] * float(ki[j])) == ca.sign(u_raw[j] - u[j]))
        i_next.append(ca.if_else(pushing, i_prev[j], i_new[j]) if anti_windup else i_new[j])
    x_next = ca.vertcat(xi_next, *i_next, d, y, u)
    f = _function("pid_step", x, r, y, x_next, u, [v, e, u_raw, limited], ca.MX(0))
    names = _channel_names(nf, q, ["i", "d", "y_prev"], ["u_prev"])
    return StepFunction(
        f, np.asarray(x0, dtype=float).copy(), baseline_signals(q), state_names=names
    )


def _channel_names(
    nf: int, q: int, per_output: list[str], per_input: list[str], middle: tuple[str, ...] = ()
) -> tuple[str, ...]:
    """The filter's entries, then one name per channel for each state block."""
    names = [f"filter[{i}]" for i in range(nf)]
    names += [f"{b}.{{y[{j}]}}" for b in per_output for j in range(q)]
    names += list(middle)
    return tuple(names + [f"{b}.{{u[{j}]}}" for b in per_input for j in range(q)])


@dataclass(frozen=True)
class PIDFLCBlocks:
    """The blocks and constants of one PID-FLC after ``reset``.

    Attributes
    ----------
    filter_step : casadi.Function
        ``(xi, r) -> (xi_next, V)`` of the reference filter.
    inference : casadi.Function
        ``mamdani(x) -> (o, fault)`` of the two-input rule base
        (:meth:`~nimc_toolbox.fuzzy.MamdaniSystem.casadi_function`).
    ke, kd, ku, ki : numpy.ndarray of shape (q,)
        Scaling factors.
    kind : {"pd", "pi", "pid"}
    derivative_on : {"error", "measurement"}
    dt : float
    limits : InputLimits
    fault : str
        Message of the rule base's fault (no rule fires).
    """

    filter_step: ca.Function
    inference: ca.Function
    ke: np.ndarray
    kd: np.ndarray
    ku: np.ndarray
    ki: np.ndarray
    kind: str
    derivative_on: str
    dt: float
    limits: InputLimits
    fault: str = "NumericalError: no rule fires (compiled step)"


def pidflc_step_function(blocks: PIDFLCBlocks, x0: np.ndarray) -> StepFunction:
    """Compose the PID-FLC step (see the module docstring).

    The scaling factors ride in the state (after u_{k-1}: Ke, Kd, Ku, Ki, q each,
    carried unchanged), so PID-FLCs that differ only in their gains share one CasADi
    function, built once (:data:`_PIDFLC_STEPS`): a tuner's candidates then cost a run,
    not a build.

    Parameters
    ----------
    blocks : PIDFLCBlocks
    x0 : numpy.ndarray of shape (n_states,)
        The state ``reset`` left, in the module docstring's order (without the gains).

    Returns
    -------
    StepFunction
        State (xi, y_{k-2}, e_{k-1}, started, A, u_{k-1}, Ke, Kd, Ku, Ki).
    """
    b = blocks
    q = b.ke.size
    key = (
        q,
        b.dt,
        b.kind,
        b.derivative_on,
        id(b.filter_step),
        id(b.inference),
        tuple(np.concatenate([b.limits.low, b.limits.high, b.limits.rate]).tolist()),
        b.fault,
    )
    hit = _PIDFLC_STEPS.get(key)
    if hit is None or hit[0] is not b.filter_step or hit[1] is not b.inference:
        if len(_PIDFLC_STEPS) >= 32:
            _PIDFLC_STEPS.pop(next(iter(_PIDFLC_STEPS)))
        # the blocks are kept with the entry, so their ids stay theirs
        hit = _PIDFLC_STEPS[key] = (b.filter_step, b.inference, _pidflc_function(b))
    gains = np.concatenate([b.ke, b.kd, b.ku, b.ki]).astype(float)
    start = np.concatenate([np.asarray(x0, dtype=float), gains])
    nf = b.filter_step.size1_in(0)
    head = _channel_names(nf, q, ["y_prev", "e_prev"], [])
    tail = _channel_names(0, q, ["acc"], ["u_prev", "Ke", "Kd", "Ku", "Ki"])
    return StepFunction(
        hit[2], start, baseline_signals(q), (b.fault,), state_names=(*head, "started", *tail)
    )


_PIDFLC_STEPS: dict[tuple, tuple] = {}
"""PID-FLC step functions by structure (q, dt, kind, derivative_on, filter, rule base,
limits)."""


def _pidflc_function(b: PIDFLCBlocks) -> ca.Function:
    """The PID-FLC step's CasADi function, the gains read from the state."""
    q, dt = b.ke.size, b.dt
    nf = b.filter_step.size1_in(0)
    x = ca.MX.sym("x", nf + 8 * q + 1)
    r, y = ca.MX.sym("r", q), ca.MX.sym("y", q)
    xi, y_prev, e_prev, started, acc, u_prev, ke, kd, ku, ki = split_state(
        x, [nf, q, q, 1, q, q, q, q, q, q]
    )
    xi_next, v = _filter_output(b.filter_step, xi, r, q)
    e = v - y
    if b.derivative_on == "measurement":
        rate = -(y - y_prev) / dt
    else:
        rate = (e - ca.if_else(started, e_prev, e)) / dt
    outs, faults = [], []
    for j in range(q):
        o, fault_j = b.inference(ca.vertcat(ke[j] * e[j], kd[j] * rate[j]))
        outs.append(o)
        faults.append(fault_j)
    out = ca.vertcat(*outs)
    pd = ku * out if b.kind in ("pd", "pid") else ca.MX.zeros(q)
    acc_new = acc + (ki * dt) * out if b.kind in ("pi", "pid") else acc
    u_raw = pd + acc_new
    u, limited = _limited(b.limits, u_raw, u_prev, dt, q)
    acc_next = []
    for j in range(q):
        pushing = ca.logic_and(limited[j], ca.sign(acc_new[j] - acc[j]) == ca.sign(u_raw[j] - u[j]))
        acc_next.append(ca.if_else(pushing, acc[j], acc_new[j]))
    fault = faults[0]
    for f_j in faults[1:]:
        fault = ca.fmax(fault, f_j)
    x_next = ca.vertcat(xi_next, y, e, ca.MX(1.0), *acc_next, u, ke, kd, ku, ki)
    return _function("pidflc_step", x, r, y, x_next, u, [v, e, u_raw, limited], fault)
