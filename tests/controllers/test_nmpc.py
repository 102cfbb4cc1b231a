"""NMPC (issue #19): the LQ limit, limits, solver failures and the dissertation's plants."""

import copy
import math

import control
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import (
    NIMC,
    NMPC,
    Controller,
    ExactInverse,
    Instrumented,
    NMPCSettings,
    NMPCWeights,
    ReferenceShaping,
    SolverStatus,
    solver_statistics,
)
from nimc_toolbox.controllers.nmpc._design import (
    ReferencePreview,
    filter_settling_time,
    input_scale,
    prediction_multiple,
)
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.experiments import plant_spec
from nimc_toolbox.filters import DiscreteFilter, design_filter
from nimc_toolbox.plants import Plant, seed_plant

F = design_filter(1.5, 0.9, rule="dissertation")  # eq 4.3
PLANTS = ["inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot"]
DT = 0.01


# ---------------------------------------------------------------- the LQ limit
def rk4_zoh(A, B, h, steps=4):
    """CasADi's ``rk`` integrator (``steps`` classic RK4 steps) on x' = A x + B u, u held."""
    s = h / steps
    M = s * A
    Phi = np.eye(len(A)) + M + M @ M / 2 + M @ M @ M / 6 + M @ M @ M @ M / 24
    Gam = s * (np.eye(len(A)) + M / 2 + M @ M / 6 + M @ M @ M / 24) @ B
    Ad, Bd = np.eye(len(A)), np.zeros_like(B)
    for _ in range(steps):
        Ad, Bd = Phi @ Ad, Phi @ Bd + Gam
    return Ad, Bd


def lq_tracking(Ad, Bd, C, Q, R, P, x0, u_prev, y_ref, x_ref):
    """Finite-horizon LQ tracking with a move penalty, by a Riccati recursion.

    Minimises sum_{j=1}^{N} |C x_j - y_ref_j|²_Q + sum_{j=0}^{N-1} |u_j - u_{j-1}|²_R
    + |x_N - x_ref|²_P over x_{j+1} = Ad x_j + Bd u_j; the state is augmented with the
    last input, the move is the decision. Returns the optimal inputs (N, q).
    """
    nx, q = Bd.shape
    N = len(y_ref)
    Phi = np.block([[Ad, Bd], [np.zeros((q, nx)), np.eye(q)]])
    Gam = np.vstack([Bd, np.eye(q)])
    E = np.hstack([np.eye(nx), np.zeros((nx, q))])
    CE = C @ E
    S = CE.T @ Q @ CE + E.T @ P @ E
    s = CE.T @ Q @ y_ref[-1] + E.T @ P @ x_ref
    gains = []
    for j in range(N - 1, -1, -1):
        H = R + Gam.T @ S @ Gam
        K = np.linalg.solve(H, Gam.T @ S @ Phi)
        k = np.linalg.solve(H, Gam.T @ s)
        gains.append((K, k))
        S_new = Phi.T @ S @ Phi - Phi.T @ S @ Gam @ K
        s_new = Phi.T @ s - Phi.T @ S @ Gam @ k
        if j >= 1:  # the stage cost of node j
            S_new = S_new + CE.T @ Q @ CE
            s_new = s_new + CE.T @ Q @ y_ref[j - 1]
        S, s = S_new, s_new
    z = np.concatenate([x0, u_prev])
    out = []
    for K, k in reversed(gains):
        move = -K @ z + k
        u = z[nx:] + move
        out.append(u)
        z = Phi @ z + Gam @ move
    return np.array(out)


def pendulum_lq(name="pendulum"):
    """The pendulum of eq 4.8 is linear in theta: its (A, B) and the rk model at DT."""
    plant = seed_plant(name)
    p = plant.values
    A = np.array([[0.0, 1.0], [-p["g"] / p["l"], -p["k"] / p["l"]]])
    B = np.array([[0.0], [1.0 / (p["m"] * p["l"])]])
    return plant, A, B


