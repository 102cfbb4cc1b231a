"""compare's learned inverse: identified on the plant (or given), and what it records."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

from ...design import IdentificationRecipe, identify, identify_state
from ...exceptions import (
    IdentificationError,
    IntegrationError,
    NoEquilibriumError,
    NotInvertibleError,
    NumericalError,
)
from ...filters import FilterSpec
from ...plants import Plant, StateSpacePlant

__all__ = ["IDENTIFICATION_FAILURES", "FailedDesign", "learned_inverse"]

IDENTIFICATION_FAILURES = (
    IdentificationError,
    IntegrationError,
    NoEquilibriumError,
    NotInvertibleError,
    NumericalError,
)
"""What an identification raises when the plant, not the call, is the reason: compare
marks the learned rows failed and keeps the others (a bad argument still raises)."""


@dataclass(frozen=True)
class FailedDesign:
    """What the learned rows get when their inverse could not be made (picklable).

    Attributes
    ----------
    why : str
        E.g. "identification failed: NotInvertibleError: ...".
    """

    why: str


def learned_inverse(
    plant: Plant,
    filter: FilterSpec,
    inverse: Any,
    recipe: IdentificationRecipe,
    *,
    dt: float,
    integrator: str,
    u_limit: Any,
) -> tuple[Any, dict[str, Any]]:
    """The fuzzy inverse of compare's learned rows, and the design record it leaves.

    Parameters
    ----------
    plant : Plant
        The nominal plant (a :class:`~nimc_toolbox.plants.StateSpacePlant` is identified
        on its model's state, :func:`~nimc_toolbox.design.identify_state`).
    filter : FilterSpec
    inverse : FuzzyInverse or None
        Learned elsewhere: used as it is (a copy), nothing identified.
    recipe : IdentificationRecipe
        The identification's settings (compare's dt, integrator and region in it).
    dt : float
        The state-space identification's sampling period.
    integrator : str
        The state-space identification's integrator.
    u_limit : optional
        The input limit the inverse is identified under.

    Returns
    -------
    (inverse, dict)
        The inverse for the rows, and ``design["identification"]``.

    Raises
    ------
    NimcError
        Whatever the identification raises (compare turns
        :data:`IDENTIFICATION_FAILURES` into failed rows).
    """
    if inverse is not None:  # learned elsewhere: nothing to identify
        return copy.deepcopy(inverse), {"given": True, "rules": inverse.n_rules}
    if isinstance(plant, StateSpacePlant):  # u = C(x, w) on the model's state
        state = identify_state(plant, filter, dt=dt, integrator=integrator)
        return state.inverse, {
            "samples": int(state.inputs.shape[0]),
            "rules": state.inverse.fuzzy.n_rules,
            "relative_fit_rms": state.relative_rms,
        }
    ident = identify(plant, filter, recipe, u_limit=u_limit)
    val = ident.validation
    return ident.inverse, {
        "samples": int(ident.targets.shape[0]),
        "rules": ident.inverse.n_rules,
        "relative_fit_rms": ident.relative_fit_rms,
        "cond": ident.cond,
        "region": ident.region,
        "dt": ident.dt,
        "hold": ident.hold,
        "covered": [c.covered for c in ident.coverage],
        "validation_nmse": None if val is None else val.nmse,
        "validation_exact_nmse": None if val is None else val.exact_nmse,
        "validation_passed": None if val is None else val.passed,
        "attempts": list(ident.attempts),
        "notes": list(ident.notes),
    }
