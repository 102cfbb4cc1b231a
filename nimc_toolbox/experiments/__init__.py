"""The dissertation's chapter-4 experiments: plant records, scenarios, reproduction, report.

Each plant of the reproduction is one :class:`PlantSpec` record (the dissertation's four
are registered on import; :func:`register_plant` adds another); :func:`reproduce` runs
every scenario with every controller and writes the report.
"""

from .baselines import tune_seed_baseline, write_shipped
from .builders import CONTROLLERS, build_controller, identify_for
from .compare import COMPARE_CONTROLLERS, Comparison, ComparisonRow, compare
from .pipeline import reproduce
from .report import write_report
from .reproduction import BOUND, Reproduction, Run, count_runs, reproduce_runs
from .scenarios import SETTINGS, SITUATIONS, Scenario, scenario, scenario_names, setting_name
from .specs import (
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
    "COMPARE_CONTROLLERS",
    "CONTROLLERS",
    "SETTINGS",
    "SITUATIONS",
    "TABLES",
    "Comparison",
    "ComparisonRow",
    "PlantSpec",
    "Reproduction",
    "Run",
    "Scenario",
    "build_controller",
    "compare",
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
