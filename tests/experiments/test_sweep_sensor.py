"""The sensor as a sweep axis: noise_sd and quantization next to plant parameters."""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.experiments import Fresh, plant_spec, sweep
from nimc_toolbox.experiments.sweeps._report import report_markdown


def test_noise_sd_is_a_sweep_axis_and_every_controller_at_a_point_measures_the_same_noise():
    spec = plant_spec("pendulum")
    plant = spec.plant("4.1")
    exact = Fresh(NIMC(spec.filter, ExactInverse(plant)))
    kw = {"t_final": 1.5, "dt": 0.01, "progress": False, "client": "serial", "integrator": "rk"}
    res = sweep(plant, {"a": exact, "b": exact}, {"noise_sd": [0.0, 1e-3], "k": [0.01]}, **kw)
    t = res.table
    clean = t[t["noise_sd"] == 0.0]
    noisy = t[t["noise_sd"] == 1e-3]
    assert (noisy["u_tv_u"].to_numpy() > 5 * clean["u_tv_u"].to_numpy()).all()
    # same point, same noise: the two copies of one controller give one row
    np.testing.assert_array_equal(noisy["u_tv_u"].iloc[0], noisy["u_tv_u"].iloc[1])
    one = simulate(plant, NIMC(spec.filter, ExactInverse(plant)), "square", 0.01, 1.5, "rk")
    assert clean["mse_theta"].iloc[0] == pytest.approx(one.mse[0], rel=1e-12)
    # the axis changes the measurement only: the report says the NIMCs had no noise_sd
    assert noisy["unaware"].all() and not clean["unaware"].any()
    text = report_markdown(res)
    assert "- a: 1 runs through the noisy or quantised sensor without noise_sd" in text
    aware = Fresh(NIMC(spec.filter, ExactInverse(plant), noise_sd=1e-3))
    told = sweep(plant, {"a": aware}, {"noise_sd": [1e-3], "k": [0.01]}, **kw)
    assert not told.table["unaware"].any() and "without noise_sd" not in report_markdown(told)
    with pytest.raises(InvalidParameterError, match="noise_sd must be >= 0"):
        sweep(plant, {"a": exact}, {"noise_sd": [-1.0]}, **kw)


def test_plant_controllers_and_nimc_sweep_design_the_nimcs_for_a_given_noise_sd(capsys):
    """The sweep report tells the user to set noise_sd: plant_controllers(noise_sd=) and
    `nimc sweep --noise-sd SD` do it for every NIMC, not the baselines (they have none)."""
    from nimc_toolbox.cli import build_parser
    from nimc_toolbox.experiments import plant_controllers

    spec = plant_spec("pendulum")
    plant = spec.plant("4.1")
    made = plant_controllers(plant, spec.filter, ["exact", "nmpc"], noise_sd=2e-3)
    assert made["exact"]().noise_sd == pytest.approx(2e-3)
    assert plant_controllers(plant, spec.filter, ["exact"])["exact"]().noise_sd is None
    parser = build_parser()
    args = parser.parse_args(["sweep", "pendulum", "--noise", "0,1e-3", "--noise-sd", "1e-3"])
    assert args.noise_sd == pytest.approx(1e-3)
    for bad in ("-1", "nan", "x"):
        with pytest.raises(SystemExit) as stop:
            parser.parse_args(["sweep", "pendulum", "--noise-sd", bad])
        assert stop.value.code == 2
        assert "--noise-sd" in capsys.readouterr().err


def test_nimc_sweep_noise_sd_reaches_the_runs(tmp_path):
    """End to end: the sweep's NIMC runs through the noisy sensor were told its sd."""
    import pandas as pd

    from nimc_toolbox.cli import main

    argv = ["sweep", "pendulum", "--controllers", "exact", "--noise", "1e-3", "--param"]
    argv += ["k=0.01", "--serial", "--t-final", "1", "--no-progress", "--out"]
    assert main([*argv, str(tmp_path / "told"), "--noise-sd", "1e-3"]) == 0
    assert not pd.read_parquet(tmp_path / "told" / "results.parquet")["unaware"].any()
    assert main([*argv, str(tmp_path / "plain")]) == 0
    assert pd.read_parquet(tmp_path / "plain" / "results.parquet")["unaware"].all()
