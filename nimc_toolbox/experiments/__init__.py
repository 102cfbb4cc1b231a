"""The dissertation's chapter-4 experiments: plant records, scenarios, reproduction, report.

Each plant of the reproduction is one :class:`PlantSpec` record (the dissertation's four
are registered on import; :func:`register_plant` adds another); :func:`reproduce` runs
every scenario with every controller and writes the report; :func:`sweep` maps where
controllers stay stable over a parameter grid or Monte Carlo samples, on Dask.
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
from .sweep import (
    KINDS,
    Fresh,
    SweepResult,
    check_sweep_folder,
    grid_points,
    load_sweep,
    plant_controllers,
    registered_controllers,
    sample_points,
    sweep,
)
from .sweep_plots import plot_sweep

__all__ = [
    "BOUND",
    "COMPARE_CONTROLLERS",
    "CONTROLLERS",
    "KINDS",
    "SETTINGS",
    "SITUATIONS",
    "TABLES",
    "Comparison",
    "ComparisonRow",
    "Fresh",
    "PlantSpec",
    "Reproduction",
    "Run",
    "Scenario",
    "SweepResult",
    "build_controller",
    "check_sweep_folder",
    "compare",
    "count_runs",
    "grid_points",
    "identify_for",
    "load_sweep",
    "plant_controllers",
    "plant_names",
    "plant_spec",
    "plot_sweep",
    "register_plant",
    "registered_controllers",
    "reproduce",
    "reproduce_runs",
    "sample_points",
    "scenario",
    "scenario_names",
    "setting_name",
    "shipped_tunings",
    "sweep",
    "tune_seed_baseline",
    "unregister_plant",
    "write_report",
    "write_shipped",
]
