"""Newton's iteration unrolled into straight-line SX, with CasADi's root-finder's stopping rule.

CasADi writes no C for its ``newton`` root-finder, so a step that solves f(x) = 0 with it
cannot be compiled. :func:`unrolled_newton` writes a fixed number of the same full steps
x <- x - J⁻¹f as ``if_else`` branches, stopping (without that step) once
max|f| <= :data:`ABSTOL` or max|J⁻¹f| <= :data:`ABSTOL_STEP`, the root-finder's defaults:
wherever the root-finder stops within that many iterations both take the same steps.
The backward-difference step (:mod:`._newton_seed`) and the exact inverse of a plant not
affine in u (:mod:`._inverse_newton`) are built on it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca

__all__ = ["ABSTOL", "ABSTOL_STEP", "unrolled_newton"]

ABSTOL = 1e-12
"""``abstol`` of CasADi's ``newton`` root-finder (its default): stop once max|f| is below."""

ABSTOL_STEP = 1e-12
"""``abstolStep`` of CasADi's ``newton`` root-finder (its default): stop once max|J⁻¹f| is below."""


def unrolled_newton(step_of: ca.Function, x: Any, args: Sequence[Any], iterations: int) -> Any:
    """``iterations`` Newton steps from ``x`` as one SX expression (the stopping rule inlined).

    Parameters
    ----------
    step_of : casadi.Function
        ``(x, *args) -> (f, J⁻¹f)`` at x.
    x : casadi.SX or casadi.DM of shape (m, 1)
        The start.
    args : sequence of casadi.SX
        The other inputs of ``step_of``.
    iterations : int
        Steps at most.

    Returns
    -------
    casadi.SX of shape (m, 1)
        x after the steps the root-finder would take (at most ``iterations``).
    """
    done = ca.SX(0)
    for _ in range(iterations):
        f_k, step = step_of(x, *args)
        small_f = ca.mmax(ca.fabs(f_k)) <= ABSTOL
        small_step = ca.mmax(ca.fabs(step)) <= ABSTOL_STEP
        done = ca.logic_or(done, ca.logic_or(small_f, small_step))
        x = ca.if_else(done, x, x - step)
    return x
