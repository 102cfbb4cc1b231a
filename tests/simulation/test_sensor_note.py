"""A run through a sensor whose NIMC was not told the noise says so (trial 7, item 2)."""

import dataclasses

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square
from nimc_toolbox.simulation import sensor_note, suggested_noise_sd
from nimc_toolbox.simulation._result import named_feature

Q = 1e-4


def positioner() -> Plant:
    """x'' + c x' + k x = b u|u|, ms, x near 1e-2 m, |u| <= 1 (the trial's plant)."""
    return Plant(
        lambda d, u, p: d[2] + p.c * d[1] + p.k * d[0] - p.b * u[0] * ca.fabs(u[0]),
        order=2,
        outputs=["x"],
        inputs=["u"],
        parameters={"c": 0.8, "k": 0.2, "b": 0.004},
        operating_range=[(0.005, 0.015)],
        input_range=[(-1.0, 1.0)],
        time_unit="ms",
        name="positioner",
    )


def _run(noise_sd, **sensor):
    plant, F = positioner(), design_filter(8.0, 0.9)
    c = NIMC(F, ExactInverse(plant), u_limit=[(-1.0, 1.0)], noise_sd=noise_sd)
    return simulate(plant, c, square(0.007, 0.013, 20.0), 0.05, 40.0, **sensor)


def test_a_quantised_run_without_noise_sd_says_what_to_pass():
    res = _run(None, quantization=Q)
    text = res.summary()
    m = res.metrics()["x"]
    assert "the controller was not given noise_sd" in text
    assert f"u's total variation {m['u_tv']:.3g}" in text and m["u_tv"] > 100
    assert f"flips at {m['chatter']:.0%}" in text
    assert f"NIMC(..., noise_sd={Q / np.sqrt(12):.3g})" in text and "Δ/√12" in text
    # told, or no sensor: no note
    assert "noise_sd" not in _run(Q / np.sqrt(12), quantization=Q).summary()
    assert "noise_sd" not in _run(None).summary()


def test_noise_and_quantiser_levels():
    sd, how = suggested_noise_sd({"measurement_noise": 3.0, "quantization": [0.0]})
    assert sd == [3.0] and "sd 3" in how
    sd, how = suggested_noise_sd({"measurement_noise": 0.3, "quantization": [1.2]})
    assert sd == pytest.approx([np.hypot(0.3, 1.2 / np.sqrt(12))])
    sd, how = suggested_noise_sd({"measurement_noise": "callable f", "quantization": [0.0]})
    assert sd is None and "estimate_noise_sd" in how
    meta = {"sensor": {"measurement_noise": 3.0, "quantization": [0.0]}}
    assert sensor_note(meta, [1.0], [0.5]) is None  # a controller without noise_sd
    assert sensor_note({**meta, "controller_noise_sd": [3.0]}, [1.0], [0.5]) is None
    assert "noise_sd=3)" in sensor_note({**meta, "controller_noise_sd": None}, [1.0], [0.5])


def test_domain_events_name_the_plant_outputs():
    assert named_feature("y0''", ["x"]) == "x''" and named_feature("y1'", ["a", "b"]) == "b'"
    assert named_feature("y3", ["a"]) == "y3" and named_feature("x0", ["a"]) == "x0"
    res = _run(None)
    event = {"t_start": 0.05, "t_end": 0.1, "model": 0, "feature": "y0''", "peak": 2.0}
    res = dataclasses.replace(
        res, meta={**res.meta, "domain_events": [{**event, "low": -1.0, "high": 1.0}]}
    )
    assert res.domain_events()[0].feature == "x''"
    assert "first x'' = 2 outside [-1, 1] at t = 0.05 ms" in res.summary()


POSITIONER = """
import casadi as ca
from nimc_toolbox.plants import Plant


def positioner():
    return Plant(
        lambda d, u, p: d[2] + p.c * d[1] + p.k * d[0] - p.b * u[0] * ca.fabs(u[0]),
        order=2, outputs=["x"], inputs=["u"], parameters={"c": 0.8, "k": 0.2, "b": 0.004},
        operating_range=[(0.005, 0.015)], input_range=[(-1.0, 1.0)], time_unit="ms",
    )
"""


def test_nimc_simulate_prints_the_note(tmp_path, capsys):
    from nimc_toolbox.cli import main

    (tmp_path / "pos.py").write_text(POSITIONER)
    args = ["simulate", f"{tmp_path / 'pos.py'}:positioner", "--ts", "8", "--dt", "0.05"]
    args += ["--t-final", "40", "--reference", "square:0.007:0.013:20", "--controller"]
    args += ["exact", "--u-limit=-1:1", "--quantization", "1e-4", "--no-progress"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "MSE x " in out and "not given noise_sd" in out and "--noise-sd auto" in out
    assert main([*args, "--noise-sd", "auto"]) == 0
    assert "not given noise_sd" not in capsys.readouterr().out


def test_a_sensor_as_large_as_the_operating_span_is_named_and_a_small_one_is_not():
    """The trial's unit slip: noise sd 10x the span ran without a word. Warned per figure
    (the drawn noise's sd, the quantiser step, the controller's noise_sd), never at 1 %."""
    import warnings

    from nimc_toolbox.exceptions import SensorScaleWarning

    span = 0.01  # positioner: [0.005, 0.015]
    with pytest.warns(SensorScaleWarning, match=r"measurement noise sd 0\.\d+ of output 'x' is \d"):
        _run(None, measurement_noise=10 * span, seed=1)
    with pytest.warns(SensorScaleWarning, match=r"quantization step 0\.02 of output 'x' is 2x"):
        _run(None, quantization=2 * span)
    with pytest.warns(SensorScaleWarning, match=r"the controller's noise_sd 0\.015 .* 1\.5x"):
        _run(1.5 * span)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SensorScaleWarning)
        _run(0.01 * span, measurement_noise=0.01 * span, quantization=0.01 * span, seed=1)
