"""The reproduction of the dissertation's chapter 4: plant records, scenarios, runs, report.

Each plant of the reproduction is one :class:`PlantSpec` record (the dissertation's four
are registered on import; :func:`register_plant` adds another); :func:`reproduce` runs
every scenario with every controller in both settings and writes the report
(:func:`write_report`). The tuned baselines it ships are ``tuned_baselines.json`` beside
this package (:func:`shipped_tunings`, rewritten by :func:`write_shipped`).
"""

from ._baselines import tune_seed_baseline, write_shipped
from ._builders import CONTROLLERS, build_controller, identify_for, seed_units
from ._claims import Claim, MSERatio, check_claims, mse_ratios
from ._digest import trajectory_digest
from ._magnitude_search import SearchCase, magnitude_search
from ._outcome import run_outcome
from ._pipeline import default_processes, reproduce
from ._readme_blocks import readme_blocks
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
    "Claim",
    "MSERatio",
    "PlantSpec",
    "Reproduction",
    "Run",
    "Scenario",
    "SearchCase",
    "build_controller",
    "check_claims",
    "count_runs",
    "default_processes",
    "identify_for",
    "magnitude_search",
    "mse_ratios",
    "plant_names",
    "plant_spec",
    "readme_blocks",
    "register_plant",
    "reproduce",
    "reproduce_runs",
    "run_outcome",
    "scenario",
    "scenario_names",
    "seed_units",
    "setting_name",
    "shipped_tunings",
    "trajectory_digest",
    "tune_seed_baseline",
    "unregister_plant",
    "write_report",
    "write_shipped",
]
