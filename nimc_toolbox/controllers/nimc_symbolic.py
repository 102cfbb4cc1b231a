"""The NIMC step of :mod:`~nimc_toolbox.controllers.nimc` as one CasADi function.

The same per-sample equations as :meth:`NIMC.step
<nimc_toolbox.controllers.NIMC.step>` (Fig. 3.6, eq 3.15; the classic structure of
Fig. 3.3 as an option), composed from the blocks' own symbolic steps so that each block
stays a named function (``filter_step``, ``features``, ``exact_inverse`` or
``fuzzy_inverse``, the internal model's ``step``) in the graph and in exported C:

    d_{k-1} = y_{k-1} - y_model,{k-1}       e_k = r_k - a d_{k-1}
    (xi_k, V_k) = filter_step(xi_{k-1}, e_k)
    D_k = features(V_k, past_k, w_{k-1})    u_k = limits(C(D_k), u_{k-1})

State vector, in order: the filter state xi, the n + 1 newest feature-source outputs
(newest first, row by row), v_{k-1}, w_{k-1}, u_{k-1}, (classic structure) the
internal model's state, and (adaptive strategy) the law's state of
:class:`~nimc_toolbox.controllers.strategy_symbolic.SymbolicStrategy`, whose
``before`` gives ``a`` and the adapted thetas ahead of e_k and the inverse, as in
:meth:`NIMC.step <nimc_toolbox.controllers.NIMC.step>`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .limits import InputLimits
from .step_function import SignalSlot, StepFunction, flatten_rows, if_fault, split_state
from .strategy_symbolic import RLS_FAULT, SymbolicStrategy

__all__ = ["NIMCBlocks", "nimc_step_function"]


@dataclass(frozen=True)
class NIMCBlocks:
    """The symbolic blocks and constants of one NIMC after ``reset``.

    Attributes
    ----------
    filter_step : casadi.Function
        ``(xi, e) -> (xi_next, V)`` (:meth:`DiscreteFilter.casadi_step
        <nimc_toolbox.filters.DiscreteFilter.casadi_step>`).
    features : casadi.Function
        ``(V, past, w) -> D``.
    inverse : casadi.Function
        ``D -> (u, fault)``.
    limits : InputLimits
    dt, a : float
    q, n : int
    model_step : casadi.Function, optional
        ``(s, u, p) -> s_next`` of the internal model (classic structure).
    model_p : numpy.ndarray, optional
        The internal model's parameter vector.
    inverse_fault : str
        Message of the inverse's fault.
    law : SymbolicStrategy, optional
        The adaptive strategy's blocks; then ``inverse`` is not used (the law's
        inverse takes the adapted parameters).
    """

    filter_step: ca.Function
    features: ca.Function
    inverse: ca.Function
    limits: InputLimits
    dt: float
    a: float
    q: int
    n: int
    model_step: ca.Function | None = None
    model_p: np.ndarray | None = None
    inverse_fault: str = "NotInvertibleError: the inverse has no finite input here"
    law: SymbolicStrategy | None = None


def nimc_step_function(blocks: NIMCBlocks, x0: np.ndarray) -> StepFunction:
    """Compose the NIMC step (see the module docstring).

    Parameters
    ----------
    blocks : NIMCBlocks
    x0 : numpy.ndarray of shape (n_states,)
        The state ``reset`` left, in the module docstring's order.

    Returns
    -------
    StepFunction
    """
    b = blocks
    q, n = b.q, b.n
    nf = b.filter_step.size1_in(0)
    nm = 0 if b.model_step is None else b.model_step.size1_in(0)
    nl = 0 if b.law is None else b.law.n_states
    x = ca.MX.sym("x", nf + (n + 1) * q + 3 * q + nm + nl)
    r = ca.MX.sym("r", q)
    y = ca.MX.sym("y", q)
    xi, past_flat, v_prev, w_prev, u_prev, s_m, s_law = split_state(
        x, [nf, (n + 1) * q, q, q, q, nm, nl]
    )
    s_m = s_m if nm else None
    s_law = s_law if nl else None
    past = ca.reshape(past_flat, q, n + 1).T  # (n + 1, q), newest first
    y_ref = s_m[:q] if s_m is not None else v_prev
    d_prev = y - y_ref
    source = s_m[:q] if s_m is not None else y
    past_new = ca.vertcat(source.T, past[:n, :]) if n > 0 else source.T
    law_signals: dict = {}
    law_fault = None
    a = b.a
    if b.law is not None:
        s_law, a, law_signals, law_fault = b.law.before(s_law, d_prev, y)
    e = r - a * d_prev
    xi_next, V_flat = b.filter_step(xi, e)
    V = ca.reshape(V_flat, n + 1, q).T  # (q, n + 1), channel by channel
    D = b.features(V, past_new, w_prev)
    if b.law is not None:
        u_cmd, fault = b.law.inverse(s_law, D)
    else:
        u_cmd, fault = b.inverse(D)
    if b.limits.active:
        u, limited = b.limits.apply_symbolic(u_cmd, u_prev, b.dt)
    else:
        u, limited = u_cmd, ca.MX.zeros(q)
    w_next = D[:, n]
    v_next = V[:, 0]
    parts = [xi_next, flatten_rows(past_new), v_next, w_next, u]
    slots = [
        SignalSlot("e", (q,)),
        SignalSlot("V", (q, n + 1)),
        SignalSlot("v", (q,)),
        SignalSlot("features", (q, n + 1)),
        SignalSlot("u", (q,)),
        SignalSlot("u_command", (q,)),
        SignalSlot("saturated", (q,), "bool"),
        SignalSlot("a", ()),
    ]
    sig = [e, flatten_rows(V), v_next, flatten_rows(D), u, u_cmd, limited, ca.MX(a)]
    if s_m is not None:
        s_next = b.model_step(s_m, u, ca.DM(b.model_p))
        parts.append(s_next)
        y_model = s_next[:q]
        slots.append(SignalSlot("y_m", (q,)))
        sig.append(y_model)
    else:
        y_model = v_next
    slots.append(SignalSlot("y_model", (q,)))
    sig.append(y_model)
    faults = (b.inverse_fault,)
    if b.law is not None:
        parts.append(b.law.after(s_law, e, u, limited))
        slots += b.law.slots()
        sig += [law_signals[slot.name] for slot in b.law.slots()]
        fault = if_fault([(law_fault, 2), (fault, 1)])
        faults = (b.inverse_fault, RLS_FAULT)
    f = ca.Function(
        "nimc_step",
        [x, r, y],
        [ca.vertcat(*parts), u, ca.vertcat(*sig), fault],
        ["x", "r", "y"],
        ["x_next", "u", "signals", "fault"],
    )
    return StepFunction(f, np.asarray(x0, dtype=float).copy(), tuple(slots), faults)