@pytest.mark.parametrize("solver", ["ipopt", "sqp-rti"])
def test_unconstrained_linear_plant_gives_the_lq_tracking_solution(solver):
    plant, A, B = pendulum_lq()
    N = 15
    weights = NMPCWeights(output=[3.0], move=[0.02], terminal=[40.0, 0.5])
    c = NMPC(F, plant, weights=weights, solver=solver, settings=NMPCSettings(horizon=N, multiple=1))
    c.reset(DT, np.zeros(1))
    rng = np.random.default_rng(1)
    x0 = np.array([0.1, -0.3])
    y_ref = 0.2 * rng.standard_normal((N, 1))
    x_ref = np.array([0.15, 0.05])
    u_prev = np.array([0.4])
    sol = c.solve(x0, y_ref, x_ref, u_prev)
    assert sol.ok, sol.message
    Ad, Bd = rk4_zoh(A, B, DT)
    expected = lq_tracking(
        Ad,
        Bd,
        np.array([[1.0, 0.0]]),
        np.diag([3.0]),
        np.diag([0.02]),
        np.diag([40.0, 0.5]),
        x0,
        u_prev,
        y_ref,
        x_ref,
    )
    np.testing.assert_allclose(sol.u, expected, atol=1e-6)


@pytest.mark.parametrize("solver", ["ipopt", "sqp-rti"])
def test_first_move_from_rest_is_the_lq_move_for_the_filters_preview(solver):
    # the whole step: estimate (exact at rest), preview of the filter, the OCP
    plant, A, B = pendulum_lq()
    N, r = 12, 0.3
    weights = NMPCWeights(output=[2.0], move=[0.05], terminal=[10.0, 0.3])
    c = NMPC(F, plant, weights=weights, solver=solver, settings=NMPCSettings(horizon=N, multiple=1))
    c.reset(DT, np.zeros(1))
    u1 = c.step(np.array([r]), np.zeros(1))
    fresh = DiscreteFilter(F, DT)
    fresh.reset(np.zeros(1))
    V = fresh.run(np.full((N, 1), r), from_rest=False)[:, 0, :]  # v_1 ... v_N, with v'
    Ad, Bd = rk4_zoh(A, B, DT)
    expected = lq_tracking(
        Ad,
        Bd,
        np.array([[1.0, 0.0]]),
        np.diag([2.0]),
        np.diag([0.05]),
        np.diag([10.0, 0.3]),
        np.zeros(2),
        np.zeros(1),
        V[:, :1],
        V[-1, :2],
    )
    np.testing.assert_allclose(u1, expected[0], atol=1e-6)


# ---------------------------------------------------------------- the rule and preview
@pytest.mark.parametrize("method", ["backward_diff", "zoh", "tustin"])
def test_preview_is_the_filters_own_future_for_a_held_reference(method):
    filt = DiscreteFilter([F, design_filter(1.0, 0.7)], DT, method=method)
    filt.reset(np.array([0.1, -0.2]))
    rng = np.random.default_rng(0)
    for e in rng.standard_normal((7, 2)):
        V = filt.step(e)
    offsets = np.array([0, 1, 5, 40, 170])
    preview = ReferencePreview.identify(filt, offsets)
    r = np.array([0.5, -0.1])
    got = preview(V, e, r)
    ahead = copy.deepcopy(filt).run(np.tile(r, (offsets.max(), 1)), from_rest=False)
    want = np.stack([V if i == 0 else ahead[i - 1] for i in offsets])
    np.testing.assert_allclose(got, want, atol=1e-10)


def test_prediction_grid_covers_the_filters_settling_time():
    filt = DiscreteFilter(F, DT)
    ts = filter_settling_time(filt)
    assert ts == pytest.approx(1.586, abs=1e-3)
    m = prediction_multiple(ts, DT, 20)
    assert m == 9
    assert DT + 19 * m * DT >= ts > DT + 19 * (m - 1) * DT
    assert prediction_multiple(ts, DT, 1) == 1
    c = NMPC(F, seed_plant("pendulum"))
    c.reset(DT, np.zeros(1))
    assert c.multiple == 9 and c.prediction_interval == pytest.approx(0.09)


def test_weights_rule_scales_by_the_operating_and_input_ranges():
    plant = seed_plant("inverted_pendulum")
    w = NMPCWeights.rule(plant, F)
    b0 = 8.778
    s_u = input_scale(plant, np.array([b0]))
    # the static spread of the equilibrium inputs over +-0.2 rad dominates here
    u_eq = (0.1 + 1.0) * 9.8 * math.tan(0.2)
    assert s_u[0] == pytest.approx(2 * u_eq, rel=1e-6)
    np.testing.assert_allclose(w.output, [1 / 0.4**2])
    np.testing.assert_allclose(w.move, [0.01 / s_u[0] ** 2])
    omega = math.sqrt(F.den[0][0][-1])
    np.testing.assert_allclose(w.terminal, [10 / 0.4**2, 10 / (0.4 * omega) ** 2])
    # a finite input range is used as it is, and bounds the inputs
    bounded = Plant(
        lambda d, u, p: d[2] + p.c * d[1] + p.k * d[0] - u,
        order=2,
        outputs=["x"],
        inputs=["u"],
        parameters={"c": 1.0, "k": 2.0},
        input_range=(-3.0, 5.0),
    )
    np.testing.assert_allclose(NMPCWeights.rule(bounded, F).move, [0.01 / 8.0**2])
    np.testing.assert_allclose(NMPC(F, bounded, u_limit=4.0).limits.low, [-3.0])


