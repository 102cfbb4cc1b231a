"""compare() on a plant with internal states: the inverses run on the internal model's state."""

import pytest

from nimc_toolbox import compare
from nimc_toolbox.exceptions import NonMinimumPhaseError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import van_de_vusse
from nimc_toolbox.references import square

TS = 0.02  # h


def test_compare_refuses_the_inverses_of_a_non_minimum_phase_plant_before_any_run():
    with pytest.raises(NonMinimumPhaseError, match="non-minimum-phase"):
        compare(
            van_de_vusse("low"),
            design_filter(TS, order=1),
            square(0.75, 0.95, 0.1),
            dt=TS / 50,
            t_final=0.1,
            controllers=("exact", "nmpc"),
            progress=False,
        )


@pytest.mark.slow
def test_compare_runs_every_nimc_on_a_state_space_plant():
    res = compare(
        van_de_vusse("high"),
        design_filter(TS, order=1),
        square(0.85, 1.15, 0.1),
        dt=TS / 50,
        t_final=0.2,
        controllers=("exact", "fuzzy", "adaptive", "nmpc"),
        drift={"k1": 55.0, "k2": 90.0},
        progress=False,
    )
    mse = {(r.plant, r.controller): r.mse[0] for r in res.rows}
    assert all(not r.diverged for r in res.rows)
    assert mse["nominal", "exact"] < 5e-6 and mse["nominal", "fuzzy"] < 5e-6
    assert mse["drifted", "adaptive"] < mse["drifted", "fuzzy"]


def test_sweep_controllers_of_a_state_space_plant():
    from nimc_toolbox.controllers import Structure
    from nimc_toolbox.exceptions import InvalidParameterError
    from nimc_toolbox.experiments import plant_controllers

    plant, F = van_de_vusse("high"), design_filter(TS, order=1)
    made = plant_controllers(plant, F, ["exact"])
    assert made["exact"]().structure is Structure.CLASSIC
    with pytest.raises(InvalidParameterError, match="identify_state"):
        plant_controllers(plant, F, ["fuzzy"])
