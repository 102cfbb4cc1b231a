"""Controllers of the reproduction built from their names: one place for the CLI and reproduce."""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

from ...controllers import NIMC, NMPC, PID, PIDFLC, Adaptation, AdaptationLaw, ExactInverse
from ...design import IdentificationRecipe, IdentificationResult, baseline, identify
from ...estimation import StateEstimator
from ...exceptions import InvalidParameterError
from .._solver import NMPC_SOLVER
from ._scenarios import SETTINGS, Scenario, setting_name
from ._specs import PlantSpec

__all__ = ["CONTROLLERS", "NMPC_SOLVER", "build_controller", "identify_for", "seed_units"]

CONTROLLERS = ("fuzzy", "adaptive", "exact", "pidflc", "pid", "nmpc")
"""The controllers of the reproduction (``"nmpc"`` only in the settings it is asked for,
:data:`~nimc_toolbox.experiments.reproduction._reproduction.NMPC_SETTINGS`)."""


def seed_units(adaptation: Adaptation | AdaptationLaw | None) -> Any:
    """The dissertation's reading of adaptation settings: thresholds in output units.

    ``Adaptation``'s thresholds are fractions of the operating span by default; the
    dissertation's (1e-3, 0.05) are output units, and its inverted pendulum (span 0.4)
    and robot (r span 0.6) would otherwise see other thresholds. Settings with a
    ``scale`` of their own and other laws pass through.

    Parameters
    ----------
    adaptation : Adaptation, AdaptationLaw or None

    Returns
    -------
    Adaptation, AdaptationLaw or None
        ``dataclasses.replace(adaptation, scale=1.0)`` for an ``Adaptation`` without a
        scale, else ``adaptation``.
    """
    if isinstance(adaptation, Adaptation) and adaptation.scale is None:
        return dataclasses.replace(adaptation, scale=1.0)
    return adaptation


def identify_for(
    spec: PlantSpec, setting: str, *, formulation: str | None = None, integrator: str | None = None
) -> IdentificationResult:
    """The fuzzy inverse of ``spec``'s design plant, identified in ``setting``.

    Parameters
    ----------
    spec : PlantSpec
        The plant's record; its first table's plant, its filter and its inverse
        structure are used.
    setting : {"dissertation", "realistic"}
        Gives the NIMC formulation and the plant integrator.
    formulation : str, optional
        Overrides the setting's formulation.
    integrator : str, optional
        Overrides the setting's integrator.

    Returns
    -------
    IdentificationResult
        As :func:`~nimc_toolbox.design.identify` returns it.

    Raises
    ------
    InvalidParameterError
        For an unknown setting, or if an identification run diverges.
    """
    form, integ = SETTINGS[setting_name(setting)]
    form, integ = formulation or form, integrator or integ
    return identify(
        spec.plant(spec.tables[0]),
        spec.filter,
        IdentificationRecipe.dissertation(formulation=form, integrator=integ),
        structure=spec.structure,
    )


def build_controller(
    kind: str,
    sc: Scenario,
    setting: str,
    identification: IdentificationResult | None = None,
    *,
    adaptation: Adaptation | AdaptationLaw | None = None,
    formulation: str | None = None,
    solver: str | None = None,
    estimator: StateEstimator | None = None,
) -> NIMC | PID | PIDFLC | NMPC:
    """A fresh controller of ``kind`` for scenario ``sc`` in ``setting``.

    Parameters
    ----------
    kind : {"fuzzy", "adaptive", "exact", "pidflc", "pid", "nmpc"}
    sc : Scenario
    setting : {"dissertation", "realistic"}
    identification : IdentificationResult, optional
        Needed by "fuzzy" and "adaptive" (:func:`identify_for`).
    adaptation : Adaptation or AdaptationLaw, optional
        For "adaptive" (default ``Adaptation()``), or to make "fuzzy"/"exact" adaptive.
    formulation : str, optional
        Override the setting's NIMC formulation.
    solver : {"sqp-rti", "ipopt"}, optional
        The NMPC's solver (default :data:`NMPC_SOLVER`).
    estimator : StateEstimator, optional
        The state estimator of the NIMC and the NMPC (default: their finite difference).

    Returns
    -------
    NIMC, PID, PIDFLC or NMPC
        ``"nmpc"``: :class:`~nimc_toolbox.controllers.NMPC` with the spec's filter and
        the Table 4.1 plant as its model (the same design knowledge as the exact
        inverse), horizon, grid and weights by the fairness rule.
    """
    form = formulation or SETTINGS[setting_name(setting)][0]
    spec = sc.spec
    if kind in ("fuzzy", "adaptive"):
        if identification is None:
            raise InvalidParameterError(f"controller {kind!r} needs identification=...")
        if kind == "adaptive" and adaptation is None:
            adaptation = Adaptation()
        inverse = copy.deepcopy(identification.inverse)
        return NIMC(
            spec.filter,
            inverse,
            formulation=form,
            adaptation=seed_units(adaptation),
            estimator=estimator,
        )
    if kind == "exact":
        return NIMC(
            spec.filter,
            ExactInverse(sc.identification_plant),
            formulation=form,
            adaptation=seed_units(adaptation),
            estimator=estimator,
        )
    if kind in ("pid", "pidflc"):
        gains: Any = spec.tuned.get(kind)
        if gains is None:
            raise InvalidParameterError(
                f"plant {spec.name!r} has no tuned {kind} gains; tune them with "
                "nimc_toolbox.design.tune_baseline and put them in PlantSpec.tuned"
            )
        return baseline(kind, sc.identification_plant, gains, spec.filter)
    if kind == "nmpc":
        if adaptation is not None:
            raise InvalidParameterError("the NMPC has no adaptive strategy (adaptation=...)")
        return NMPC(
            spec.filter, sc.identification_plant, solver=solver or NMPC_SOLVER, estimator=estimator
        )
    raise InvalidParameterError(f"controller must be one of {list(CONTROLLERS)}, got {kind!r}")
