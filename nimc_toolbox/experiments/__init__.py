"""Experiments built on the toolbox, in three families that share only their report writing.

* :mod:`nimc_toolbox.experiments.reproduction`: the dissertation's chapter 4 (plant
  records, scenarios, :func:`reproduce`, the report);
* :mod:`nimc_toolbox.experiments.comparison`: :func:`compare`, every controller on a
  user's plant;
* :mod:`nimc_toolbox.experiments.sweeps`: :func:`sweep`, robustness maps on Dask.

Every public name of the three is also importable from here.
"""

from ._solver import NMPC_SOLVER, input_violation, solver_record
from .comparison import COMPARE_CONTROLLERS, Comparison, ComparisonRow, compare
from .reproduction import (
    BOUND,
    CONTROLLERS,
    NMPC_SETTINGS,
    SETTINGS,
    SITUATIONS,
    TABLES,
    PlantSpec,
    Reproduction,
    Run,
    Scenario,
    build_controller,
    count_runs,
    identify_for,
    plant_names,
    plant_spec,
    register_plant,
    reproduce,
    reproduce_runs,
    scenario,
    scenario_names,
    setting_name,
    shipped_tunings,
    tune_seed_baseline,
    unregister_plant,
    write_report,
    write_shipped,
)
from .sweeps import (
    KINDS,
    Fresh,
    SweepResult,
    check_sweep_folder,
    controller_summary,
    grid_points,
    load_sweep,
    plant_controllers,
    plot_sweep,
    registered_controllers,
    sample_points,
    sweep,
)

__all__ = [
    "BOUND",
    "COMPARE_CONTROLLERS",
    "CONTROLLERS",
    "KINDS",
    "NMPC_SETTINGS",
    "NMPC_SOLVER",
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
    "controller_summary",
    "count_runs",
    "grid_points",
    "identify_for",
    "input_violation",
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
    "solver_record",
    "sweep",
    "tune_seed_baseline",
    "unregister_plant",
    "write_report",
    "write_shipped",
]