# ---------------------------------------------------------------- the harness
def test_nmpc_implements_the_harness_protocols_and_the_same_target():
    plant = seed_plant("pendulum")
    c = NMPC(F, plant)
    assert isinstance(c, Controller | ReferenceShaping | Instrumented)
    res = simulate(plant, c, "square", DT, 1.0, "cvodes")
    ref = simulate(plant, NIMC(F, ExactInverse(plant)), "square", DT, 1.0, "cvodes")
    np.testing.assert_array_equal(res.y_d, ref.y_d)  # the same y_d = F(r)
    for key in ("solver_ok", "solve_time", "iterations", "violation", "saturated", "u_command"):
        assert key in res.signals
    assert res.signals["solve_time"].shape == (100,)
    stats = solver_statistics(res.signals)
    assert stats["samples"] == 100 and stats["failures"] == 0
    assert 0 < stats["solve_time_median"] <= stats["solve_time_max"]
    assert res.mse[0] < 1e-4


@pytest.mark.parametrize("solver", ["ipopt", "sqp-rti"])
def test_applied_input_never_exceeds_the_limits(solver):
    model, true = seed_plant("inverted_pendulum"), seed_plant("inverted_pendulum", "4.2")
    # holding 0.2 rad takes 7.95 N on this plant; unconstrained the NMPC peaks at 8.3 N
    c = NMPC(F, model, u_limit=8.1, du_limit=200.0, solver=solver)
    res = simulate(true, c, "square", DT, 6.0, "cvodes")  # the step down at 5 s saturates
    assert not res.diverged
    assert np.abs(res.u).max() <= 8.1
    assert np.abs(np.diff(res.u[:, 0])).max() <= 200.0 * DT * (1 + 1e-12)
    assert res.metrics()["theta"]["saturated"] > 0  # the limit is active
    ok = res.signals["solver_ok"]
    assert ok.all() and res.signals["violation"][ok].max() <= 1e-6
    assert res.mse[0] < 1e-3


def test_asymmetric_limits_and_the_models_input_range_are_bounds():
    plant = seed_plant("pendulum")
    c = NMPC(F, plant, u_limit=[(-0.5, 1.0)])
    res = simulate(plant, c, "square", DT, 2.0, "cvodes")
    assert res.u.min() >= -0.5 and res.u.max() <= 1.0
    np.testing.assert_allclose(c.limits.low, [-0.5])


@pytest.mark.parametrize("solver", ["ipopt", "sqp-rti"])
def test_a_solver_failure_is_recorded_not_raised(solver):
    plant = seed_plant("pendulum")
    c = NMPC(F, plant, solver=solver, settings=NMPCSettings(max_iter=0))
    res = simulate(plant, c, "square", DT, 0.2, "cvodes")
    assert not res.diverged
    assert not res.signals["solver_ok"].any()
    assert res.signals["fallback"].all()
    assert set(res.signals["solver_status"]) == {int(SolverStatus.ITERATION_LIMIT)}
    assert len(c.failures) == 20 and c.failures[0].fallback == "last input"
    assert solver_statistics(res.signals)["failures"] == 20


@pytest.mark.parametrize("solver", ["ipopt", "sqp-rti"])
def test_an_infeasible_rate_limit_is_recorded_and_the_limits_still_hold(solver):
    # the input must lie in [1, 2] but may move only 0.001 per sample from 0
    plant = seed_plant("pendulum")
    c = NMPC(F, plant, u_limit=[(1.0, 2.0)], du_limit=0.1, solver=solver)
    res = simulate(plant, c, "square", DT, 0.1, "cvodes")
    assert set(res.signals["solver_status"]) == {int(SolverStatus.INFEASIBLE)}
    assert np.abs(np.diff(res.u[:, 0])).max() <= 0.001 + 1e-12
    assert c.failures[0].status is SolverStatus.INFEASIBLE


