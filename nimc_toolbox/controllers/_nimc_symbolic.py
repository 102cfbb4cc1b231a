"""The NIMC step of :mod:`~nimc_toolbox.controllers._nimc` as one CasADi function.

The same per-sample equations as :meth:`NIMC.step
<nimc_toolbox.controllers.NIMC.step>` (Fig. 3.6, eq 3.15; the classic structure of
Fig. 3.3 as an option), composed from the blocks' own symbolic steps so that each block
stays a named function (``filter_step``, ``features``, ``exact_inverse`` or
``fuzzy_inverse``, the internal model's ``step``) in the graph and in exported C:

    d_{k-1} = y_{k-1} - y_model,{k-1}       e_k = r_k - a d_{k-1}
    (with ``estimate_feedback``: d_{k-1} = X[0] - v_{k-1}, X the estimator's levels)
    (xi_k, V_k) = filter_step(xi_{k-1}, e_k)
    D_k = features(V_k, past_k, w_{k-1})    u_k = limits(C(D_k), u_{k-1})

State vector, in order: the filter state xi, the n + 1 newest feature-source outputs
(newest first, row by row), v_{k-1}, w_{k-1}, u_{k-1}, (classic structure) the
internal model's state, (an estimator) its state, (anti-windup hold) the held feedback
d and whether a limit acted at k - 1, (an unrolled Newton inverse) its previous root,
(``smooth_command``) the command smoother's sections and started flag, and (adaptive
strategy) the law's state of
:class:`~nimc_toolbox.controllers._strategy_symbolic.SymbolicStrategy`, whose
``before`` gives ``a`` and the adapted thetas ahead of e_k and the inverse, as in
:meth:`NIMC.step <nimc_toolbox.controllers.NIMC.step>`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..filters import NumberedBlock
from ._command_smoother import smooth_symbolic
from ._limits import InputLimits
from ._nimc_parametric import parametric_blocks
from ._step_function import (
    SignalSlot,
    StagedStep,
    StepFunction,
    flatten_rows,
    if_fault,
    split_state,
)
from ._step_numbers import Deferred, ParametricStep
from ._strategy_symbolic import RLS_FAULT, SymbolicStrategy

__all__ = ["NIMCBlocks", "nimc_step_function"]


@dataclass(frozen=True)
class NIMCBlocks:
    """The symbolic blocks and constants of one NIMC after ``reset``.

    Attributes
    ----------
    filter_step : casadi.Function or NumberedBlock
        ``(xi, e) -> (xi_next, V)`` (:meth:`DiscreteFilter.casadi_step
        <nimc_toolbox.filters.DiscreteFilter.casadi_step>`, or its
        :meth:`~nimc_toolbox.filters.DiscreteFilter.casadi_block`: G apart).
    features : casadi.Function or NumberedBlock
        ``(V, past, w) -> D``.
    inverse : casadi.Function
        ``D -> (u, fault)`` (with ``inverse_start``: ``(D, root_prev) -> (u, fault,
        root)``).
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
    estimator : casadi.Function, optional
        ``(x_e, y, u_prev) -> (x_e_next, X)`` of a
        :class:`~nimc_toolbox.estimation.StateEstimator` (X of shape (n + 1, q)); then
        ``features`` takes X[:n] instead of the past outputs, and the estimator's state
        follows the internal model's in the state vector.
    hold : bool, default False
        The anti-windup hold of d while a limit acts (``NIMC(anti_windup=True)``).
    limited_inverse : casadi.Function, optional
        ``D -> (u, fault, lost)``: the inverse that saturates where it has no input
        (:meth:`ExactInverse.casadi_limited_function
        <nimc_toolbox.controllers.ExactInverse.casadi_limited_function>`); used
        instead of ``inverse`` when given.
    inverse_start : bool, default False
        The inverse starts from its own previous root (the unrolled Newton of a plant
        not affine in u): it is ``(D, root_prev) -> (u, fault, root)`` (limited: ``(u,
        fault, lost, root)``), and the root (q) is the last part of the state before
        the law's, after the hold; the step records whether the inverse found none as
        the helper signal ``inverse_lost``.
    smoother_pole : float, optional
        ``NIMC(smooth_command=...)``'s low-pass on the command before the limits
        (:func:`~nimc_toolbox.controllers._command_smoother.smooth_symbolic`, pole
        exp(-ω_c Δt), ``smoother_order`` sections): its sections and started flag
        (order q + 1) are the last part of the state before the law's.
    smoother_order : int, default 0
    smoother_feedforward : bool, default False
        ``smooth_command="feedback"``: the smoother acts on u - u_ff, u_ff the inverse at
        the levels of a copy of the filter driven by r alone, whose state follows the
        smoother's (:func:`~nimc_toolbox.controllers._command_smoother.feedforward_command`).
    """

    filter_step: ca.Function | NumberedBlock
    features: ca.Function | NumberedBlock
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
    estimator: ca.Function | None = None
    hold: bool = False
    limited_inverse: ca.Function | None = None
    estimate_feedback: bool = False
    """d_{k-1} = X[0] - v_{k-1} with the estimator's X (``NIMC(feedback="estimate")``)."""
    inverse_start: bool = False
    smoother_pole: float | None = None
    smoother_order: int = 0
    smoother_feedforward: bool = False


