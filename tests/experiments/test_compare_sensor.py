"""compare with a sensor: every controller with and without the noise, side by side."""

import pytest

from nimc_toolbox import compare, simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.estimation import make_estimator
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.references import square

from ..own_plants import readme_tank as tank


def test_compare_has_noise_rows_and_a_noise_table(tmp_path):
    plant, F, ref = tank(), design_filter(2.0, order=1), square(0.8, 1.6, 10.0)
    sd = 0.01 * 0.8  # 1 % of the operating span
    result = compare(
        plant,
        F,
        ref,
        t_final=5.0,
        controllers=("exact",),
        progress=False,
        measurement_noise=sd,
        seed=3,
        estimator="kalman",
        out=tmp_path / "report",
    )
    assert [r.plant for r in result.rows] == ["nominal", "nominal + sensor"]
    clean, noisy = result.row("nominal", "exact"), result.row("nominal + sensor", "exact")
    # the clean row is the run without the sensor, the other the run through it
    ref_run = simulate(
        plant,
        NIMC(F, ExactInverse(plant), estimator=make_estimator("kalman", 1)),
        ref,
        0.01,
        5.0,
        "cvodes",
        measurement_noise=sd,
        seed=3,
    )
    assert noisy.mse[0] == pytest.approx(ref_run.mse[0], rel=1e-12)
    assert noisy.u_tv[0] > clean.u_tv[0]
    assert "y_measured" in result.runs["nominal + sensor", "exact"].signals
    table = result.noise_table()
    assert f"{clean.mse[0]:.3g} → {noisy.mse[0]:.3g}" in table
    text = (tmp_path / "report" / "report.md").read_text()
    assert "## Sensitivity to the sensor" in text and table in text
    assert result.settings["sensor"]["measurement_noise"] == sd
    assert (
        compare(plant, F, ref, t_final=0.5, controllers=("exact",), progress=False).noise_table()
        == ""
    )
    with pytest.raises(InvalidParameterError, match="estimator must be one of"):
        compare(plant, F, ref, t_final=0.5, controllers=("exact",), progress=False, estimator="x")


def test_compare_gives_its_nimcs_noise_sd_in_the_clean_and_the_noisy_runs():
    plant, F, ref = tank(), design_filter(2.0, order=1), square(0.8, 1.6, 10.0)
    sd = 0.01 * 0.8
    kw = {"t_final": 3.0, "controllers": ("exact",), "progress": False, "seed": 3}
    result = compare(plant, F, ref, measurement_noise=sd, noise_sd="auto", **kw)
    assert result.settings["noise_sd"] == [sd]
    for name, sensor in (("nominal", {}), ("nominal + sensor", {"measurement_noise": sd})):
        own = simulate(
            plant,
            NIMC(F, ExactInverse(plant), noise_sd=sd),
            ref,
            0.01,
            3.0,
            "cvodes",
            seed=3,
            **sensor,
        )
        assert result.row(name, "exact").mse[0] == pytest.approx(own.mse[0], rel=1e-12)
    # the report says what ran: noise_sd's estimator, not "finite-difference"
    assert "KalmanDifferentiator" in result.settings["estimator"]
    assert f"the NIMCs' noise_sd [{sd}]" in result._markdown({})
    plain = compare(plant, F, ref, measurement_noise=sd, **kw)
    assert "noise_sd" not in plain.settings
    assert plain.settings["estimator"] == "finite-difference"
    assert "noise_sd" not in plain._markdown({}).split("Sensitivity to the sensor")[1][:200]
    noisy = ("nominal + sensor", "exact")
    assert result.row(*noisy).u_tv[0] < plain.row(*noisy).u_tv[0]  # the Kalman differentiator
    with pytest.raises(InvalidParameterError, match="noise_sd='auto'"):
        compare(plant, F, ref, noise_sd="auto", **kw)
    with pytest.raises(InvalidParameterError, match="noise_sd must be"):
        compare(plant, F, ref, measurement_noise=sd, noise_sd="loud", **kw)