def test_after_a_failure_the_shifted_plan_is_applied():
    plant = seed_plant("pendulum")
    c = NMPC(F, plant)
    c.reset(DT, np.zeros(1))
    r = np.array([0.4])
    c.step(r, np.zeros(1))
    plan_u = c.last_solution.u.copy()

    def broken(**kwargs):
        raise RuntimeError("solver exploded")

    c.ocp = copy.copy(c.ocp)  # a private problem: the shared one stays intact
    c.ocp.solver = broken
    c.ocp._evaluate = broken  # the buffered call, then the keyword call, both raise
    u = c.step(r, np.zeros(1))
    assert c.signals()["solver_status"] == int(SolverStatus.FAILED)
    assert c.failures[-1].fallback == "shifted plan" and "exploded" in c.failures[-1].message
    np.testing.assert_allclose(u, plan_u[1])  # interval 1 of the old plan covers t_1 ... t_2


def test_the_problem_is_built_once_per_sampling_period():
    c = NMPC(F, seed_plant("pendulum"))
    c.reset(DT, np.zeros(1))
    first = c.ocp
    c.reset(DT, np.array([0.2]))
    assert c.ocp is first
    c.reset(0.02, np.zeros(1))
    assert c.ocp is not first and c.multiple == 5


def test_arguments_are_checked():
    plant = seed_plant("pendulum")
    with pytest.raises(InvalidParameterError, match="order"):
        NMPC(control.tf([1.0], [1.0, 1.0]), plant)
    with pytest.raises(InvalidParameterError, match="horizon"):
        NMPC(F, plant, horizon=0)
    with pytest.raises(InvalidParameterError, match="solver"):
        NMPC(F, plant, solver="snopt")
    with pytest.raises(InvalidParameterError, match="move"):
        NMPCWeights(output=[1.0], move=[0.0], terminal=[1.0, 1.0])
    with pytest.raises(InvalidParameterError, match="terminal"):
        NMPC(F, plant, weights=NMPCWeights(output=[1.0], move=[1.0], terminal=[1.0, 1.0, 1.0]))
    with pytest.raises(InvalidParameterError, match="disturbance_gain"):
        NMPCSettings(disturbance_gain=1.5)
    with pytest.raises(InvalidParameterError, match="reset"):
        NMPC(F, plant).solve(np.zeros(2), np.zeros((20, 1)))


def test_a_discrete_filter_is_used_as_it_is():
    plant = seed_plant("pendulum")
    filt = DiscreteFilter(F, DT)
    c = NMPC(filt, plant)
    res = simulate(plant, c, "square", DT, 0.5, "cvodes")
    assert res.mse[0] < 1e-4
    with pytest.raises(InvalidParameterError, match="dt"):
        c.reset(0.02, np.zeros(1))


# ---------------------------------------------------------------- the dissertation's plants
def run_plant(name, table, seconds, solver="ipopt"):
    spec = plant_spec(name)
    c = NMPC(spec.filter, spec.plant("4.1"), solver=solver)
    return simulate(spec.plant(table), c, "square", DT, seconds, "cvodes")


@pytest.mark.parametrize("table", ["4.1", "4.2"])
@pytest.mark.parametrize("name", PLANTS)
def test_dissertation_plants_short_runs(name, table):
    res = run_plant(name, table, 4.0)
    assert not res.diverged, res.cause
    assert res.signals["solver_ok"].all()
    assert np.all(res.mse < 1e-3), res.mse
    if name == "cylindrical_robot":
        assert res.u.shape[1] == 2


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["ipopt", "sqp-rti"])
@pytest.mark.parametrize("table", ["4.1", "4.2"])
@pytest.mark.parametrize("name", PLANTS)
def test_dissertation_plants_full_runs(name, table, solver):
    res = run_plant(name, table, 20.0, solver)
    assert not res.diverged, res.cause
    assert solver_statistics(res.signals)["failures"] == 0
    assert np.all(res.mse < 1e-3), res.mse


def test_disturbance_estimate_removes_the_steady_state_error():
    model, true = seed_plant("pendulum"), seed_plant("pendulum", "4.2")
    off = NMPC(F, model, settings=NMPCSettings(disturbance_gain=0.0))
    on = NMPC(F, model)
    r_off = simulate(true, off, "step", DT, 8.0, "cvodes")
    r_on = simulate(true, on, "step", DT, 8.0, "cvodes")
    assert abs(r_off.y[-1, 0] - r_off.r[-1, 0]) > 0.05  # the model's wrong equilibrium
    assert abs(r_on.y[-1, 0] - r_on.r[-1, 0]) < 2e-3