def nimc_step_function(blocks: NIMCBlocks, x0: np.ndarray) -> StepFunction:
    """Compose the NIMC step (see the module docstring).

    With an adaptive strategy the step also has its
    :class:`~nimc_toolbox.controllers._step_function.StagedStep` (the RLS updates in place,
    outside CasADi: the C export and the C loop use it).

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
    key = None if b.law is not None else _blocks_key(b)
    if key is not None:
        hit = _STEPS.get(key[0])
        if hit is not None and all(x is y for x, y in zip(hit[0], key[1], strict=True)):
            return hit[1].replaced(x0=np.asarray(x0, dtype=float).copy())
    split = parametric_blocks(b) if b.law is None else None
    if split is not None:  # numbers as inputs: composed once per structure
        step = _parametric(b, x0, *split)
    else:
        step = _compose(b, x0)
    if key is not None:
        if len(_STEPS) >= _MAX_STEPS:
            _STEPS.pop(next(iter(_STEPS)))
        _STEPS[key[0]] = (key[1], step)  # the blocks' functions kept: their ids stay theirs
    return step


_STEPS: dict[tuple, tuple[tuple, StepFunction]] = {}
"""Composed steps (without the adaptive law) by the value of their blocks: the same
block functions (each cached by value where it is built: the filter's design, the
feature map's matrices, the inverse's parameters) and the same numbers give the same
step function, so the lifted loop, its ``mapaccum`` chunk and its JIT library below it
are found in their caches instead of being built again every run."""

_MAX_STEPS = 32


def _blocks_key(b: NIMCBlocks) -> tuple[tuple, tuple] | None:
    """(hashable key, the functions it names by identity) of ``b``'s value, or None."""
    parts: list = []
    refs: list = []
    for field in dataclasses.fields(b):
        v = getattr(b, field.name)
        if isinstance(v, ca.Function):
            parts.append(("fn", id(v)))
            refs.append(v)
        elif isinstance(v, NumberedBlock):  # by its function and its numbers
            parts.append(("numbered", id(v.parametric), v.numbers.tobytes()))
            refs.append(v.parametric)
        elif isinstance(v, InputLimits):
            limits = (v.low, v.high, v.rate)
            parts.append(tuple(np.asarray(a, dtype=float).tobytes() for a in limits))
        elif isinstance(v, np.ndarray):
            parts.append((v.shape, v.dtype.str, v.tobytes()))
        elif v is None or isinstance(v, bool | int | float | str):
            parts.append((type(v).__name__, v))
        else:  # a block this key does not know how to compare by value: no cache
            return None
    return tuple(parts), tuple(refs)


def _parametric(
    b: NIMCBlocks, x0: np.ndarray, key: tuple, refs: tuple, numbers: np.ndarray, make
) -> StepFunction:
    """The step of ``b`` as a :class:`ParametricStep` (its function cached by ``key``)."""
    hit = _PARAMETRIC.get(key)
    if hit is None or any(x is not y for x, y in zip(hit[0], refs, strict=True)):
        c = ca.MX.sym("c", numbers.size)
        f, slots = _graph(make(c), "nimc_step_p", [c])
        if len(_PARAMETRIC) >= _MAX_STEPS:
            _PARAMETRIC.pop(next(iter(_PARAMETRIC)))
        _PARAMETRIC[key] = hit = (refs, f, slots)
    return StepFunction(
        Deferred(lambda: _graph(b, "nimc_step")[0], ParametricStep(hit[1], numbers)),
        np.asarray(x0, dtype=float).copy(),
        hit[2],
        (b.inverse_fault,),
        state_names=_state_names(b, 0),
    )


