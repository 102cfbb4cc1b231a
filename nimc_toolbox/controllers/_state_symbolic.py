"""The NIMC step with an exact inverse on the internal model's state, as one CasADi function.

The equations of :meth:`NIMC.step <nimc_toolbox.controllers.NIMC.step>` for an
inverse evaluated on a state (:mod:`._state_inverse`), composed for the compiled loop,
the C export and ``to_iosys``:

    d_{k-1} = y_{k-1} - h(x_m)          e_k = r_k - a d_{k-1}
    (xi_k, V_k) = filter_step(xi_{k-1}, e_k)
    Xi = (L_f^i h(x_m))_{i<r}           w_k = v^(r) + K (V^(0..r-1) - Phi Xi - Gamma w_{k-1})
    u_k = limits(phi(x_m + dt/2 f(x_m, u_{k-1}), w_k), u_{k-1})
    s_m <- model_step(s_m, u_k)         (s_m = (h(x_m), x_m), the stepper's state)

State vector, in order: the filter state, v_{k-1}, w_{k-1}, u_{k-1}, the internal
model's stepper state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..exceptions import NotCompilableError
from ._limits import InputLimits
from ._step_function import SignalSlot, StepFunction, flatten_rows, split_state

__all__ = ["StateNIMCBlocks", "state_casadi_step", "state_nimc_step_function"]


@dataclass(frozen=True)
class StateNIMCBlocks:
    """The symbolic blocks of a NIMC with a state inverse, after ``reset``.

    Attributes
    ----------
    filter_step : casadi.Function
        ``(xi, e) -> (xi_next, V)``.
    derivatives : casadi.Function
        ``(x, p) -> (y, ..., y^(r-1))`` level by level.
    ode : casadi.Function
        ``(x, u, p) -> dx/dt`` of the model.
    inverse : casadi.Function
        ``(x, w) -> (u, fault)`` (:meth:`StateInverse.casadi_function
        <nimc_toolbox.controllers.StateInverse.casadi_function>`).
    model_step : casadi.Function
        ``(s, u, p) -> s_next`` of the model's stepper, s = (h(x), x).
    p : numpy.ndarray
        The model's parameters.
    gains, Phi, Gamma : numpy.ndarray
        The inner loop (shapes (r,), (r, r), (r,)).
    dt, a : float
    q, r, n : int
        Outputs, relative degree, states.
    limits : InputLimits
    fault : str
    """

    filter_step: ca.Function
    derivatives: ca.Function
    ode: ca.Function
    inverse: ca.Function
    model_step: ca.Function
    p: np.ndarray
    gains: np.ndarray
    Phi: np.ndarray
    Gamma: np.ndarray
    dt: float
    a: float
    q: int
    r: int
    n: int
    limits: InputLimits
    fault: str


def state_nimc_step_function(b: StateNIMCBlocks, x0: np.ndarray) -> StepFunction:
    """Compose the step (module docstring).

    Parameters
    ----------
    b : StateNIMCBlocks
    x0 : numpy.ndarray
        The state ``reset`` left, in the module docstring's order.

    Returns
    -------
    StepFunction
    """
    q, r, n = b.q, b.r, b.n
    nf = b.filter_step.size1_in(0)
    x = ca.MX.sym("x", nf + 3 * q + q + n)
    ref, y = ca.MX.sym("r", q), ca.MX.sym("y", q)
    xi, v_prev, w_prev, u_prev, s_m = split_state(x, [nf, q, q, q, q + n])
    del v_prev
    p = ca.DM(b.p)
    d_prev = y - s_m[:q]
    e = ref - b.a * d_prev
    xi_next, V_flat = b.filter_step(xi, e)
    V = ca.reshape(V_flat, r + 1, q).T  # (q, r + 1)
    x_m = s_m[q:]
    levels = ca.reshape(b.derivatives(x_m, p), q, r)  # (q, r): column i is y^(i)
    x_pred = ca.mtimes(ca.DM(b.Phi), levels.T) + ca.mtimes(ca.DM(b.Gamma), w_prev.T)  # (r, q)
    w = V[:, r] + ca.mtimes(ca.DM(b.gains[None, :]), V[:, :r].T - x_pred).T
    x_mid = x_m + 0.5 * b.dt * b.ode(x_m, u_prev, p)
    u_cmd, fault = b.inverse(x_mid, w)
    if b.limits.active:
        u, limited = b.limits.apply_symbolic(u_cmd, u_prev, b.dt)
    else:
        u, limited = u_cmd, ca.MX.zeros(q)
    s_next = b.model_step(s_m, u, p)
    D = ca.horzcat(levels, w)
    v_next = V[:, 0]
    slots = [
        SignalSlot("e", (q,)),
        SignalSlot("V", (q, r + 1)),
        SignalSlot("v", (q,)),
        SignalSlot("features", (q, r + 1)),
        SignalSlot("u", (q,)),
        SignalSlot("u_command", (q,)),
        SignalSlot("saturated", (q,), "bool"),
        SignalSlot("a", ()),
        SignalSlot("x_model", (n,)),
        SignalSlot("y_m", (q,)),
        SignalSlot("y_model", (q,)),
    ]
    sig = [
        e,
        flatten_rows(V),
        v_next,
        flatten_rows(D),
        u,
        u_cmd,
        limited,
        ca.MX(b.a),
        x_m,
        s_next[:q],
        s_next[:q],
    ]
    f = ca.Function(
        "nimc_state_step",
        [x, ref, y],
        [ca.vertcat(xi_next, v_next, w, u, s_next), u, ca.vertcat(*sig), fault],
        ["x", "r", "y"],
        ["x_next", "u", "signals", "fault"],
    )
    names = [f"filter[{i}]" for i in range(nf)]
    for block in ("v_prev", "w_prev"):
        names += [f"{block}.{{y[{j}]}}" for j in range(q)]
    names += [f"u_prev.{{u[{j}]}}" for j in range(q)]
    names += [f"y_model.{{y[{j}]}}" for j in range(q)] + [f"x_model[{i}]" for i in range(n)]
    return StepFunction(
        f, np.asarray(x0, dtype=float).copy(), tuple(slots), (b.fault,), state_names=tuple(names)
    )


def state_casadi_step(
    inverse: Any, law: object, blocks: tuple, numbers: tuple, head: tuple
) -> StepFunction:
    """:meth:`NIMC.casadi_step <nimc_toolbox.controllers.NIMC.casadi_step>` of a state inverse.

    Parameters
    ----------
    inverse : object
        The NIMC's exact inverse (with ``casadi_function``).
    law : object or None
        Its adaptation law (a law has no symbolic step here).
    blocks : tuple
        (model, its stepper, the command of ``_state_inverse``, the DiscreteFilter).
    numbers : tuple
        (dt, a, q, r, InputLimits).
    head : tuple of numpy.ndarray
        (v_{k-1}, w_{k-1}, u_{k-1}) after ``reset``.

    Returns
    -------
    StepFunction

    Raises
    ------
    NotCompilableError
        For a learned or adaptive inverse.
    """
    make = getattr(inverse, "casadi_function", None)
    if law is not None or make is None:
        raise NotCompilableError(
            "a learned or adaptive inverse on the internal model's state runs on the "
            "Python path; only the exact one has a symbolic step"
        )
    model, stepper, command, discrete_filter = blocks
    dt, a, q, r, limits = numbers
    name = repr(inverse).replace("{", "{{").replace("}", "}}")
    b = StateNIMCBlocks(
        filter_step=discrete_filter.casadi_step(),
        derivatives=model.derivative_function,
        ode=model.ode_function,
        inverse=make(),
        model_step=stepper.step_function,
        p=model.p,
        gains=command.gains,
        Phi=command.full[0],
        Gamma=command.full[1],
        dt=dt,
        a=a,
        q=q,
        r=r,
        n=model.n_states,
        limits=limits,
        fault=(
            f"NotInvertibleError: {name} has no finite input at the model state "
            "x = {x_model}, features {features} (authority below its threshold or a "
            "non-finite output; compiled step)"
        ),
    )
    x0 = np.concatenate([discrete_filter.state, *head, stepper.internal_state])
    return state_nimc_step_function(b, x0)
