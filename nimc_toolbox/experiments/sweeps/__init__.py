"""Robustness maps: :func:`sweep` runs controllers over a parameter grid or samples on Dask.

A sweep resumes exactly where an interrupted one stopped (its folder holds the grid and
every finished run); :func:`load_sweep` reads one back and :func:`plot_sweep` draws its
maps.
"""

from ._factories import KINDS, DesignedControllers, Fresh, plant_controllers, registered_controllers
from ._plots import plot_sweep
from ._report import controller_summary
from ._sweep import (
    UNSCALED_DT,
    UNSCALED_T_FINAL,
    SweepResult,
    check_sweep_folder,
    grid_points,
    load_sweep,
    sample_points,
    sweep,
)

__all__ = [
    "KINDS",
    "UNSCALED_DT",
    "UNSCALED_T_FINAL",
    "DesignedControllers",
    "Fresh",
    "SweepResult",
    "check_sweep_folder",
    "controller_summary",
    "grid_points",
    "load_sweep",
    "plant_controllers",
    "plot_sweep",
    "registered_controllers",
    "sample_points",
    "sweep",
]
