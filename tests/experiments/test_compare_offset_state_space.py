"""compare on a state-space plant that has no equilibrium at y = 0 (a thermal chain near
600 K with radiative loss, in minutes): the NMPC's set-up reset was at y = 0 and raised
NoEquilibriumError (a user trial)."""

import casadi as ca

from nimc_toolbox import compare
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant


def thermal() -> Plant:
    def f(x, u, p):
        q12, q23 = (x[0] - x[1]) / p.R, (x[1] - x[2]) / p.R
        loss = p.eps * ((x[2] / 100.0) ** 4 - (p.Ta / 100.0) ** 4)
        return ca.vertcat((p.g * u[0] - q12) / p.C, (q12 - q23) / p.C, (q23 - loss) / p.C)

    return Plant.from_state_space(
        f, lambda x, p: x[2], states=["T1", "T2", "T3"], inputs=["P"], outputs=["T3"],
        parameters={"R": 0.05, "C": 2.0, "g": 1.0, "eps": 0.05, "Ta": 300.0},
        operating_range=(550.0, 650.0), input_range=(0.0, 100.0),
        state_guess=[620.0, 610.0, 600.0], time_unit="min",
    )  # fmt: skip


def test_the_nmpc_row_of_a_plant_without_an_equilibrium_at_zero():
    F = design_filter(30.0, 0.9, order=3)
    res = compare(
        thermal(), F, "square", dt=0.05, t_final=20.0, u_limit="0:100",
        controllers=("nmpc",), progress=False, workers=1,
    )  # fmt: skip
    (row,) = res.rows
    assert row.controller == "nmpc" and row.verdict != "failed"
