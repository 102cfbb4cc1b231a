"""Solver chatter goes into the run, not onto the terminal; everything else passes."""

import io
import sys

import numpy as np

from nimc_toolbox import simulate
from nimc_toolbox._solver_log import MAX_KEPT, solver_messages
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant


def test_solver_lines_are_kept_and_the_rest_passes(monkeypatch):
    terminal = io.StringIO()
    monkeypatch.setattr(sys, "stderr", terminal)
    with solver_messages() as log:
        for piece in ("At t = 0.1, mxstep steps", " taken before reaching tout.", "\n"):
            sys.stderr.write(piece)  # CasADi writes a line in pieces
        sys.stderr.write("Function ")
        sys.stderr.write("plant_cvodes (0x55ab)\nInput 0 (x0): [0, 0]\n")
        sys.stderr.write("UserWarning: yours\n")
        sys.stderr.write("\r 50%|#####     |")  # a progress bar's redraw, at once
        assert terminal.getvalue().endswith("|")
        sys.stderr.write("At t = 0.2, mxstep steps taken before reaching tout.")  # no "\n"
    assert sys.stderr is terminal
    assert terminal.getvalue() == "UserWarning: yours\n\r 50%|#####     |"
    assert log.count == 4 and log.lines[0].startswith("At t = 0.1, mxstep")
    assert log.lines[1] == "Function plant_cvodes (0x55ab)"
    with solver_messages() as many:
        for k in range(MAX_KEPT + 5):
            print(f"At t = {k}, mxstep steps taken before reaching tout.", file=sys.stderr)
    assert many.count == MAX_KEPT + 5 and len(many.lines) == MAX_KEPT


def test_a_failing_integrator_leaves_its_messages_in_the_run(capsys):
    plant = seed_plant("pendulum")
    loop = NIMC(design_filter(1.5, 0.9), ExactInverse(plant))
    run = simulate(plant, loop, "square", 0.01, 0.5, "cvodes", max_num_steps=3)
    assert run.diverged and "cvodes" in run.cause
    err = capsys.readouterr().err
    assert "mxstep" not in err and "Input 0" not in err
    assert run.meta["solver_message_count"] >= 1
    assert any("mxstep steps taken" in line for line in run.meta["solver_messages"])
    quiet = simulate(plant, loop, "square", 0.01, 0.5, "rk")
    assert "solver_messages" not in quiet.meta and np.isfinite(quiet.mse).all()
