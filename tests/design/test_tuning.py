"""Fair tuning on any plant, and identification over a region."""

import numpy as np
import pytest

from nimc_toolbox.design import (
    IdentificationRecipe,
    identify,
    random_steps,
    scaled_bounds,
    tune_baseline,
)
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.references import square

from ..own_plants import readme_tank

TANK = readme_tank()

F1 = design_filter(2.0, order=1)


def test_tuning_on_a_users_plant_searches_a_box_scaled_to_it():
    box = scaled_bounds("pid", TANK, F1)
    # Kp's scale is U / E: U = the inflow at the top of the range (0.5 sqrt(1.6) / 0.8),
    # or the filter's demand E w / b, whichever is larger; E = 0.4 m
    U = max(0.5 * np.sqrt(1.6) / 0.8, 0.4 * abs(F1.poles()[0]) / 0.8)
    assert (
        np.mean(box["kp"][0]) == np.float64(np.log10(U / 0.4))
        or abs(np.mean(box["kp"][0]) - np.log10(U / 0.4)) < 1e-9
    )
    res = tune_baseline("pid", TANK, F1, square(0.8, 1.6, 10.0), t_final=5.0, maxiter=1, popsize=2)
    assert res.evaluations > 0 and np.all(np.isfinite(res.mse))
    for name, ((lo, hi),) in box.items():
        assert lo <= np.log10(res.gains[name][0]) <= hi


def test_identification_data_span_the_region_asked_for():
    recipe = IdentificationRecipe.dissertation(region=[(0.9, 1.5)])
    r = random_steps(TANK, 3000, recipe)
    assert r[1:].min() >= 0.9 - 1e-12 and r[1:].max() <= 1.5 + 1e-12
    assert r[1:].min() < 1.05 and r[1:].max() > 1.35  # and come near both ends
    ident = identify(
        TANK, F1, IdentificationRecipe.dissertation(region=[(0.9, 1.5)], n_samples=1000)
    )
    h = ident.run.y[:, 0]
    assert 0.85 < h.min() and h.max() < 1.55


def test_tuning_on_a_two_worker_cluster_finds_the_serial_gains_bit_for_bit():
    from nimc_toolbox.exceptions import InvalidParameterError as Invalid

    plant = seed_plant("pendulum")
    filt = design_filter(1.5, 0.9)
    kw = {"t_final": 3.0, "maxiter": 2, "popsize": 3}
    serial = tune_baseline("pid", plant, filt, **kw, workers=1)
    parallel = tune_baseline("pid", plant, filt, **kw, workers=2)
    assert parallel.gains == serial.gains and parallel.mse == serial.mse
    assert parallel.evaluations == serial.evaluations == 27
    with pytest.raises(Invalid, match="workers"):
        tune_baseline("pid", plant, filt, **kw, workers=0)
