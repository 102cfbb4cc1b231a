"""compare keeps every other row when the fuzzy inverse cannot be identified.

A user trial: a state-space heater (hours, input through a square) whose identification
run diverged with a 5 h filter made the whole comparison fail with one line, the exact,
PID and NMPC rows lost; a 10 h filter identifies.
"""

import casadi as ca
import numpy as np

from nimc_toolbox import compare
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square


def heater() -> Plant:
    def f(x, u, p):
        return ca.vertcat(
            (-x[0] + x[1]) / p.t1 - p.loss * x[0] ** 2, (-x[1] + p.k * u[0] ** 2) / p.t2
        )

    return Plant.from_state_space(
        f, lambda x, p: x[0], states=["T", "Tw"], inputs=["u"], outputs=["T"],
        parameters={"t1": 2.0, "t2": 1.0, "k": 1.0, "loss": 1e-3}, operating_range=(20.0, 60.0),
        input_range=(0.0, 10.0), state_guess=[40.0, 40.0], time_unit="h", name="heater",
    )  # fmt: skip


def test_a_failed_identification_fails_only_the_learned_rows():
    F = design_filter(5.0, 0.9, order=2)  # too fast for the input: the excitation diverges
    res = compare(
        heater(), F, square(35.0, 45.0, 30.0), dt=0.05, t_final=30.0,
        controllers=("exact", "fuzzy", "adaptive"), progress=False, workers=1,
    )  # fmt: skip
    rows = {r.controller: r for r in res.rows}
    assert rows["exact"].verdict == "tracking" and np.isfinite(rows["exact"].mse[0])
    for c in ("fuzzy", "adaptive"):
        assert rows[c].verdict == "failed" and rows[c].mse == (np.inf,)
        assert rows[c].status == "identification failed: IdentificationError"
        assert ("nominal", c) not in res.runs
    why = rows["fuzzy"].verdict_reason
    assert "the identification run diverged at t = 9.6 h" in why and "slower filter" in why
    said = [s for s in res.findings() if "not run" in s]
    assert said == [f"fuzzy NIMC, adaptive fuzzy NIMC: not run ({why})."]
    assert res.design["identification"] == {"failed": why}
    assert "fuzzy NIMC" in res.table()  # the table shows the rows that could not run