_PARAMETRIC: dict[tuple, tuple[tuple, ca.Function, tuple[SignalSlot, ...]]] = {}
"""Steps with their numbers as an input, by structure (:func:`parametric_blocks`)."""


def _graph(
    b: NIMCBlocks, name: str, extra: list | None = None
) -> tuple[ca.Function, tuple[SignalSlot, ...]]:
    """The step's function of law-free ``b`` with ``extra`` inputs after (x, r, y), its slots."""
    q = b.q
    x = ca.MX.sym("x", _head_size(b))
    r = ca.MX.sym("r", q)
    y = ca.MX.sym("y", q)
    x_next, u, sig, fault, slots, _ = _rest(b, x, None, b.a, {}, None, r, y)
    extra = extra or []
    f = ca.Function(
        name,
        [x, r, y, *extra],
        [x_next, u, sig, fault],
        ["x", "r", "y", *["c"] * len(extra)],
        ["x_next", "u", "signals", "fault"],
    )
    return f, tuple(slots)


def _compose(b: NIMCBlocks, x0: np.ndarray) -> StepFunction:
    """:func:`nimc_step_function` built anew."""
    q = b.q
    n_head = _head_size(b)
    nl = 0 if b.law is None else b.law.n_states
    x = ca.MX.sym("x", n_head + nl)
    r = ca.MX.sym("r", q)
    y = ca.MX.sym("y", q)
    head, s_law = x[:n_head], x[n_head:]
    law_signals: dict = {}
    law_fault = None
    a: ca.MX | float = b.a
    if b.law is not None:
        s_law, a, law_signals, law_fault = b.law.before(s_law, _d_prev(b, head, y), y)
    x_next, u, sig, fault, slots, faults = _rest(b, head, s_law, a, law_signals, law_fault, r, y)
    f = ca.Function(
        "nimc_step",
        [x, r, y],
        [x_next, u, sig, fault],
        ["x", "r", "y"],
        ["x_next", "u", "signals", "fault"],
    )
    staged = None if b.law is None else _staged(b, n_head)
    return StepFunction(
        f,
        np.asarray(x0, dtype=float).copy(),
        tuple(slots),
        faults,
        staged=staged,
        state_names=_state_names(b, nl),
    )


def _state_names(b: NIMCBlocks, n_law: int) -> tuple[str, ...]:
    """The state's names in the module docstring's order (format fields: channel names)."""
    q, n = b.q, b.n
    nf = b.filter_step.size1_in(0)
    nm = 0 if b.model_step is None else b.model_step.size1_in(0)
    ne = 0 if b.estimator is None else b.estimator.size1_in(0)
    names = [f"filter[{i}]" for i in range(nf)]
    names += [f"{{y[{j}]}}[k-{i + 1}]" for i in range(n + 1) for j in range(q)]
    for signal in ("v_prev", "w_prev"):
        names += [f"{signal}.{{y[{j}]}}" for j in range(q)]
    names += [f"u_prev.{{u[{j}]}}" for j in range(q)]
    names += [f"model[{i}]" for i in range(nm)] + [f"estimator[{i}]" for i in range(ne)]
    if b.hold:
        names += [f"held_d.{{y[{j}]}}" for j in range(q)] + ["limit_acted"]
    if b.inverse_start:
        names += [f"root_prev.{{u[{j}]}}" for j in range(q)]
    if b.smoother_pole is not None:
        names += [f"smoother[{i}].{{u[{j}]}}" for i in range(b.smoother_order) for j in range(q)]
        names += ["smoother_started"]
        if b.smoother_feedforward:
            names += [f"feedforward_filter[{i}]" for i in range(nf)]
    return tuple(names + [f"law[{i}]" for i in range(n_law)])


def _head_size(b: NIMCBlocks) -> int:
    """Entries of the state before the law's: filter, past, v, w, u, internal model, estimator."""
    nf = b.filter_step.size1_in(0)
    nm = 0 if b.model_step is None else b.model_step.size1_in(0)
    ne = 0 if b.estimator is None else b.estimator.size1_in(0)
    nh = b.q + 1 if b.hold else 0
    nr = b.q if b.inverse_start else 0
    return nf + (b.n + 1) * b.q + 3 * b.q + nm + ne + nh + nr + _smoother_size(b)


