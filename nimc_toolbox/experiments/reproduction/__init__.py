"""The reproduction of the dissertation's chapter 4: plant records, scenarios, runs, report.

Each plant of the reproduction is one :class:`PlantSpec` record (the dissertation's four
are registered on import; :func:`register_plant` adds another); :func:`reproduce` runs
every scenario with every controller in both settings and writes the report
(:func:`write_report`). The tuned baselines it ships are ``tuned_baselines.json`` beside
this package (:func:`shipped_tunings`, rewritten by :func:`write_shipped`).
"""

from ._baselines import tune_seed_baseline, write_shipped
from ._builders import CONTROLLERS, build_controller, identify_for
from ._pipeline import reproduce
from ._report import write_report
from ._reproduction import (
    BOUND,
    NMPC_SETTINGS,
    Reproduction,
    Run,
    count_runs,
    reproduce_runs,
)
from ._scenarios import (
    SETTINGS,
    SITUATIONS,
    Scenario,
    scenario,
    scenario_names,
    setting_name,
)
from ._specs import (
    TABLES,
    PlantSpec,
    plant_names,
    plant_spec,
    register_plant,
    shipped_tunings,
    unregister_plant,
)

__all__ = [
    "BOUND",
    "CONTROLLERS",
    "NMPC_SETTINGS",
    "SETTINGS",
    "SITUATIONS",
    "TABLES",
    "PlantSpec",
    "Reproduction",
    "Run",
    "Scenario",
    "build_controller",
    "count_runs",
    "identify_for",
    "plant_names",
    "plant_spec",
    "register_plant",
    "reproduce",
    "reproduce_runs",
    "scenario",
    "scenario_names",
    "setting_name",
    "shipped_tunings",
    "tune_seed_baseline",
    "unregister_plant",
    "write_report",
    "write_shipped",
]
