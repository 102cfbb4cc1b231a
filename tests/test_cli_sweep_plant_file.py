"""`nimc sweep` on a plant file whose residual calls a module-level helper.

The file is imported under a generated module name that a sweep's workers (other
processes) cannot import; the helper must travel with the payload by value. A fresh
interpreter stands in for a Dask worker.
"""

import subprocess
import sys

import pytest

from nimc_toolbox.cli import main
from nimc_toolbox.cli._common import load_plant
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.experiments.sweeps._tasks import Payload, SweepSettings

HELPER = """
from nimc_toolbox.plants import Plant

def gain(u):  # a module-level helper the residual calls
    return 2.0 * u

def plant():
    return Plant(lambda d, u, p: d[1] + p.a * d[0] - gain(u[0]), order=1, outputs=["y"],
                 inputs=["u"], parameters={"a": 1.0}, operating_range=[(0.5, 1.5)])
"""

WORKER = """
import sys
from nimc_toolbox.experiments.sweeps._tasks import Payload
payload = Payload.loads(sys.stdin.buffer.read())
print(float(payload.plant.with_parameters(a=1.0).residual([[1.0, 0.0]], [0.25])[0]))
"""


def _payload_bytes(tmp_path) -> bytes:
    path = tmp_path / "helper_plant.py"
    path.write_text(HELPER)
    plant = load_plant(f"{path}:plant")
    return Payload(plant, {}, SweepSettings()).dumps()


def test_a_plant_files_helper_travels_to_a_fresh_process(tmp_path):
    data = _payload_bytes(tmp_path)
    done = subprocess.run(
        [sys.executable, "-c", WORKER], input=data, capture_output=True, cwd="/", check=False
    )
    assert done.returncode == 0, done.stderr.decode()[-600:]
    # d' + a d - 2 u at d = 1, d' = 0, u = 0.25: 0 + 1 - 0.5
    assert float(done.stdout.decode().strip()) == pytest.approx(0.5)


def test_a_payload_the_process_cannot_import_is_named(monkeypatch):
    def fake_loads(data):
        raise ModuleNotFoundError("No module named 'nimc_user_plant_1'", name="nimc_user_plant_1")

    monkeypatch.setattr("pickle.loads", fake_loads)
    with pytest.raises(InvalidParameterError, match="cannot import module 'nimc_user_plant_1'"):
        Payload.loads(b"")


def test_every_run_failing_is_said_and_exits_1(tmp_path, capsys, monkeypatch):
    path = tmp_path / "helper_plant.py"
    path.write_text(HELPER)

    def broken(*args, **kwargs):
        raise RuntimeError("no run")

    monkeypatch.setattr("nimc_toolbox.experiments.sweeps._tasks.simulate", broken)
    out = tmp_path / "sw"
    args = ["sweep", f"{path}:plant", "--ts", "2", "--param", "a=0.8,1.2", "--t-final", "1"]
    args += ["--controllers", "exact,nmpc", "--serial", "--no-progress", "--out", str(out)]
    rc = main(args)
    captured = capsys.readouterr()
    assert rc == 1 and "every one of the 4 runs raised (most often: RuntimeError" in captured.err
    text = (out / "report.md").read_text()
    assert "**4 of 4 runs raised instead of running**" in text
    assert "Every controller is stable at the same points" not in text
    assert "No controller is stable at any point." in text
