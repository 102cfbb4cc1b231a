"""`nimc simulate` on a plant file with internal states (a user trial: every controller
exited 2 asking for structure='classic', which no option could set)."""

import json

from nimc_toolbox.cli import main

CHAIN = """
import casadi as ca
from nimc_toolbox.plants import Plant

def chain():
    def f(x, u, p):
        return ca.vertcat(-x[0] + p.b * u[0], x[0] - x[1])
    return Plant.from_state_space(
        f, lambda x, p: x[1], states=["T1", "T2"], inputs=["P"], outputs=["T2"],
        parameters={"b": 1.0}, operating_range=(0.5, 1.5), input_range=(0.0, 10.0),
        time_unit="min",
    )
"""


def test_simulate_runs_a_state_space_plant_file_on_its_model_state(tmp_path):
    path = tmp_path / "chain.py"
    path.write_text(CHAIN)
    out = tmp_path / "run.json"
    args = ["simulate", f"{path}:chain", "--ts", "3", "--controller", "exact", "--no-progress"]
    assert main([*args, "--json", str(out)]) == 0
    metrics = json.loads(out.read_text())["metrics"]["T2"]
    assert metrics["mse"] < 1e-4  # the exact inverse on the model's state tracks


def test_a_plant_file_target_that_needs_arguments_is_a_one_line_error(tmp_path, capsys):
    path = tmp_path / "helpers.py"
    path.write_text("def outflow(h):\n    return h ** 0.5\n")
    assert main(["simulate", f"{path}:outflow", "--ts", "2", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "outflow() could not be called without arguments" in err
    assert "Traceback" not in err


def test_export_builds_the_state_space_nimc_on_its_model_state(tmp_path, capsys):
    """`nimc export` refused every state-space controller asking for structure='classic'
    and model=..., which the CLI cannot set (trial 11): it now builds the classic NIMC
    and exports the exact one of an input-affine chain, in the plant's time unit."""
    path = tmp_path / "chain.py"
    path.write_text(CHAIN)
    out = tmp_path / "c"
    args = ["export", f"{path}:chain", "--ts", "3", "--controller", "exact", "--out", str(out)]
    assert main(args) == 0
    header = (out / "exact.h").read_text()
    assert "sampling period (min = " in header
    assert "structure='classic'" not in capsys.readouterr().err
