"""Controller factories for a sweep: fresh copies of controllers designed on the nominal plant.

:class:`Fresh` deep-copies a prototype for each run; :func:`plant_controllers` designs
the NIMC, baseline and NMPC controllers on any plant, :func:`registered_controllers` the
reproduction's on a dissertation plant. Both return :class:`DesignedControllers`, which
carries the filter the sweep takes its default time scales from.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ...controllers import (
    NIMC,
    NMPC,
    ExactInverse,
    SupervisedStrategy,
    checked_u_limit,
)
from ...design import IdentificationRecipe, baseline, identify, tune_baseline
from ...exceptions import InvalidParameterError
from ...filters import FilterSpec, run_scales
from ...plants import Plant, StateSpacePlant
from .._solver import NMPC_SOLVER
from ..reproduction import Scenario, build_controller, identify_for, plant_spec

__all__ = ["KINDS", "DesignedControllers", "Fresh", "plant_controllers", "registered_controllers"]

KINDS = ("exact", "fuzzy", "adaptive", "pidflc")
"""The NIMC and FLC controllers a map compares by default."""


@dataclass(frozen=True)
class Fresh:
    """A picklable controller factory: a deep copy of ``prototype`` for every run.

    Attributes
    ----------
    prototype : Controller
        E.g. ``NIMC(F, identification.inverse, adaptation=Adaptation())``; it is never
        run itself (a sweep ships a pickled copy of it to each task anyway).
    """

    prototype: Any

    def __call__(self) -> Any:
        """A fresh controller."""
        return copy.deepcopy(self.prototype)


class DesignedControllers(dict):
    """Controller factories by name, with the reference filter they were designed on.

    What :func:`plant_controllers` and :func:`registered_controllers` return: a plain
    ``dict`` of :class:`Fresh` factories that also carries ``filter``, from which
    :func:`sweep` takes its default dt, horizon and reference period
    (:func:`~nimc_toolbox.filters.run_scales`).

    Parameters
    ----------
    factories : mapping of str to callable
        Name -> factory.
    filter : FilterSpec
        The reference filter F every controller was designed with.
    """

    def __init__(self, factories: Mapping[str, Callable[[], Any]], filter: FilterSpec) -> None:
        super().__init__(factories)
        self.filter = filter


def registered_controllers(
    name: str,
    kinds: Sequence[str] = KINDS,
    *,
    setting: str = "realistic",
    progress: Callable[[str], None] | None = None,
) -> DesignedControllers:
    """The reproduction's controllers of a registered plant, as sweep factories.

    The controllers are those of ``nimc reproduce`` (:func:`build_controller`), designed
    on the plant's first table (Table 4.1); "fuzzy" and "adaptive" share one fuzzy
    inverse, identified here once (:func:`identify_for`).

    Parameters
    ----------
    name : str
        A registered plant (:func:`~nimc_toolbox.experiments.plant_names`).
    kinds : sequence of str
        Among ``"exact"``, ``"fuzzy"``, ``"adaptive"``, ``"pidflc"``, ``"pid"``,
        ``"nmpc"`` (the Table 4.1 plant as its model, the fairness rule, solver
        :data:`~nimc_toolbox.experiments.reproduction._builders.NMPC_SOLVER`).
    setting : {"realistic", "dissertation"}
    progress : callable, optional
        Told ``progress("identifying ...")`` before the identification.

    Returns
    -------
    DesignedControllers
        A dict of :class:`Fresh` factories carrying the plant's filter.
    """
    spec = plant_spec(name)
    sc = Scenario(name, spec.tables[0])
    ident = None
    if {"fuzzy", "adaptive"} & set(kinds):
        if progress is not None:
            progress(f"identifying the fuzzy inverse of {name} (table {spec.tables[0]})")
        ident = identify_for(spec, setting)
    return DesignedControllers(
        {k: Fresh(build_controller(k, sc, setting, ident)) for k in kinds}, spec.filter
    )


def plant_controllers(
    plant: Plant,
    filter: FilterSpec,
    kinds: Sequence[str] = KINDS,
    *,
    reference: Any = "square",
    structure: list | None = None,
    tuned: Mapping[str, Mapping[str, list[float]]] | None = None,
    integrator: str = "rk_checked",
    nmpc_solver: str = NMPC_SOLVER,
    progress: Callable[[str], None] | None = None,
    dt: float | None = None,
    recipe: IdentificationRecipe | None = None,
    u_limit: float | str | Sequence[Any] | None = None,
    noise_sd: float | Sequence[float] | None = None,
) -> DesignedControllers:
    """NIMC, baseline and NMPC controllers designed on ``plant``, as sweep factories.

    Parameters
    ----------
    plant : Plant
        The nominal plant every controller is designed on.
    filter : control.TransferFunction or sequence of them
        The reference filter F.
    kinds : sequence of str
        ``"exact"`` (NIMC with the exact inverse of ``plant``), ``"fuzzy"`` (NIMC with a
        fuzzy inverse identified on ``plant``), ``"adaptive"`` (the same with
        ``Adaptation()``), ``"pidflc"``, ``"pid"`` (with the gains in ``tuned``, else
        tuned here by :func:`~nimc_toolbox.design.tune_baseline` on ``reference``:
        minutes per controller), ``"nmpc"`` (:class:`~nimc_toolbox.controllers.NMPC`
        with ``plant`` as its model, the fairness rule, solver ``nmpc_solver``).
    reference : str, array or callable
        The reference a baseline is tuned on.
    structure : list of lists of (channel, level), optional
        The fuzzy inverse's inputs (:func:`~nimc_toolbox.design.identify`).
    tuned : mapping, optional
        Baseline kind -> per-channel gains.
    integrator : str, default "rk_checked"
        The identification runs' integrator (RK4 checked against CVODES, compiled; see
        :func:`~nimc_toolbox.simulate`).
    nmpc_solver : {"sqp-rti", "ipopt"}, default ``NMPC_SOLVER``
    progress : callable, optional
        Told what is being designed.
    dt : float, optional
        The sweep's sampling period: the identification's and the tuning's (default:
        the recipe's own, else the filter's time scale,
        :func:`~nimc_toolbox.filters.run_scales`, the dt :func:`sweep` runs at by
        default).
    recipe : IdentificationRecipe, optional
        The identification's settings (its ``dt`` and ``integrator``, when unset, are
        this call's).
    u_limit : float, str or sequence of (low, high), optional
        The actuator's limits for every controller, its identification and its tuning,
        as :func:`~nimc_toolbox.experiments.compare` takes them (``"0:5"``,
        ``[(0, 5)]``; a one-sided pump cannot be written as one magnitude).
    noise_sd : float or sequence of float, optional
        The sensor's noise sd per output the NIMCs are designed for
        (``NIMC(noise_sd=)``, docs/sensors.md; a sweep's ``noise_sd`` axis varies the
        sensor the runs see, not this). None: the noise-free settings.

    Returns
    -------
    DesignedControllers
        A dict of :class:`Fresh` factories carrying ``filter`` (:func:`sweep` takes
        its default time scales from it).
    """
    u_limit = checked_u_limit(u_limit, len(plant.inputs))  # before any design
    dt = run_scales(filter, plant.n_outputs).dt if dt is None else dt
    lim = {} if u_limit is None else {"u_limit": u_limit}
    sensed = {} if noise_sd is None else {"noise_sd": noise_sd}  # the NIMCs only
    out: dict[str, Fresh] = {}
    inverse = None
    for kind in kinds:
        if kind == "exact" and isinstance(plant, StateSpacePlant):  # on the model's state
            out[kind] = Fresh(
                NIMC(filter, ExactInverse(plant), structure="classic", model=plant, **lim, **sensed)
            )
        elif kind == "exact":
            out[kind] = Fresh(NIMC(filter, ExactInverse(plant), **lim, **sensed))
        elif kind in ("fuzzy", "adaptive") and isinstance(plant, StateSpacePlant):
            raise InvalidParameterError(
                f"{plant.name!r} is a state-space plant: identify its learned inverse with "
                "design.identify_state(plant, filter, dt=...) (dt in the plant's time unit) "
                "and pass NIMC(filter, result.inverse, structure='classic', model=plant) "
                "as a controller"
            )
        elif kind in ("fuzzy", "adaptive"):
            if inverse is None:
                if progress is not None:
                    progress(f"identifying the fuzzy inverse of {plant.name}")
                base = recipe if recipe is not None else IdentificationRecipe()
                base = dataclasses.replace(
                    base,
                    integrator=integrator if recipe is None else base.integrator,
                    dt=base.dt if base.dt is not None else dt,
                )
                inverse = identify(plant, filter, base, structure=structure, **lim).inverse
            adaptation = SupervisedStrategy() if kind == "adaptive" else None
            out[kind] = Fresh(NIMC(filter, inverse, adaptation=adaptation, **lim, **sensed))
        elif kind in ("pidflc", "pid"):
            gains = (tuned or {}).get(kind)
            if gains is None:
                if progress is not None:
                    progress(f"tuning the {kind} baseline on {plant.name}")
                gains = tune_baseline(kind, plant, filter, reference, dt=dt, **lim).gains
            out[kind] = Fresh(baseline(kind, plant, dict(gains), filter, **lim))
        elif kind == "nmpc":
            out[kind] = Fresh(NMPC(filter, plant, solver=nmpc_solver, **lim))
        else:
            raise InvalidParameterError(
                f"controller kinds are exact, fuzzy, adaptive, pidflc, pid, nmpc; got {kind!r}"
            )
    return DesignedControllers(out, filter)
