"""A step's numbers as an input: one CasADi function per structure, not per run.

A controller's symbolic step carries its numbers (filter coefficients, gains, the
inverse's parameters, limits) as constants of its graph, so two runs of the same
structure with other numbers used to build, expand, ``mapaccum`` and JIT-compile two
functions. :func:`lift_constants` takes the step's SX form and rebuilds it, instruction
by instruction, with every constant replaced by an entry of one extra input ``c``:

    step(x, r, y) = lifted(x, r, y, c)      c = the constants, in instruction order

The rebuilt function performs the same operations in the same order on the same
values (the constants only move from the code into an input), so its results are the
original's exactly. It is cached by the step's *structure*: the instruction sequence
with the constants' values left out, and the inputs' and outputs' sparsity. A second
step of the same structure finds it, and with it the closed loop, its ``mapaccum``
chunk and its JIT library (:mod:`~nimc_toolbox.simulation._compiled`), and costs only
the walk over its instructions (about 5 µs an instruction).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["LiftedStep", "canonical", "lift_constants", "register_lifted"]

CACHE_SIZE = 64
"""Structures kept (least recently added dropped first)."""

_UNARY_SAFE = frozenset(
    {
        ca.OP_ASSIGN,
        ca.OP_NEG,
        ca.OP_EXP,
        ca.OP_LOG,
        ca.OP_SQRT,
        ca.OP_SQ,
        ca.OP_TWICE,
        ca.OP_SIN,
        ca.OP_COS,
        ca.OP_TAN,
        ca.OP_ASIN,
        ca.OP_ACOS,
        ca.OP_ATAN,
        ca.OP_FLOOR,
        ca.OP_CEIL,
        ca.OP_FABS,
        ca.OP_SIGN,
        ca.OP_NOT,
        ca.OP_INV,
        ca.OP_SINH,
        ca.OP_COSH,
        ca.OP_TANH,
        ca.OP_ASINH,
        ca.OP_ACOSH,
        ca.OP_ATANH,
        ca.OP_ERF,
        ca.OP_EXPM1,
        ca.OP_LOG1P,
    }
)
_BINARY_SAFE = frozenset(
    {
        ca.OP_ADD,
        ca.OP_SUB,
        ca.OP_MUL,
        ca.OP_DIV,
        ca.OP_POW,
        ca.OP_CONSTPOW,
        ca.OP_LT,
        ca.OP_LE,
        ca.OP_EQ,
        ca.OP_NE,
        ca.OP_AND,
        ca.OP_OR,
        ca.OP_IF_ELSE_ZERO,
        ca.OP_FMIN,
        ca.OP_FMAX,
        ca.OP_ATAN2,
        ca.OP_COPYSIGN,
        ca.OP_FMOD,
        ca.OP_HYPOT,
    }
)


@dataclass(frozen=True)
class LiftedStep:
    """What :func:`lift_constants` returns.

    Attributes
    ----------
    function : casadi.Function
        The original's inputs followed by ``c`` (n_constants,); the same outputs. The
        same object for every step of the same structure.
    constants : numpy.ndarray of shape (n_constants,)
        This step's numbers: ``function(*args, constants)`` equals the original's
        ``function(*args)``.
    """

    function: ca.Function
    constants: np.ndarray


_CACHE: dict[tuple, ca.Function] = {}

_SEEN: dict[int, tuple[ca.Function, LiftedStep | None]] = {}
"""Steps already lifted, by the step function's identity (kept with its entry, so its id
stays its own): a step shared by many runs (the PID-FLC's candidates, whose gains ride
in the state) is walked once, not once a run (about 40 ms of instruction walk for the
PID-FLC's 2,000 instructions)."""


def lift_constants(f: ca.Function) -> LiftedStep | None:
    """``f`` with its constants as one more input, built once per structure.

    Parameters
    ----------
    f : casadi.Function
        A function CasADi can expand to SX (an MX one is expanded first).

    Returns
    -------
    LiftedStep or None
        None when ``f`` does not expand to SX or holds an operation this rebuild does
        not know (a call of another function, an integrator): the caller then uses
        ``f`` as it is.
    """
    seen = _SEEN.get(id(f))
    if seen is not None and seen[0] is f:
        return seen[1]
    lifted = _lift(f)
    if len(_SEEN) >= CACHE_SIZE:
        _SEEN.pop(next(iter(_SEEN)))
    _SEEN[id(f)] = (f, lifted)
    return lifted


def register_lifted(f: ca.Function, function: ca.Function, constants: np.ndarray) -> None:
    """Give ``f`` a lifted form built by its maker (no walk over its instructions).

    For a block whose maker already has the template with its numbers as an input
    (e.g. :func:`~nimc_toolbox.controllers._inverse_template.affine_inverse_function`):
    ``function(*args, constants)`` must equal ``f(*args)`` bit for bit.

    Parameters
    ----------
    f : casadi.Function
        The constant form.
    function : casadi.Function
        ``f``'s inputs followed by c; one object per structure.
    constants : numpy.ndarray of shape (n_constants,)
        ``f``'s numbers.
    """
    values = np.array(constants, dtype=float).ravel()
    values.setflags(write=False)
    if len(_SEEN) >= CACHE_SIZE:
        _SEEN.pop(next(iter(_SEEN)))
    _SEEN[id(f)] = (f, LiftedStep(function, values))


def _lift(f: ca.Function) -> LiftedStep | None:
    """:func:`lift_constants` without the cache by identity."""
    try:
        fs = f if f.is_a("SXFunction") else f.expand()
    except RuntimeError:
        return None
    key, ops, ins, outs, values = _walk(fs)
    values.setflags(write=False)  # shared by every run of this step
    lifted = _CACHE.get(key)
    if lifted is None:
        lifted = _rebuild(fs, ops, ins, outs, values.size)
        if lifted is None:
            return None
        if len(_CACHE) >= CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = lifted
    return LiftedStep(lifted, values)


def _walk(fs: ca.Function) -> tuple[tuple, list[int], list[list[int]], list[list[int]], np.ndarray]:
    """(structure key, operations, their inputs, their outputs, constants) of SX ``fs``.

    The key is the instruction sequence without the constants' values, and the inputs'
    and outputs' sparsity.
    """
    n = fs.n_instructions()
    ops = [fs.instruction_id(k) for k in range(n)]
    ins = [fs.instruction_input(k) for k in range(n)]
    outs = [fs.instruction_output(k) for k in range(n)]
    values = np.array(
        [fs.instruction_constant(k) for k in range(n) if ops[k] == ca.OP_CONST], dtype=float
    )
    key = (
        tuple(fs.sparsity_in(i).serialize() for i in range(fs.n_in())),
        tuple(fs.sparsity_out(i).serialize() for i in range(fs.n_out())),
        tuple(ops),
        tuple(map(tuple, ins)),
        tuple(map(tuple, outs)),
    )
    return key, ops, ins, outs, values


def canonical(fs: ca.Function) -> ca.Function:
    """The first SX function of ``fs``'s structure *and* constants seen (``fs`` if none).

    Two functions built apart with the same instructions and the same constants (a
    template built from two plants created by one factory) are the same function; this
    gives them one object, so the steps composed on them share their loop.

    Parameters
    ----------
    fs : casadi.Function
        An SX function.

    Returns
    -------
    casadi.Function
    """
    key, _, _, _, values = _walk(fs)
    full = (key, values.tobytes())
    hit = _CANONICAL.get(full)
    if hit is not None:
        return hit
    if len(_CANONICAL) >= CACHE_SIZE:
        _CANONICAL.pop(next(iter(_CANONICAL)))
    _CANONICAL[full] = fs
    return fs


_CANONICAL: dict[tuple, ca.Function] = {}


def _rebuild(
    fs: ca.Function, ops: list[int], ins: list[list[int]], outs: list[list[int]], n_const: int
) -> ca.Function | None:
    """The instruction list of ``fs`` replayed on SX symbols, constants read from ``c``."""
    args = [ca.SX.sym(fs.name_in(i), fs.sparsity_in(i)) for i in range(fs.n_in())]
    arg_nz = [a.nonzeros() for a in args]
    c = ca.SX.sym("c", n_const)
    res = [[ca.SX(0)] * fs.nnz_out(i) for i in range(fs.n_out())]
    work: dict[int, ca.SX] = {}
    ic = 0
    for op, i, o in zip(ops, ins, outs, strict=True):
        if op == ca.OP_CONST:
            work[o[0]] = c[ic]
            ic += 1
        elif op == ca.OP_INPUT:
            work[o[0]] = arg_nz[i[0]][i[1]]
        elif op == ca.OP_OUTPUT:
            res[o[0]][o[1]] = work[i[0]]
        elif op in _BINARY_SAFE:
            kind = ca.OP_POW if op == ca.OP_CONSTPOW else op  # its exponent is now an input
            work[o[0]] = ca.SX.binary(kind, work[i[0]], work[i[1]])
        elif op in _UNARY_SAFE:
            work[o[0]] = ca.SX.unary(op, work[i[0]])
        else:
            return None
    outputs = []
    for k in range(fs.n_out()):
        sp = fs.sparsity_out(k)
        out = ca.SX(sp)
        if sp.nnz():
            out.nz[:] = ca.vertcat(*res[k])
        outputs.append(out)
    names_in = [fs.name_in(i) for i in range(fs.n_in())] + ["c"]
    names_out = [fs.name_out(i) for i in range(fs.n_out())]
    return ca.Function(f"{fs.name()}_lifted", [*args, c], outputs, names_in, names_out)
