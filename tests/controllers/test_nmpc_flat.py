"""The real-time iteration off a bound where the model is flat in its input (nmpc._flat)."""

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NMPC, input_limits
from nimc_toolbox.controllers.nmpc._flat import STEP_OFF_FRACTIONS, FlatInputGuard
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square

from ..own_plants import squared_heater


def dosing(saturated=True):
    """c ~ 1e-2, minutes, the input through fmin(fmax(u, 0), 2) inside the model."""

    def inp(u):
        return ca.fmin(ca.fmax(u, 0.0), 2.0) if saturated else u

    return Plant(
        lambda d, u, p: d[1] + d[0] / p.tau * (1 + 50 * d[0]) - p.k * inp(u[0]),
        order=1,
        outputs=["c"],
        inputs=["dose"],
        parameters={"tau": 5.0, "k": 0.003},
        operating_range=[(0.006, 0.014)],
        input_range=[(0.0, 2.0)],
        time_unit="min",
        name="dosing" if saturated else "dosing_linear",
    )


def heater():
    """Second order state space, hours, the input through a square (k u^2)."""

    def f(x, u, p):
        return ca.vertcat(
            (-x[0] + x[1]) / p.t1 - p.loss * x[0] ** 2, (-x[1] + p.k * u[0] ** 2) / p.t2
        )

    return Plant.from_state_space(
        f,
        lambda x, p: x[0],
        states=["T", "Tw"],
        inputs=["u"],
        outputs=["T"],
        parameters={"t1": 2.0, "t2": 1.0, "k": 1.0, "loss": 1e-3},
        operating_range=(20.0, 60.0),
        input_range=(0.0, 10.0),
        state_guess=[40.0, 40.0],
        time_unit="h",
        name="heater",
    )


def guard(plant, dt=0.1):
    return FlatInputGuard(plant, dt, input_limits([(0.0, 2.0)], 1))


def at(value, n=5):
    return np.full((n + 1, 1), 0.01), np.full((n, 1), value)


@pytest.mark.parametrize("bound", [0.0, 2.0])
def test_a_saturated_bound_is_stepped_off_a_linear_input_is_not(bound):
    x = np.array([0.01])
    guess = at(bound)
    moved_guess, moved = guard(dosing()).step_off(x, guess)
    assert moved == 1
    inward = 1.0 if bound == 0.0 else -1.0
    np.testing.assert_allclose(moved_guess[1], bound + inward * STEP_OFF_FRACTIONS[0] * 2.0)
    assert moved_guess[0] is guess[0] and np.all(guess[1] == bound)  # the input is not mutated
    same, none = guard(dosing(saturated=False)).step_off(x, guess)
    assert none == 0 and same is guess


def test_a_disturbance_beyond_the_corner_takes_a_larger_step():
    # the model sees U + d: d = 0.005 > the first step (0.002) puts U = 2 - 0.002 on the flat side
    moved_guess, moved = guard(dosing()).step_off(np.array([0.01]), at(2.0), np.array([0.005]))
    assert moved == 1
    np.testing.assert_allclose(moved_guess[1], 2.0 - STEP_OFF_FRACTIONS[1] * 2.0)


def test_inside_the_bounds_nothing_is_checked():
    guess = at(1.0)
    same, moved = guard(dosing()).step_off(np.array([0.01]), guess)
    assert moved == 0 and same is guess


def test_rti_leaves_a_saturated_bound_under_sensor_noise():
    # before the guard: u = 2 on every sample (TV 0), c left [0.006, 0.014] at 6.1 min
    p = dosing()
    c = NMPC(design_filter(10.0, order=1), p, u_limit=[(0.0, 2.0)], solver="sqp-rti")
    r = simulate(p, c, square(0.007, 0.013, 60.0), 0.1, 30.0, measurement_noise=1e-9, seed=1)
    m = r.metrics()["c"]
    assert r.verdict.kind.value == "tracking", r.summary()
    assert m["mse"] < 1e-8
    assert np.mean(r.u[1:, 0] >= 2.0 - 1e-9) < 0.05
    assert np.sum(r.signals["flat_step_off"]) >= 1
    assert r.u[1, 0] < 2.0  # no bang-bang start from the cold guess u = 0 (the corner)


