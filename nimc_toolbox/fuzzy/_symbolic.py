"""CasADi forms of the fuzzy kernels: memberships, implications, t-norms and t-conorms.

What :meth:`LinguisticVariable.memberships_symbolic
<nimc_toolbox.fuzzy.LinguisticVariable.memberships_symbolic>` and
:meth:`MamdaniSystem.casadi_function <nimc_toolbox.fuzzy.MamdaniSystem.casadi_function>`
are built from (the compiled loop and the C export of a PID-FLC). Every function
repeats the operations of its numpy twin in :mod:`~nimc_toolbox.fuzzy._membership` and
:mod:`~nimc_toolbox.fuzzy._operators` in the same order, so the two agree to round-off
(the only differences are the summation orders of numpy's dot products and pairwise
sums). Arguments and results are CasADi scalars (``casadi.SX`` or ``casadi.MX`` of
shape (1, 1)) or Python lists of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca

from ..exceptions import NotCompilableError
from ._membership import Gaussian, GeneralizedBell, Sigmoid, Trapezoidal, Triangular
from ._operators import Implication, TConorm, TNorm

__all__ = [
    "and_symbolic",
    "clip_symbolic",
    "implication_symbolic",
    "linear_membership_symbolic",
    "membership_symbolic",
    "reduce_symbolic",
]


def clip_symbolic(x: Any, low: float, high: float) -> Any:
    """``numpy.clip(x, low, high)`` as ``fmin(fmax(x, low), high)``.

    Parameters
    ----------
    x : casadi.SX or casadi.MX
        The value.
    low, high : float
        The bounds, ``low <= high``.

    Returns
    -------
    casadi.SX or casadi.MX
    """
    return ca.fmin(ca.fmax(x, float(low)), float(high))


def linear_membership_symbolic(
    x: Any, a: float, b: float, c: float, d: float, s1: float, s2: float
) -> Any:
    """One term of the packed triangle/trapezoid path of ``LinguisticVariable.memberships``.

    ``clip(min(rise, fall), 0, 1)`` with ``rise = (x - a) s1`` (a step ``x >= b`` when
    ``s1`` is 0, i.e. ``b <= a``) and ``fall = (d - x) s2`` (a step ``x <= c`` when
    ``s2`` is 0).

    Parameters
    ----------
    x : casadi.SX or casadi.MX
        The (already clipped) value of the variable.
    a, b, c, d : float
        Feet and plateau of the term (a triangle has b = c).
    s1, s2 : float
        ``1 / (b - a)`` and ``1 / (d - c)``, or 0 for a vertical edge.

    Returns
    -------
    casadi.SX or casadi.MX
        The membership, in [0, 1].
    """
    rise = ca.if_else(x >= float(b), 1.0, 0.0) if s1 == 0.0 else (x - float(a)) * float(s1)
    fall = ca.if_else(x <= float(c), 1.0, 0.0) if s2 == 0.0 else (float(d) - x) * float(s2)
    return clip_symbolic(ca.fmin(rise, fall), 0.0, 1.0)


def _rising(x: Any, a: float, b: float) -> Any:
    if b > a:
        return ca.if_else(x >= b, 1.0, (x - a) / (b - a))
    return ca.if_else(x >= b, 1.0, 0.0)


def _falling(x: Any, c: float, d: float) -> Any:
    if d > c:
        return ca.if_else(x <= c, 1.0, (d - x) / (d - c))
    return ca.if_else(x <= c, 1.0, 0.0)


def membership_symbolic(mf: Any, x: Any) -> Any:
    """A membership function of :mod:`~nimc_toolbox.fuzzy._membership` evaluated on ``x``.

    Parameters
    ----------
    mf : Gaussian, Triangular, Trapezoidal, GeneralizedBell or Sigmoid
        The term.
    x : casadi.SX or casadi.MX
        The value.

    Returns
    -------
    casadi.SX or casadi.MX
        Its membership, the kernel's operations in the kernel's order.

    Raises
    ------
    NotCompilableError
        For any other membership function (a user's callable has no symbolic form).
    """
    if isinstance(mf, Gaussian):
        z = (x - mf.c) / mf.sigma
        return ca.exp(-(z * z))
    if isinstance(mf, Triangular | Trapezoidal):
        a, b = mf.a, mf.b
        c, d = (mf.b, mf.c) if isinstance(mf, Triangular) else (mf.c, mf.d)
        return clip_symbolic(ca.fmin(_rising(x, a, b), _falling(x, c, d)), 0.0, 1.0)
    if isinstance(mf, GeneralizedBell):
        z = ca.fabs((x - mf.c) / mf.a)
        return 1.0 / (1.0 + z ** (2.0 * mf.b))
    if isinstance(mf, Sigmoid):
        return 1.0 / (1.0 + ca.exp(-mf.a * (x - mf.c)))
    raise NotCompilableError(
        f"the membership function {type(mf).__name__} has no symbolic form (the compiled "
        "loop and the C export know Gaussian, Triangular, Trapezoidal, GeneralizedBell "
        "and Sigmoid)"
    )


def and_symbolic(degrees: Sequence[Any], kind: TNorm) -> Any:
    """Reduce premise degrees with a t-norm, as :func:`~nimc_toolbox.fuzzy.fuzzy_and` does.

    Parameters
    ----------
    degrees : sequence of casadi.SX or casadi.MX
        One degree per input, in input order (1.0 for a don't-care clause).
    kind : TNorm
        The t-norm.

    Returns
    -------
    casadi.SX or casadi.MX
    """
    if kind is TNorm.MIN:
        out = degrees[0]
        for m in degrees[1:]:
            out = ca.fmin(out, m)
        return out
    if kind is TNorm.PRODUCT:
        out = degrees[0]
        for m in degrees[1:]:
            out = out * m
        return out
    total = degrees[0]
    for m in degrees[1:]:
        total = total + m
    return ca.fmax(0.0, total - float(len(degrees) - 1))


def reduce_symbolic(values: Sequence[Any], kind: TConorm | TNorm) -> Any:
    """Aggregate rule outputs with a t-conorm or a t-norm (eq 2.14), in the given order.

    Parameters
    ----------
    values : sequence of casadi.SX or casadi.MX
        The rules' implied memberships at one point of the output grid.
    kind : TConorm or TNorm
        The aggregation.

    Returns
    -------
    casadi.SX or casadi.MX
    """
    if isinstance(kind, TNorm):
        return and_symbolic(values, kind)
    if kind is TConorm.MAX:
        out = values[0]
        for m in values[1:]:
            out = ca.fmax(out, m)
        return out
    if kind is TConorm.ALGEBRAIC_SUM:
        prod = 1.0 - values[0]
        for m in values[1:]:
            prod = prod * (1.0 - m)
        return 1.0 - prod
    total = values[0]
    for m in values[1:]:
        total = total + m
    return ca.fmin(1.0, total)


def implication_symbolic(a: Any, b: float, kind: Implication) -> Any:
    """mu_{A -> B} from a premise degree and a consequent membership (eq 2.4-2.8).

    Parameters
    ----------
    a : casadi.SX or casadi.MX
        Degree of the premise, in [0, 1].
    b : float
        Membership of the consequent at one point of the output grid.
    kind : Implication
        The implication.

    Returns
    -------
    casadi.SX or casadi.MX or float
        The implied membership; for the conjunctive implications a consequent
        membership of 0 gives the float 0.0 and of 1 gives ``a`` itself (exact, since
        ``a`` lies in [0, 1]), which keeps the expression short.
    """
    b = float(b)
    if kind is Implication.MINI:
        return 0.0 if b == 0.0 else (a if b == 1.0 else ca.fmin(a, b))
    if kind is Implication.PRODUCT:
        return 0.0 if b == 0.0 else (a if b == 1.0 else a * b)
    if kind is Implication.MAX_MIN:
        return ca.fmax(ca.fmin(a, b), 1.0 - a)
    if kind is Implication.BOOLEAN:
        return ca.fmax(b, 1.0 - a)
    return ca.fmin(1.0, 1.0 - a + b)
