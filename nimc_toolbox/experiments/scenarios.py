"""The seed's chapter-4 scenarios: four plants x three situations, in two settings.

A scenario fixes the plant parameters (Tables 4.1-4.3), the filter (eq 4.3, §4.4,
``rule="seed"``), dt = 0.01 s, a 20 s standard square-wave reference
(:mod:`nimc_toolbox.references`) and the setting:

* ``"seed"``: the seed's formulation (eq 3.26) on the seed's discretisation of the
  plant (``integrator="seed"``): the reproduction setting, where the seed's inverse is
  exact;
* ``"realistic"``: the robust formulation under a zero-order hold with cvodes.

The controller is always identified on the Table 4.1 plant (§4.5.2-4.5.3). Scenarios
are named ``"<table>/<plant>"``, e.g. ``"4.3/inverted_pendulum"``.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..exceptions import InvalidParameterError
from ..plants import SEED_PARAMETERS, Plant, seed_plant

__all__ = ["PLANTS", "SETTINGS", "TABLES", "Scenario", "scenario", "scenario_names"]

PLANTS = ("inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot")
TABLES = ("4.1", "4.2", "4.3")
SETTINGS = {"seed": ("seed", "seed"), "realistic": ("robust", "cvodes")}
"""setting -> (NIMC formulation, plant integrator)."""

SITUATIONS = {
    "4.1": "fuzzy models are the approximated models of the model inverses",
    "4.2": "fuzzy models are not the perfect models of the model inverses",
    "4.3": "the modelling mismatch of the fuzzy controller results in instability",
}

# the dissertation's printed MSEs (non-adaptive, adaptive); robot: (theta, r) pairs
SEED_MSE = {
    ("4.1", "inverted_pendulum"): (0.0013, 0.00085),
    ("4.1", "pendulum"): (0.00095, 0.00023),
    ("4.1", "van_der_pol"): (0.0036, 0.0021),
    ("4.1", "cylindrical_robot"): ((None, None), (0.0030, 0.0162)),
    ("4.2", "inverted_pendulum"): (0.0104, 0.0037),
    ("4.2", "pendulum"): (0.0189, 0.0014),
    ("4.2", "van_der_pol"): (0.0247, 0.0095),
    ("4.2", "cylindrical_robot"): ((0.015, 0.0169), (0.0051, 0.0044)),
    ("4.3", "inverted_pendulum"): (None, 0.0023),
    ("4.3", "pendulum"): (None, 0.0009),
    ("4.3", "van_der_pol"): (None, 0.0218),
    ("4.3", "cylindrical_robot"): ((None, None), (0.0024, 0.0049)),
}
"""Tables 4.1-4.3 as printed ("-": unstable). Table 4.1's robot row is ambiguous in the
text (one value per channel); it is read as the adaptive column."""

SEED_TRANSIENT = {
    "inverted_pendulum": 1.0,
    "pendulum": 3.0,
    "van_der_pol": 4.0,
    "cylindrical_robot": 2.0,
}
"""§4.5.2: transient deviation of y from y_d in Table 4.2, non-adaptive, percent."""


@dataclass(frozen=True)
class Scenario:
    """One of the seed's runs."""

    plant_name: str
    table: str
    dt: float = 0.01
    t_final: float = 20.0
    reference: str = "square"

    def __post_init__(self) -> None:
        if self.plant_name not in PLANTS:
            raise InvalidParameterError(f"unknown plant {self.plant_name!r}; choose from {PLANTS}")
        if self.table not in TABLES:
            raise InvalidParameterError(f"unknown table {self.table!r}; choose from {TABLES}")

    @property
    def name(self) -> str:
        return f"{self.table}/{self.plant_name}"

    @property
    def plant(self) -> Plant:
        """The simulated plant (the table's parameters)."""
        return seed_plant(self.plant_name, self.table)

    @property
    def identification_plant(self) -> Plant:
        """The plant the controller is designed on (Table 4.1)."""
        return seed_plant(self.plant_name, "4.1")

    @property
    def parameters(self) -> dict[str, float]:
        return dict(SEED_PARAMETERS[self.plant_name][self.table])


def scenario_names() -> list[str]:
    """Every scenario name, table by table."""
    return [f"{t}/{p}" for t in TABLES for p in PLANTS]


def scenario(name: str, **overrides: float) -> Scenario:
    """A scenario by name (``"4.2/pendulum"``), or by plant and table separately."""
    try:
        table, plant = name.split("/")
    except ValueError:
        raise InvalidParameterError(
            f"scenario names look like '4.2/pendulum'; got {name!r}; known: {scenario_names()}"
        ) from None
    return Scenario(plant, table, **overrides)
