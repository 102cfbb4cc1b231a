"""compare's argument checks and the settings it derives from them."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...controllers import FuzzyInverse
from ...design import IdentificationRecipe
from ...exceptions import InvalidParameterError
from ...plants import Plant, StateSpacePlant

__all__ = ["check_inverse", "identification_recipe", "noise_level"]


def check_inverse(inverse: Any, plant: Plant) -> None:
    """Refuse an inverse that is not a FuzzyInverse of the plant's order and outputs."""
    if not isinstance(inverse, FuzzyInverse):
        raise InvalidParameterError(f"inverse must be a FuzzyInverse, got {type(inverse).__name__}")
    if isinstance(plant, StateSpacePlant):
        raise InvalidParameterError(
            "inverse: a plant with internal states uses a state-space fuzzy inverse "
            "(identify_state); compare identifies it, give no inverse"
        )
    if inverse.order != plant.order or inverse.n_outputs != plant.n_outputs:
        raise InvalidParameterError(
            f"inverse has order {inverse.order} and {inverse.n_outputs} outputs, the plant "
            f"order {plant.order} and {plant.n_outputs} outputs"
        )


def noise_level(
    noise_sd: float | Sequence[float] | str | None, sensor_sd: np.ndarray | None, sensor: bool
) -> float | np.ndarray | None:
    """The ``noise_sd`` of compare: None, a level (checked by the NIMC), or "auto"'s."""
    if isinstance(noise_sd, str):
        if noise_sd != "auto":
            raise InvalidParameterError(
                f"noise_sd must be a number, one per output or 'auto', got {noise_sd!r}"
            )
        if not sensor or sensor_sd is None:
            raise InvalidParameterError(
                "noise_sd='auto' takes the sensor's level: give measurement_noise (an sd) "
                "or quantization"
            )
        return sensor_sd
    return noise_sd


def identification_recipe(
    recipe: IdentificationRecipe | None,
    dt: float,
    integrator: str,
    region: Sequence[tuple[float, float]] | None,
) -> IdentificationRecipe:
    """The identification recipe of :func:`compare`: the call's dt, integrator and region."""
    base = recipe if recipe is not None else IdentificationRecipe()
    changes: dict[str, Any] = {}
    if base.dt is None:
        changes["dt"] = dt
    if base.integrator == IdentificationRecipe().integrator:
        changes["integrator"] = integrator
    if base.region is None and region is not None:
        changes["region"] = tuple(region)
    return dataclasses.replace(base, **changes) if changes else base
