"""The fuzzy inverse with its numbers as an input: one function per rule-base shape.

:meth:`FuzzyInverse.casadi_function <nimc_toolbox.controllers.FuzzyInverse.casadi_function>`
writes every model's normalisation, centres, widths and rule weights theta into its
graph as constants, so each new fuzzy inverse (another identification, a tuner's
candidate, an inverse refitted on other data) built its own function and had its
instructions walked by :func:`~nimc_toolbox.controllers.lift_constants` (about 12 µs an
instruction; hundreds of instructions for 125 rules). :func:`fuzzy_inverse_block`
gives the NIMC's compiled step the inverse as a
:class:`~nimc_toolbox.filters.NumberedBlock`: one template per *shape* (q, n, the
structure, each model's inputs and memberships per input),

    fuzzy_inverse_p(D, c) -> (u, fault)
    c = per model: scale (n_in), offset (n_in), centres (n_in x m, row by row),
        sigma (n_in), theta (m ** n_in)

with the operations of :meth:`FBFRegressor.predict_symbolic
<nimc_toolbox.fuzzy.FBFRegressor.predict_symbolic>` (``_scaled_symbolic`` and
:func:`~nimc_toolbox.fuzzy.fbf_expansion_symbolic`) in their order, the numbers
read from c. The constant form folds the same numbers into the same operations (a
weight of 0 or a scale of 1 drops an exact no-op), so the two agree bit for bit on
finite inputs (``tests/controllers/test_inverse_template.py``); the constant form is
built only where it is asked for.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np

from ..filters import NumberedBlock
from ..fuzzy import FBFRegressor, fbf_expansion_symbolic

__all__ = ["fuzzy_inverse_block"]

CACHE_SIZE = 32
"""Shapes kept (the oldest dropped first)."""

_TEMPLATES: dict[tuple, ca.Function] = {}


def _standard(model: Any) -> bool:
    """Whether ``model`` is a plain FBFRegressor (the template's maths is its own)."""
    return type(model) is FBFRegressor


def _model_numbers(model: FBFRegressor) -> np.ndarray:
    """One model's slice of c (see the module docstring)."""
    parts = [
        np.asarray(model.scale_, dtype=float).ravel(),
        np.asarray(model.offset_, dtype=float).ravel(),
        np.asarray(model.centres_, dtype=float).ravel(),
        np.full(int(model.n_features_in_), float(model.sigma_)),  # its widths, per input
        np.asarray(model.theta_, dtype=float).ravel(),
    ]
    return np.concatenate(parts)


def _predict(x: list[Any], c: Any, n_in: int, m: int) -> tuple[Any, int]:
    """The FBF expansion at ``x`` with its numbers from ``c`` (predict_symbolic's order)."""
    pos = 0
    scale = [c[pos + i] for i in range(n_in)]
    pos += n_in
    offset = [c[pos + i] for i in range(n_in)]
    pos += n_in
    centres = [[c[pos + i * m + k] for k in range(m)] for i in range(n_in)]
    pos += n_in * m
    sigma = [c[pos + i] for i in range(n_in)]
    pos += n_in
    theta = [c[pos + k] for k in range(m**n_in)]
    pos += m**n_in
    z = [x[i] * scale[i] + offset[i] for i in range(n_in)]
    return fbf_expansion_symbolic(z, centres, sigma, theta), pos


def _template(q: int, n: int, structure: tuple, shapes: tuple) -> ca.Function:
    """``fuzzy_inverse_p(D, c)`` for one shape (built once)."""
    key = (q, n, structure, shapes)
    hit = _TEMPLATES.get(key)
    if hit is not None:
        return hit
    D = ca.SX.sym("D", q, n + 1)
    size = sum(2 * k + k * m + k + m**k for k, m in shapes)
    c = ca.SX.sym("c", size)
    outs, pos = [], 0
    for s, (n_in, m) in zip(structure, shapes, strict=True):
        x = ca.vertcat(*[D[j, i] for j, i in s])
        u_k, used = _predict([x[i] for i in range(n_in)], c[pos:], n_in, m)
        outs.append(u_k)
        pos += used
    u = ca.vertcat(*outs)
    bad = ca.logic_not(ca.fabs(u[0]) < ca.inf)
    for j in range(1, q):
        bad = ca.logic_or(bad, ca.logic_not(ca.fabs(u[j]) < ca.inf))
    fn = ca.Function(
        "fuzzy_inverse_p", [D, c], [u, ca.if_else(bad, 1, 0)], ["D", "c"], ["u", "fault"]
    )
    if len(_TEMPLATES) >= CACHE_SIZE:
        _TEMPLATES.pop(next(iter(_TEMPLATES)))
    _TEMPLATES[key] = fn
    return fn


def fuzzy_inverse_block(
    models: Sequence[Any],
    q: int,
    n: int,
    structure: Sequence[Sequence[tuple[int, int]]],
    constant: Callable[[], ca.Function],
) -> NumberedBlock | None:
    """The fuzzy inverse as a :class:`~nimc_toolbox.filters.NumberedBlock`, or None.

    Parameters
    ----------
    models : sequence of FBFRegressor
        The fitted models, one per plant input.
    q, n : int
        Outputs and order of the plant.
    structure : sequence of sequences of (channel, level)
        The D entries each model takes.
    constant : callable
        ``constant() -> casadi.Function``: the constant form (``casadi_function``).

    Returns
    -------
    NumberedBlock or None
        None where a model is not a plain :class:`~nimc_toolbox.fuzzy.FBFRegressor`
        (its symbolic prediction may be another's) or is not fitted.
    """
    if not all(_standard(mdl) and hasattr(mdl, "theta_") for mdl in models):
        return None
    shapes = tuple((int(mdl.n_features_in_), int(np.shape(mdl.centres_)[1])) for mdl in models)
    frozen = tuple(tuple((int(j), int(i)) for j, i in s) for s in structure)
    template = _template(int(q), int(n), frozen, shapes)
    numbers = np.concatenate([_model_numbers(mdl) for mdl in models])
    return NumberedBlock(template, numbers, constant)
