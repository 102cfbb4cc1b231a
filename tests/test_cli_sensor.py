"""The sensor flags of nimc simulate, compare and sweep."""

import json

import pytest

from nimc_toolbox.cli import main

TANK = """
import casadi as ca
import numpy as np
from nimc_toolbox.plants import Plant

def tank():
    return Plant(
        lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u,
        order=1, outputs=["h"], inputs=["q"], parameters={"k": 0.5},
        operating_range=[(0.8, 1.6)], input_range=[(0.0, np.inf)], name="tank",
    )
"""


@pytest.fixture
def tank(tmp_path):
    path = tmp_path / "tank.py"
    path.write_text(TANK)
    return f"{path}:tank"


def _run(tmp_path, tank, name, *extra):
    out = tmp_path / f"{name}.json"
    args = ["simulate", tank, "--ts", "2", "--reference", "square:0.8:1.6:10", "--t-final", "4"]
    assert main([*args, "--controller", "exact", "--no-progress", "--json", str(out), *extra]) == 0
    return json.loads(out.read_text())["metrics"]["h"]


def test_simulate_noise_quantization_and_estimator_flags(tmp_path, tank):
    clean = _run(tmp_path, tank, "clean")
    noisy = _run(tmp_path, tank, "noisy", "--noise", "0.008", "--noise-seed", "2")
    again = _run(tmp_path, tank, "again", "--noise", "0.008", "--noise-seed", "2")
    smooth = _run(tmp_path, tank, "kalman", "--noise", "0.008", "--estimator", "kalman")
    quant = _run(tmp_path, tank, "quant", "--quantization", "0.01")
    assert noisy == again  # seeded
    assert noisy["u_tv"] > 5 * clean["u_tv"] and quant["u_tv"] > clean["u_tv"]
    assert smooth["u_tv"] < noisy["u_tv"]


def test_compare_prints_the_noise_table(tmp_path, tank, capsys):
    args = ["compare", tank, "--ts", "2", "--reference", "square:0.8:1.6:10", "--t-final", "2"]
    assert main([*args, "--controllers", "exact", "--no-progress", "--noise", "0.008"]) == 0
    out = capsys.readouterr().out
    assert "nominal + sensor" in out and "MSE clean → sensor" in out


def test_sweep_noise_axis_flag(tmp_path, capsys):
    out = tmp_path / "sw"
    rc = main(
        [
            "sweep",
            "pendulum",
            "--controllers",
            "exact",
            "--noise",
            "0,0.001",
            "--serial",
            "--t-final",
            "1",
            "--out",
            str(out),
            "--no-progress",
            "--integrator",
            "rk",
        ]
    )
    assert rc == 0
    import pandas as pd

    table = pd.read_parquet(out / "results.parquet")
    assert sorted(table["noise_sd"]) == [0.0, 0.001]
    assert main(["sweep", "pendulum", "--noise", "0", "--param", "noise_sd=0", "--serial"]) == 2


def test_simulate_and_compare_noise_sd_flag(tmp_path, tank, capsys):
    noisy = _run(tmp_path, tank, "noisy", "--noise", "0.008")
    aware = _run(tmp_path, tank, "aware", "--noise", "0.008", "--noise-sd", "auto")
    given = _run(tmp_path, tank, "given", "--noise", "0.008", "--noise-sd", "0.008")
    assert aware == given  # auto is the sensor's level
    assert aware["u_tv"] < noisy["u_tv"] / 2  # the Kalman differentiator noise_sd sets
    args = ["simulate", tank, "--ts", "2", "--controller", "exact", "--no-progress"]
    capsys.readouterr()
    assert main([*args, "--noise-sd", "auto"]) != 0
    assert "--noise-sd auto takes the sensor's level" in capsys.readouterr().err
    assert main([*args, "--noise", "0.008", "--noise-sd", "loud"]) != 0
    assert "--noise-sd must be a number" in capsys.readouterr().err
    args = ["compare", tank, "--ts", "2", "--reference", "square:0.8:1.6:10", "--t-final", "2"]
    base = [*args, "--controllers", "exact", "--no-progress", "--noise", "0.008"]
    for extra in ([], ["--noise-sd", "auto"]):
        assert main([*base, "--json", str(tmp_path / f"c{len(extra)}.json"), *extra]) == 0
    capsys.readouterr()
    plain = json.loads((tmp_path / "c0.json").read_text())
    auto = json.loads((tmp_path / "c2.json").read_text())
    assert "noise_sd" not in json.dumps(plain["settings"]) and auto["settings"]["noise_sd"] == [
        0.008
    ]
