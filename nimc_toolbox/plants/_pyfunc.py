"""Translate a CasADi SX Function into plain Python on floats: the loop's fast path.

Calling a CasADi Function from Python costs about 10-25 µs, mostly argument
conversion; the same expression evaluated as straight-line Python on floats costs a
few microseconds for the plants here. :func:`python_function` walks the SX
Function's instruction list (``instruction_id``/``instruction_input``/...) and
compiles it into one Python function with ``math`` calls, so the result is exactly the
CasADi expression, evaluated in the same order.

Errors of the math library become :class:`~nimc_toolbox.exceptions.NumericalError`
(``ZeroDivisionError`` and ``math domain error`` are reported, never turned into NaN).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import casadi as ca

from ..exceptions import NumericalError

__all__ = ["python_function"]

_UNARY = {
    ca.OP_ASSIGN: "{0}",
    ca.OP_NEG: "(-{0})",
    ca.OP_EXP: "_m.exp({0})",
    ca.OP_LOG: "_m.log({0})",
    ca.OP_SQRT: "_m.sqrt({0})",
    ca.OP_SQ: "({0} * {0})",
    ca.OP_TWICE: "(2.0 * {0})",
    ca.OP_INV: "(1.0 / {0})",
    ca.OP_SIN: "_m.sin({0})",
    ca.OP_COS: "_m.cos({0})",
    ca.OP_TAN: "_m.tan({0})",
    ca.OP_ASIN: "_m.asin({0})",
    ca.OP_ACOS: "_m.acos({0})",
    ca.OP_ATAN: "_m.atan({0})",
    ca.OP_SINH: "_m.sinh({0})",
    ca.OP_COSH: "_m.cosh({0})",
    ca.OP_TANH: "_m.tanh({0})",
    ca.OP_ASINH: "_m.asinh({0})",
    ca.OP_ACOSH: "_m.acosh({0})",
    ca.OP_ATANH: "_m.atanh({0})",
    ca.OP_FABS: "abs({0})",
    ca.OP_FLOOR: "float(_m.floor({0}))",
    ca.OP_CEIL: "float(_m.ceil({0}))",
    ca.OP_SIGN: "((0.0 < {0}) - ({0} < 0.0))",
    ca.OP_NOT: "float(not {0})",
    ca.OP_ERF: "_m.erf({0})",
    ca.OP_EXPM1: "_m.expm1({0})",
    ca.OP_LOG1P: "_m.log1p({0})",
}
_BINARY = {
    ca.OP_ADD: "({0} + {1})",
    ca.OP_SUB: "({0} - {1})",
    ca.OP_MUL: "({0} * {1})",
    ca.OP_DIV: "({0} / {1})",
    ca.OP_POW: "_m.pow({0}, {1})",
    ca.OP_CONSTPOW: "_m.pow({0}, {1})",
    ca.OP_ATAN2: "_m.atan2({0}, {1})",
    ca.OP_FMIN: "min({0}, {1})",
    ca.OP_FMAX: "max({0}, {1})",
    ca.OP_FMOD: "_m.fmod({0}, {1})",
    ca.OP_COPYSIGN: "_m.copysign({0}, {1})",
    ca.OP_HYPOT: "_m.hypot({0}, {1})",
    ca.OP_LT: "float({0} < {1})",
    ca.OP_LE: "float({0} <= {1})",
    ca.OP_EQ: "float({0} == {1})",
    ca.OP_NE: "float({0} != {1})",
    ca.OP_AND: "float(bool({0}) and bool({1}))",
    ca.OP_OR: "float(bool({0}) or bool({1}))",
    ca.OP_IF_ELSE_ZERO: "({1} if {0} else 0.0)",
}


def python_function(fun: ca.Function) -> Callable[..., tuple[list[float], ...]]:
    """Compile an SX Function into a Python function on sequences of floats.

    Parameters
    ----------
    fun : casadi.Function
        An SX Function whose inputs are dense vectors and whose outputs are dense.

    Returns
    -------
    callable
        ``g(*inputs) -> tuple of lists``: each input a sequence of floats (its
        nonzeros, i.e. its elements for a dense vector), each output a list of floats.
    """
    if not fun.is_a("SXFunction"):
        raise TypeError(f"python_function needs an SX Function, got {fun.class_name()}")
    for i in range(fun.n_out()):
        if not fun.sparsity_out(i).is_dense():
            raise ValueError(f"output {i} of {fun.name()} must be dense; use casadi.densify")
    n_args = fun.n_in()
    lines = [f"def _generated({', '.join(f'i{k}' for k in range(n_args))}):"]
    outs = [[None] * fun.nnz_out(i) for i in range(fun.n_out())]
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        args = fun.instruction_input(k)
        res = fun.instruction_output(k)
        if op == ca.OP_INPUT:
            lines.append(f"    w{res[0]} = i{args[0]}[{args[1]}]")
        elif op == ca.OP_OUTPUT:
            outs[res[0]][res[1]] = f"w{args[0]}"
            lines.append(f"    o{res[0]}_{res[1]} = w{args[0]}")
        elif op == ca.OP_CONST:
            lines.append(f"    w{res[0]} = {float(fun.instruction_constant(k))!r}")
        elif op in _UNARY:
            lines.append(f"    w{res[0]} = " + _UNARY[op].format(f"w{args[0]}"))
        elif op in _BINARY:
            lines.append(f"    w{res[0]} = " + _BINARY[op].format(f"w{args[0]}", f"w{args[1]}"))
        else:
            raise NotImplementedError(f"CasADi operation {op} in {fun.name()} is not translated")
    returns = ", ".join(
        "[" + ", ".join(f"o{i}_{j}" for j in range(len(o))) + "]" for i, o in enumerate(outs)
    )
    lines.append(f"    return ({returns},)")
    namespace: dict[str, object] = {"_m": math, "inf": math.inf, "nan": math.nan}
    exec(compile("\n".join(lines), f"<pyfunc {fun.name()}>", "exec"), namespace)
    generated = namespace["_generated"]
    name = fun.name()

    def evaluate(*inputs: Sequence[float]) -> tuple[list[float], ...]:
        try:
            return generated(*inputs)
        except ZeroDivisionError:
            raise NumericalError(f"{name}: division by zero at inputs {inputs}") from None
        except (ValueError, OverflowError) as exc:
            raise NumericalError(f"{name}: {exc} at inputs {inputs}") from None

    evaluate.__doc__ = f"Python translation of the CasADi Function {name!r}."
    evaluate.source = "\n".join(lines)  # type: ignore[attr-defined]
    return evaluate