def _smoother_size(b: NIMCBlocks) -> int:
    if b.smoother_pole is None:
        return 0
    ff = b.filter_step.size1_in(0) if b.smoother_feedforward else 0
    return b.smoother_order * b.q + 1 + ff


def _split_head(b: NIMCBlocks, head: ca.MX) -> list[ca.MX]:
    nf = b.filter_step.size1_in(0)
    nm = 0 if b.model_step is None else b.model_step.size1_in(0)
    ne = 0 if b.estimator is None else b.estimator.size1_in(0)
    q, n = b.q, b.n
    nh = q + 1 if b.hold else 0
    nr = q if b.inverse_start else 0
    return split_state(head, [nf, (n + 1) * q, q, q, q, nm, ne, nh, nr, _smoother_size(b)])


def _y_reference(b: NIMCBlocks, head: ca.MX) -> ca.MX:
    """The output the feedback compares y_{k-1} with: v_{k-1}, or y_m (classic)."""
    _, _, v_prev, _, _, s_m, _, _, _, _ = _split_head(b, head)
    return s_m[: b.q] if b.model_step is not None else v_prev


def _d_prev(b: NIMCBlocks, head: ca.MX, y: ca.MX) -> ca.MX:
    """d_{k-1} as the law sees it: y (or the estimate, ``estimate_feedback``) - y_model."""
    if not b.estimate_feedback:
        return y - _y_reference(b, head)
    _, _, v_prev, _, u_prev, _, s_e, _, _, _ = _split_head(b, head)
    _, X = b.estimator(s_e, y, u_prev)
    return X[0, :].T - v_prev


def _smooth(b: NIMCBlocks, s: ca.MX, u_cmd: ca.MX, r: ca.MX) -> tuple:
    """The smoother's next state and the smoothed command (NIMC.step's, bit for bit)."""
    if not b.smoother_feedforward:
        return smooth_symbolic(s, u_cmd, b.smoother_pole, b.smoother_order)
    m = b.smoother_order * b.q + 1
    xi_r, V_flat = b.filter_step(s[m:], r)  # the filter r alone drives
    V_r = ca.reshape(V_flat, b.n + 1, b.q).T
    u_ff, fault = b.inverse(V_r)
    u_ff = ca.if_else(ca.mmax(fault) > 0, ca.MX.zeros(b.q), u_ff)  # no input there: no feedforward
    s_next, du = smooth_symbolic(s[:m], u_cmd - u_ff, b.smoother_pole, b.smoother_order)
    return ca.vertcat(s_next, xi_r), u_ff + du


def _staged(b: NIMCBlocks, n_head: int) -> StagedStep:
    """The adaptive step as pre (monitor, learning pair) and post (the rest) around RLS."""
    law = b.law
    assert law is not None
    q = b.q
    kept_law, rls_blocks = law.staged_layout(n_head, n_head)
    ns_law = len(kept_law)
    xs = ca.MX.sym("xs", n_head + ns_law)
    r, y = ca.MX.sym("r", q), ca.MX.sym("y", q)
    head, s_law = xs[:n_head], xs[n_head:]
    s_mid, a, law_signals, request = law.observe(s_law, _d_prev(b, head, y), y, staged=True)
    aux_parts = [ca.MX(a)] + [law_signals[slot.name] for slot in law.slots()]
    pre = ca.Function(
        "nimc_observe",
        [xs, r, y],
        [ca.vertcat(head, s_mid), request, ca.vertcat(*aux_parts)],
        ["xs", "r", "y"],
        ["xs_mid", "request", "aux"],
    )
    xm = ca.MX.sym("xs_mid", n_head + ns_law)
    aux = ca.MX.sym("aux", len(aux_parts))
    rls_fault = ca.MX.sym("rls_fault")
    signals = {slot.name: aux[i + 1] for i, slot in enumerate(law.slots())}
    x_next, u, sig, fault, _, _ = _rest(
        b, xm[:n_head], xm[n_head:], aux[0], signals, rls_fault, r, y, staged=True
    )
    post = ca.Function(
        "nimc_act",
        [xm, aux, r, y, rls_fault],
        [x_next, u, sig, fault],
        ["xs_mid", "aux", "r", "y", "rls_fault"],
        ["xs_next", "u", "signals", "fault"],
    )
    kept = np.concatenate([np.arange(n_head), kept_law])
    return StagedStep(pre, post, tuple(rls_blocks), kept)


