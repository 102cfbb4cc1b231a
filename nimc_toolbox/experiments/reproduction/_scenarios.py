"""The chapter-4 scenarios: every registered plant x its parameter tables, in two settings.

A scenario fixes the plant parameters (Tables 4.1-4.3 for the dissertation's plants),
the filter of the plant's :class:`~nimc_toolbox.experiments.PlantSpec`, dt = 0.01 s, a
20 s standard square-wave reference (:mod:`nimc_toolbox.references`: between the ends
of each output's operating range, period 10 s) and the setting. The dissertation gives
no reference amplitude, period, horizon or sampling period: these are the toolbox's.

* ``"dissertation"``: the dissertation's formulation (eq 3.26) on this toolbox's reading
  of the dissertation's discretisation of the plant (backward differences,
  ``integrator="backward_difference"``; the dissertation does not say how it simulated): the
  reproduction setting, where eq 3.26's inverse is exact by construction;
* ``"realistic"``: the robust formulation under a zero-order hold with cvodes (the
  identification; the runs use ``"rk_checked"``, RK4 checked against cvodes, which
  compiles: :data:`~nimc_toolbox.experiments.reproduction._reproduction.RUN_INTEGRATORS`).

The controller is always designed on the spec's first table (Table 4.1, §4.5.2-4.5.3).
Scenarios are named ``"<table>/<plant>"``, e.g. ``"4.3/inverted_pendulum"``.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...exceptions import InvalidParameterError
from ...plants import Plant
from ._specs import TABLES, PlantSpec, plant_names, plant_spec

__all__ = [
    "SETTINGS",
    "SITUATIONS",
    "TABLES",
    "Scenario",
    "scenario",
    "scenario_names",
    "setting_name",
]

SETTINGS = {
    "dissertation": ("dissertation", "backward_difference"),
    "realistic": ("robust", "cvodes"),
}
"""setting -> (NIMC formulation, plant integrator)."""

SITUATIONS = {
    "4.1": "fuzzy models are the approximated models of the model inverses",
    "4.2": "fuzzy models are not the perfect models of the model inverses",
    "4.3": "the modelling mismatch of the fuzzy controller results in instability",
}
"""table -> the situation chapter 4 studies with it (its words)."""


def setting_name(name: str) -> str:
    """The setting's name, checked against :data:`SETTINGS`."""
    if name not in SETTINGS:
        raise InvalidParameterError(f"setting must be one of {list(SETTINGS)}, got {name!r}")
    return name


@dataclass(frozen=True)
class Scenario:
    """One run of the reproduction: a registered plant, a table and the run settings.

    Attributes
    ----------
    plant_name : str
        A registered plant (:func:`~nimc_toolbox.experiments.plant_names`).
    table : str
        One of the plant spec's tables.
    dt : float, default 0.01
    t_final : float, default 20.0
    reference : str, default "square"
    """

    plant_name: str
    table: str
    dt: float = 0.01
    t_final: float = 20.0
    reference: str = "square"

    def __post_init__(self) -> None:
        if self.plant_name not in plant_names():
            raise InvalidParameterError(
                f"unknown plant {self.plant_name!r}; choose from {plant_names()}"
            )
        if self.table not in self.spec.tables:
            raise InvalidParameterError(
                f"unknown table {self.table!r}; choose from {self.spec.tables}"
            )

    @property
    def spec(self) -> PlantSpec:
        """The plant's record."""
        return plant_spec(self.plant_name)

    @property
    def name(self) -> str:
        """``"<table>/<plant>"``."""
        return f"{self.table}/{self.plant_name}"

    @property
    def plant(self) -> Plant:
        """The simulated plant (the table's parameters)."""
        return self.spec.plant(self.table)

    @property
    def identification_plant(self) -> Plant:
        """The plant the controllers are designed on (the spec's first table)."""
        return self.spec.plant(self.spec.tables[0])

    @property
    def parameters(self) -> dict[str, float]:
        """The parameter values that define the table (default all of the plant's)."""
        given = self.spec.table_parameters.get(self.table)
        return dict(given) if given is not None else dict(self.plant.values)


def scenario_names() -> list[str]:
    """Every scenario name, table by table."""
    return [f"{t}/{p}" for t in TABLES for p in plant_names() if t in plant_spec(p).tables] + [
        f"{t}/{p}" for p in plant_names() for t in plant_spec(p).tables if t not in TABLES
    ]


def scenario(name: str, **overrides: float) -> Scenario:
    """A scenario by name (``"4.2/pendulum"``)."""
    try:
        table, plant = name.split("/")
    except ValueError:
        raise InvalidParameterError(
            f"scenario names look like '4.2/pendulum'; got {name!r}; known: {scenario_names()}"
        ) from None
    return Scenario(plant, table, **overrides)
