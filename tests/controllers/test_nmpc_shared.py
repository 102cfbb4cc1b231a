"""NMPC's shared problems and its buffered solver calls (issue #32): same numbers, less work."""

import copy
import pickle

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NMPC, NMPCWeights, SolverStatus
from nimc_toolbox.controllers.nmpc._shared import clear_shared
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant

from ..own_plants import readme_tank as tank

DT = 0.05


def two_tanks() -> Plant:
    """Two decoupled channels: the hold step's Jacobian in u is diagonal (2 of 4 nonzeros)."""
    return Plant(
        lambda d, u, p: d[1] + ca.vertcat(p.a * d[0][0] - u[0], 2.0 * d[0][1] - 3.0 * u[1]),
        order=1,
        outputs=["y1", "y2"],
        inputs=["u1", "u2"],
        parameters={"a": 1.0},
        operating_range=[(0.0, 1.0), (0.0, 1.0)],
        name="two_tanks",
    )


F = design_filter(1.0, order=1)


def started(model: Plant, **kw) -> NMPC:
    c = NMPC(F, model, solver="sqp-rti", **kw)
    c.reset(DT, np.full(model.n_outputs, 1.0 if model.name == "tank" else 0.2))
    return c


def test_controllers_of_one_structure_share_one_problem_and_others_do_not():
    clear_shared()
    a, b = started(tank()), started(tank())
    assert a.ocp is b.ocp
    assert copy.deepcopy(a).ocp is a.ocp  # compare's fresh copies
    assert started(tank(0.6)).ocp is not a.ocp  # other parameter values
    assert started(tank(), u_limit=[(0.0, 2.0)]).ocp is not a.ocp  # other limits
    heavy = NMPCWeights.rule(tank(), F)
    heavy = NMPCWeights(heavy.output, heavy.move * 10, heavy.terminal)
    assert started(tank(), weights=heavy).ocp is not a.ocp
    assert NMPC(F, tank(), solver="ipopt")._cache == {}  # built on reset, not before
    c = NMPC(F, tank(), solver="ipopt")
    c.reset(DT, np.ones(1))
    assert c.ocp is not a.ocp


def test_a_shared_problem_runs_the_same_as_a_fresh_one():
    ref = np.r_[np.full(40, 1.0), np.full(41, 1.4)]
    clear_shared()
    first = simulate(tank(0.7), NMPC(F, tank(), solver="sqp-rti"), ref, DT, 4.0, "rk")
    again = simulate(tank(0.7), NMPC(F, tank(), solver="sqp-rti"), ref, DT, 4.0, "rk")
    clear_shared()
    fresh = simulate(tank(0.7), NMPC(F, tank(), solver="sqp-rti"), ref, DT, 4.0, "rk")
    np.testing.assert_array_equal(first.u, fresh.u)
    np.testing.assert_array_equal(again.u, fresh.u)
    assert np.ptp(fresh.u[1:]) > 0.1  # the run moved


@pytest.mark.parametrize("solver", ["sqp-rti", "ipopt"])
def test_the_buffered_solve_equals_the_keyword_call(solver):
    c = NMPC(F, tank(), solver=solver)
    c.reset(DT, np.ones(1))
    ocp = c.ocp
    N = c.settings.horizon
    x0, y_ref, x_ref, u_prev = np.array([0.9]), np.full((N, 1), 1.3), np.array([1.3]), np.ones(1)
    guess = (np.tile(x0, (N + 1, 1)), np.tile(u_prev, (N, 1)))
    for d in (np.zeros(1), np.array([0.05])):
        sol = ocp.solve(x0, y_ref, x_ref, u_prev, guess, d)
        par = np.concatenate([x0, y_ref.ravel(), x_ref, u_prev, d])
        kw = ocp.solver(
            x0=ocp.pack(*guess), p=par, lbx=ocp.lbw, ubx=ocp.ubw, lbg=ocp.lbg, ubg=ocp.ubg
        )
        w = np.asarray(kw["x"]).ravel()
        np.testing.assert_array_equal(sol.u, w[ocp.u_index])
        np.testing.assert_array_equal(sol.x, w[ocp.x_index])
        assert sol.cost == float(kw["f"])
        assert sol.iterations == ocp.solver.stats()["iter_count"]
        assert sol.ok


def test_a_solver_error_is_a_failure_not_the_last_calls_statistics():
    c = started(tank())
    ocp, N = c.ocp, c.settings.horizon
    y_ref, x_ref, u_prev = np.full((N, 1), 1.3), np.array([1.3]), np.ones(1)
    good = ocp.solve(
        np.array([0.9]), y_ref, x_ref, u_prev, (np.full((N + 1, 1), 0.9), np.ones((N, 1)))
    )
    assert good.ok
    # a NaN parameter with a finite warm start: the solver stops on its first evaluation
    bad = ocp.solve(np.array([np.nan]), y_ref, x_ref, u_prev, (good.x, good.u))
    assert bad.status is SolverStatus.FAILED
    assert not bad.ok


def test_hold_step_follows_the_jacobian_sparsity():
    c = started(two_tanks())
    ocp = c.ocp
    assert ocp.hold_step.sparsity_out(1).nnz() == 2  # the case the scatter is for
    x, u = np.array([0.3, 0.6]), np.array([0.2, -0.1])
    top, jac = ocp.hold(x, u)
    ref_top, ref_jac = ocp.hold_step(x, u)
    np.testing.assert_array_equal(top, np.asarray(ref_top).ravel())
    np.testing.assert_array_equal(jac, np.asarray(ref_jac))
    assert jac[0, 0] > 0 and jac[1, 1] > 0 and jac[0, 1] == 0 and jac[1, 0] == 0


def test_a_pickled_problem_solves_the_same():
    c = started(tank())
    ocp = c.ocp
    other = pickle.loads(pickle.dumps(ocp))  # the buffers and the lock are rebuilt
    N = c.settings.horizon
    x0, u_prev = np.array([0.9]), np.ones(1)
    args = (x0, np.full((N, 1), 1.3), np.array([1.3]), u_prev)
    guess = (np.tile(x0, (N + 1, 1)), np.tile(u_prev, (N, 1)))
    np.testing.assert_array_equal(other.solve(*args, guess).u, ocp.solve(*args, guess).u)
    x, u = np.array([0.9]), np.array([0.4])
    np.testing.assert_array_equal(other.hold(x, u)[1], ocp.hold(x, u)[1])
