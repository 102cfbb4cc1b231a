"""The affine exact inverse with its numbers as an input: one function per plant structure.

:meth:`ExactInverse.casadi_function <nimc_toolbox.controllers.ExactInverse.casadi_function>`
of a plant affine in u is ``exact_inverse(D) -> (u, fault)`` with the plant's
parameters, the authority threshold and the scale as constants, so an inverse built on
another parameter value used to build its own function and have its instructions
walked again by :func:`~nimc_toolbox.controllers.lift_constants` (about 1.7 ms a run on
the README's tank). :func:`affine_inverse_function` builds once per plant *structure*
(found by the residual expression :meth:`Plant.with_parameters
<nimc_toolbox.plants.Plant.with_parameters>` copies share, then by its instructions and
constants: plants built apart by one factory share it too) the template

    exact_inverse_p(D, c) -> (u, fault)      c = (p, threshold[, scale])

and gives each inverse its constant form as that template called on its numbers, with
the template registered as its lifted form
(:func:`~nimc_toolbox.controllers._lift.register_lifted`), or, for the NIMC's compiled
step (:func:`affine_inverse_block`), the template and its numbers with nothing built.
A run with a new inverse of the same plant then finds the composed step, its loop and
its JIT library. The template performs the constant form's operations on the same
values (the constant form is the template's graph with c substituted), so the two agree
bit for bit (``tests/controllers/test_inverse_template.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from ..filters import NumberedBlock
from ._lift import canonical, register_lifted

__all__ = ["affine_inverse_block", "affine_inverse_function"]

CACHE_SIZE = 32
"""Plant structures kept (the oldest dropped first)."""

_TEMPLATES: dict[tuple, tuple[Any, ca.Function, ca.SX]] = {}


def _template(plant: Any, phi: Any, scaled: bool) -> tuple[ca.Function, ca.SX]:
    """``exact_inverse_p(D, c)`` for ``plant``'s structure and its D (built once)."""
    expr = plant.residual_expression
    key = (id(expr), scaled)
    hit = _TEMPLATES.get(key)
    if hit is not None and hit[0] is expr:
        return hit[1], hit[2]
    q, n, n_p = plant.n_outputs, plant.order, int(np.size(plant.p))
    D = ca.SX.sym("D", q, n + 1)
    c = ca.SX.sym("c", n_p + 1 + int(scaled))
    u, authority = phi.function(ca.vec(D), c[:n_p])
    bad = ca.logic_not(authority >= c[n_p])
    if scaled:
        u = u * c[n_p + 1]
    for j in range(q):
        bad = ca.logic_or(bad, ca.logic_not(ca.fabs(u[j]) < ca.inf))
    fn = ca.Function(
        "exact_inverse_p", [D, c], [u, ca.if_else(bad, 1, 0)], ["D", "c"], ["u", "fault"]
    )
    fn = canonical(fn)  # plants built apart with the same residual: one template
    D = fn.sx_in(0)
    if len(_TEMPLATES) >= CACHE_SIZE:
        _TEMPLATES.pop(next(iter(_TEMPLATES)))
    _TEMPLATES[key] = (expr, fn, D)  # the expression kept: its id stays its own
    return fn, D


def affine_inverse_function(plant: Any, phi: Any, threshold: float, scale: float) -> ca.Function:
    """The affine inverse's ``exact_inverse(D) -> (u, fault)``, lifted form registered.

    Parameters
    ----------
    plant : Plant
        The model the inverse is derived from.
    phi : PlantInverse
        Its affine inverse (``phi.function(d, p) -> (u, authority)``).
    threshold : float
        The authority below which the inverse faults.
    scale : float
        The factor on u (1.0: none).

    Returns
    -------
    casadi.Function
        The constant form (``D`` of shape (q, n + 1) -> u (q,), fault).
    """
    scaled = scale != 1.0
    template, D = _template(plant, phi, scaled)
    numbers = _numbers(plant, threshold, scale)
    u, fault = template(D, ca.DM(numbers))
    fn = ca.Function("exact_inverse", [D], [u, fault], ["D"], ["u", "fault"])
    register_lifted(fn, template, numbers)
    return fn


def _numbers(plant: Any, threshold: float, scale: float) -> np.ndarray:
    """The template's numbers c = (p, threshold[, scale])."""
    tail = [float(scale)] if scale != 1.0 else []
    return np.concatenate([np.asarray(plant.p, dtype=float).ravel(), [float(threshold)], tail])


def affine_inverse_block(
    plant: Any, phi: Any, threshold: float, scale: float, constant: Callable[[], ca.Function]
) -> NumberedBlock:
    """The affine inverse as a :class:`~nimc_toolbox.filters.NumberedBlock` (nothing built).

    The NIMC's compiled step takes it: its structure is the template's, its numbers
    (p, threshold[, scale]) a slice of the step's c; ``constant`` (the inverse's
    ``casadi_function``) is called only where the constant form is asked for.

    Parameters
    ----------
    plant, phi, threshold, scale
        As :func:`affine_inverse_function`.
    constant : callable
        ``constant() -> casadi.Function``: the constant form.

    Returns
    -------
    NumberedBlock
    """
    template, _ = _template(plant, phi, scale != 1.0)
    return NumberedBlock(template, _numbers(plant, threshold, scale), constant)