def test_the_disturbance_estimate_is_kept_where_the_model_responds():
    # sd 1e-4 (1.25 % of the span) moved d to 0.73: U + d = 2.69 past fmin(u, 2), the model
    # flat in U (interior, 1.954, no bound to step off) and d frozen: c left at 8 min
    p = dosing()
    c = NMPC(design_filter(10.0, order=1), p, u_limit=[(0.0, 2.0)], solver="sqp-rti")
    r = simulate(p, c, square(0.007, 0.013, 60.0), 0.1, 30.0, measurement_noise=1e-4, seed=1)
    assert r.verdict.kind.value != "left_region", r.summary()
    assert r.metrics()["c"]["mse"] < 1e-6
    d = np.asarray(r.signals["disturbance"])[:, 0]
    assert np.unique(d).size > 100  # it keeps learning (it was frozen from the 5th sample)


def test_rti_leaves_a_square_input_at_zero():
    # before: the cold guess u = 0 (d(u^2)/du = 0) held u near 0 for 35 samples, T fell to 9
    p = heater()
    c = NMPC(design_filter(10.0, 0.9, order=2), p, u_limit=[(0.0, 10.0)], solver="sqp-rti")
    r = simulate(p, c, square(30.0, 50.0, 60.0), 0.1, 10.0, measurement_noise=0.2, seed=0)
    assert r.verdict.kind.value != "left_region", r.summary()
    assert r.u[1, 0] > 1.0
    assert float(r.y[:, 0].min()) > 25.0  # it fell to 9 h before


def test_off_a_flat_bound_the_iterations_reach_the_optimum_ipopt_finds():
    # the cold start's guess is u = 0, where d(u^2)/du = 0: one QP from it held u at 2e-14,
    # one QP from a point stepped inside commanded 0.92; the optimum (IPOPT) is 0.7547
    p = squared_heater()
    first = {}
    for solver in ("ipopt", "sqp-rti"):
        c = NMPC(design_filter(2.0, order=1), p, u_limit=[(0.0, 10.0)], solver=solver)
        r = simulate(p, c, square(340.0, 360.0, 10.0), 0.01, 0.02, "rk")
        first[solver] = r.u[1, 0]
        if solver == "sqp-rti":
            assert r.signals["flat_step_off"][0] == 1 and r.signals["iterations"][0] > 1
            assert np.all(r.signals["iterations"][1:] == 1)  # then plain real-time iterations
    np.testing.assert_allclose(first["sqp-rti"], first["ipopt"], rtol=1e-5)


# ---------------------------------------------------------------- compare's status cell
def _row(res, plant):
    from nimc_toolbox.experiments.comparison._row import ComparisonRow

    return ComparisonRow.from_result("nominal", "NMPC", res, 1.0, plant, [(0.0, 2.0)], "min")


def test_status_says_why_an_nmpc_input_is_pinned(monkeypatch):
    # the trial's row with both guards switched off: "left_region" and "0 failed solves" only
    from nimc_toolbox.controllers.nmpc import _controller, _flat

    monkeypatch.setattr(_flat.FlatInputGuard, "step_off", lambda self, x, g, d=None: (g, 0))
    monkeypatch.setattr(_controller, "guarded_disturbance", lambda o, x, u, d, s, G: d + s)
    p = dosing()
    c = NMPC(design_filter(10.0, order=1), p, u_limit=[(0.0, 2.0)], solver="sqp-rti")
    r = simulate(p, c, square(0.007, 0.013, 60.0), 0.1, 30.0, measurement_noise=1e-9, seed=1)
    row = _row(r, p)
    assert row.status.startswith("left_region; dose pinned at its upper limit 2 on 100% of")
    assert "(0 failed solves; the plan chose the limit on 100% of them)" in row.status
    assert row.solver["flat_step_offs"] == 0


def test_status_of_a_tracking_run_names_no_pin():
    p = dosing()
    c = NMPC(design_filter(10.0, order=1), p, u_limit=[(0.0, 2.0)], solver="sqp-rti")
    r = simulate(p, c, square(0.007, 0.013, 60.0), 0.1, 30.0, measurement_noise=1e-9, seed=1)
    row = _row(r, p)
    assert row.status == "tracking" and row.solver["flat_step_offs"] >= 1