def _rest(
    b: NIMCBlocks,
    head: ca.MX,
    s_law: ca.MX | None,
    a: ca.MX | float,
    law_signals: dict,
    law_fault: ca.MX | None,
    r: ca.MX,
    y: ca.MX,
    staged: bool = False,
) -> tuple:
    """The step after the law's decisions: filter, features, inverse, limits, state."""
    q, n = b.q, b.n
    xi, past_flat, v_prev, w_prev, u_prev, s_m, s_e, held, root_prev, s_sm = _split_head(b, head)
    s_m = s_m if b.model_step is not None else None
    past = ca.reshape(past_flat, q, n + 1).T  # (n + 1, q), newest first
    y_ref = s_m[:q] if s_m is not None else v_prev
    if b.estimator is not None:
        s_e_next, X = b.estimator(s_e, y, u_prev)
    d_prev = X[0, :].T - y_ref if b.estimate_feedback else y - y_ref
    source = s_m[:q] if s_m is not None else y
    past_new = ca.vertcat(source.T, past[:n, :]) if n > 0 else source.T
    d_fb = d_prev
    if b.hold:  # anti-windup: after a limited sample the held d, as NIMC.step
        d_fb = ca.if_else(held[q] > 0, held[:q], d_prev)
    e = r - a * d_fb
    xi_next, V_flat = b.filter_step(xi, e)
    V = ca.reshape(V_flat, n + 1, q).T  # (q, n + 1), channel by channel
    if b.estimator is not None:
        D = b.features(V, X[:n, :], w_prev)
    else:
        D = b.features(V, past_new, w_prev)
    lost = None
    root = None
    if b.law is not None:
        u_cmd, fault = b.law.inverse(s_law, D, staged)
    elif b.inverse_start:  # an unrolled Newton inverse: from its previous root
        if b.limited_inverse is not None:
            u_cmd, fault, lost, root = b.limited_inverse(D, root_prev)
        else:
            u_cmd, fault, root = b.inverse(D, root_prev)
    elif b.limited_inverse is not None:
        u_cmd, fault, lost = b.limited_inverse(D)
    else:
        u_cmd, fault = b.inverse(D)
    if b.smoother_pole is not None:  # NIMC(smooth_command=...): before the limits
        s_sm_next, u_cmd = _smooth(b, s_sm, u_cmd, r)
    if b.limits.active:
        u, limited = b.limits.apply_symbolic(u_cmd, u_prev, b.dt)
        if lost is not None:  # a lost authority saturates every channel, as NIMC.step
            limited = ca.fmax(limited, ca.repmat(lost, q, 1))
    else:  # a lost authority saturates at the plant's input_range, as NIMC.step
        u, limited = u_cmd, ca.MX.zeros(q) if lost is None else ca.repmat(lost, q, 1)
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
        p_m = b.model_p if isinstance(b.model_p, ca.MX) else ca.DM(b.model_p)
        s_next = b.model_step(s_m, u, p_m)
        parts.append(s_next)
        y_model = s_next[:q]
        slots.append(SignalSlot("y_m", (q,)))
        sig.append(y_model)
    else:
        y_model = v_next
    if b.estimator is not None:
        parts.append(s_e_next)
    if b.hold:
        parts += [d_fb, ca.if_else(ca.sum1(limited) > 0, 1, 0)]
    if root is not None:
        parts.append(root)
        slots.append(SignalSlot("inverse_lost", ()))
        sig.append(ca.MX(0) if lost is None else lost)
    if b.smoother_pole is not None:
        parts.append(s_sm_next)
    slots.append(SignalSlot("y_model", (q,)))
    sig.append(y_model)
    faults: tuple[str, ...] = (b.inverse_fault,)
    if b.law is not None:
        parts.append(b.law.after(s_law, e, u, limited, staged))
        slots += b.law.slots()
        sig += [law_signals[slot.name] for slot in b.law.slots()]
        fault = if_fault([(law_fault, 2), (fault, 1)])
        faults = (b.inverse_fault, RLS_FAULT)
    return ca.vertcat(*parts), u, ca.vertcat(*sig), fault, slots, faults
