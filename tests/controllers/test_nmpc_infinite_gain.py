"""The real-time iteration on a heater through sqrt(max(P, 0)) started at P = 0.

A user trial: ``NMPC(..., solver="sqp-rti")`` failed every solve (CasADi's
"Non_Regular_Sensitivities"), P pinned at 0 on 100 % of the samples and T left its
region, while IPOPT tracked. The warm start's input sat on the bound P = 0, where the
model's sensitivity d sqrt(P)/dP is infinite, so the QP's data were not finite; the
flat-bound guard compared that sensitivity with the one inside and, NaN/inf failing the
comparison, left the warm start where it was.
"""

import numpy as np

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NMPC
from nimc_toolbox.controllers.nmpc._flat import FlatInputGuard
from nimc_toolbox.filters import design_filter
from nimc_toolbox.references import square

from ..own_plants import sqrt_heater


def test_the_guard_moves_a_start_off_a_bound_of_infinite_gain():
    plant = sqrt_heater()
    c = NMPC(design_filter(3.0, 0.9, order=2), plant, solver="sqp-rti")
    guard = FlatInputGuard(plant, 0.02, c.limits)
    N = 5
    x = np.array([330.0, 0.0])
    guess = (np.tile(x, (N + 1, 1)), np.zeros((N, 1)))
    moved_guess, moved = guard.step_off(x, guess)
    assert moved == 1
    assert np.all(moved_guess[1] > 0.0) and np.all(moved_guess[1] < 100.0)
    assert np.all(guess[1] == 0.0)  # the caller's warm start is not modified


def test_the_real_time_iteration_tracks_where_ipopt_does():
    plant, F = sqrt_heater(), design_filter(3.0, 0.9, order=2)
    runs = {}
    for solver in ("sqp-rti", "ipopt"):
        c = NMPC(F, plant, solver=solver)
        res = simulate(plant, c, square(330.0, 370.0, 20.0), 0.02, 4.0)
        runs[solver] = (res, len(c.failures))
    (rti, failed), (ip, _) = runs["sqp-rti"], runs["ipopt"]
    assert failed == 0  # main: 200 of 200
    assert not rti.diverged
    assert rti.mse[0] < 1.5 * ip.mse[0]  # measured 0.545 against 0.545 (main: 2.4e3)
    assert np.max(rti.u) > 50.0  # it heats (main: P = 0 throughout)


def test_a_solve_linearised_at_the_bound_names_the_cause():
    c = NMPC(design_filter(3.0, 0.9, order=2), sqrt_heater(), solver="sqp-rti")
    c.reset(0.02, np.array([330.0]))
    N, x = c.settings.horizon, np.array([330.0, 0.0])
    guess = (np.tile(x, (N + 1, 1)), np.zeros((N, 1)))  # P = 0: d sqrt(P)/dP infinite
    ref = np.full((N, 1), 340.0)
    sol = c.ocp.solve(x, ref, np.array([340.0, 0.0]), np.zeros(1), guess)
    assert not sol.ok
    assert "not finite at the linearisation point" in sol.message


def test_planned_inputs_where_the_model_has_no_finite_slope_are_moved():
    # an input-disturbance estimate d = -27.5 puts the model's input P + d below 0 for
    # P < 27.5, where d sqrt(max(v, 0))/dv = inf * 0 = NaN: the QP's data would be NaN
    plant = sqrt_heater()
    c = NMPC(design_filter(3.0, 0.9, order=2), plant, solver="sqp-rti")
    guard = FlatInputGuard(plant, 0.02, c.limits)
    x, d = np.array([350.0, 0.0]), np.array([-27.5])
    u = np.array([[0.0], [10.0], [60.0], [80.0]])
    (_, moved_u), moved = guard.step_off(x, (np.tile(x, (5, 1)), u), d)
    assert moved == 1
    assert np.all(moved_u[:, 0] + d > 0) and np.all(moved_u <= 100.0)
    np.testing.assert_array_equal(moved_u[2:], u[2:])  # finite there: left alone
    assert u[0, 0] == 0.0  # the caller's array is not modified
    # sensor noise made d = -90: an input near its upper bound must move up, not down
    (_, up), moved = guard.step_off(x, (np.tile(x, (3, 1)), np.array([[84.0], [95.0]])), [-90.0])
    assert moved == 1 and 90.0 < up[0, 0] <= 100.0 and up[1, 0] == 95.0


def test_a_real_time_step_into_a_point_without_slope_is_kept():
    from nimc_toolbox.controllers.nmpc._problem import Solver, SolverStatus, _status

    stats = {"return_status": "Non_Regular_Sensitivities", "success": False}
    assert _status(Solver.SQP_RTI, stats, True, 1, True) is SolverStatus.OK  # stepped
    assert _status(Solver.SQP_RTI, stats, True, 0, True) is SolverStatus.FAILED  # at start
    assert _status(Solver.IPOPT, stats, True, 1, True) is SolverStatus.FAILED


def test_the_drifted_heater_cools_without_failed_solves():
    # the heater's gain 8 where the model has 10: d settles near -27.5, and every sample
    # that asked to cool failed (the step was discarded, then the QP had NaN data)
    plant, F = sqrt_heater(), design_filter(3.0, 0.9, order=2)
    c = NMPC(F, plant, solver="sqp-rti")
    res = simulate(sqrt_heater(g=8.0), c, "square", 0.02, 7.0)
    assert len(c.failures) == 0  # main: every sample; each half of the fix alone: ~100
    assert res.mse[0] < 5.0  # measured 1.65 (main 2.1e3)
    assert np.min(res.u) == 0.0  # it cooled at full
