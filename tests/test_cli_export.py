"""``nimc export``: the C files of a controller from the command line."""

import shutil
import subprocess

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

CUBIC = """
from nimc_toolbox.plants import Plant

def cubic():
    return Plant(
        lambda d, u, p: d[1] + d[0] - u - 0.1 * u**3, order=1, outputs=["y"], inputs=["u"],
        parameters={}, operating_range=[(-1.0, 1.0)], name="cubic",
    )
"""


def test_export_a_dissertation_baseline_and_compile_it(tmp_path, capsys):
    rc = main(["export", "inverted_pendulum", "--controller", "pidflc", "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "inverted_pendulum pidflc (the shipped tuned gains; the dissertation's filter" in out
    assert "blocks pidflc_filter_step, pidflc_mamdani" in out
    header = (tmp_path / "pidflc.h").read_text()
    assert "int pidflc_step(pidflc_state* state, const double* r, const double* y" in header
    assert "#define PIDFLC_DT 0.01" in header
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (gcc or cc) on PATH to build the exported file")
    done = subprocess.run(
        [cc, "-O2", "-std=c99", "-Wall", "-Werror", "-c", "pidflc.c"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr


def test_export_a_plant_file_with_its_own_filter_and_start(tmp_path, capsys):
    plant_file = tmp_path / "tank.py"
    plant_file.write_text(TANK)
    args = ["export", f"{plant_file}:tank", "--ts", "2", "--out", str(tmp_path / "c")]
    rc = main([*args, "--name", "tank_exact", "--y0", "1.2", "--u-limit", "4"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "tank exact (the exact inverse; ts = 2 s; dt = 0.01 s)" in out
    assert "at rest at y0 = [1.2]" in out
    source = (tmp_path / "c" / "tank_exact.c").read_text()
    assert "static int tank_exact_exact_inverse_limited(" in source  # saturates under u_limit
    # existing files are refused before anything runs, in the CLI's own words
    assert main([*args, "--name", "tank_exact"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out" in err and "--overwrite" in err
    assert main([*args, "--name", "tank_exact", "--overwrite"]) == 0


def test_export_errors_are_one_line(tmp_path, capsys):
    plant_file = tmp_path / "tank.py"
    plant_file.write_text(TANK)
    assert main(["export", f"{plant_file}:tank", "--out", str(tmp_path)]) == 2
    assert "--ts is needed for a plant file" in capsys.readouterr().err
    assert main(["export", "pendulum", "--name", "my-pid", "--out", str(tmp_path)]) == 2
    assert "name must be a C identifier" in capsys.readouterr().err
    assert main(["export", "pendulum", "--y0", "0,0", "--out", str(tmp_path)]) == 2
    assert "y0 must have shape (1,)" in capsys.readouterr().err
    (tmp_path / "cubic.py").write_text(CUBIC)  # not affine in u: a root-finding inverse
    assert main(["export", f"{tmp_path}/cubic.py:cubic", "--ts", "2", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    # its unrolled Newton step is checked against the Python path after a run; C is not
    assert "--controller exact:" in err and "C has no such check" in err
    assert err.count("\n") == 1
    with pytest.raises(SystemExit):
        main(["export", "pendulum", "--controller", "nmpc", "--out", str(tmp_path)])
    assert "invalid choice: 'nmpc'" in capsys.readouterr().err


def test_nimc_export_writes_the_adaptive_fuzzy_nimc(tmp_path, capsys):
    assert main(["export", "pendulum", "--controller", "adaptive", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "adapted on line" in out and "rls_update" in out
    header = (tmp_path / "adaptive.h").read_text()
    assert "adaptive_step" in header and (tmp_path / "adaptive.c").stat().st_size > 0
