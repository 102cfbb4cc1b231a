"""The caches behind a compiled run's small fixed cost (issue 32) never return a stale result.

The RK4-vs-CVODES check is reused only inside the region an earlier check covered, for
the same RK4 step and parameters; the NIMC step, its blocks and the filter's run are
shared only by equal numbers.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.filters import DiscreteFilter, design_filter
from nimc_toolbox.plants import (
    RK_CHECK_TOLERANCE,
    checked_step_error,
    clear_check_cache,
    make_stepper,
    rk_step_error,
)
from nimc_toolbox.references import square

from ..own_plants import square_input, stiff_plant


@pytest.fixture(autouse=True)
def _fresh_cache():
    clear_check_cache()
    yield
    clear_check_cache()


def test_check_is_reused_inside_its_region_with_this_runs_ranges():
    # a = 10, 4 substeps: the one-step error is 1.5e-10 of the range (measured), a pass
    stepper = make_stepper(stiff_plant(), 0.01, "rk")
    U = square_input()
    first = checked_step_error(stepper, U, np.zeros(1))
    assert not first.reused
    assert 0.0 < first.error <= RK_CHECK_TOLERANCE
    assert first.error == pytest.approx(rk_step_error(stepper, U, np.zeros(1)), rel=1e-12)
    inside = checked_step_error(stepper, 0.9 * U, np.zeros(1))
    assert inside.reused
    # the earlier run's absolute differences over this run's (smaller) range
    assert inside.error > first.error


def test_check_is_measured_again_when_the_run_leaves_the_region():
    stepper = make_stepper(stiff_plant(), 0.01, "rk")
    U = square_input()
    checked_step_error(stepper, U, np.zeros(1))
    outside = checked_step_error(stepper, 1.2 * U, np.zeros(1))
    assert not outside.reused
    assert outside.error == pytest.approx(rk_step_error(stepper, 1.2 * U, np.zeros(1)), rel=1e-12)
    # inside the box of a slow run but faster in one sample: measured again too
    clear_check_cache()
    t = np.arange(400) * 0.01
    slow = (0.5 * np.sin(2 * np.pi * t / 4.0))[:, None]
    assert not checked_step_error(stepper, slow, np.zeros(1)).reused
    assert checked_step_error(stepper, 0.9 * slow, np.zeros(1)).reused
    assert not checked_step_error(stepper, square_input(level=0.3), np.zeros(1)).reused


def test_a_run_with_small_ranges_is_not_passed_on_an_earlier_runs_numbers():
    stepper = make_stepper(stiff_plant(), 0.01, "rk")
    U = square_input()
    checked_step_error(stepper, U, np.zeros(1))
    # inside the box, slower, but its range is 1 % of the first's: the stored absolute
    # differences over that range (1.5e-8) fail, so it is checked on its own samples
    small = checked_step_error(stepper, 0.01 * U, np.zeros(1))
    assert not small.reused
    assert small.error == rk_step_error(stepper, 0.01 * U, np.zeros(1))


def test_other_parameters_or_dt_or_substeps_are_checked_anew():
    plant = stiff_plant()
    U = square_input()
    checked_step_error(make_stepper(plant, 0.01, "rk"), U, np.zeros(1))
    other_p = make_stepper(plant.with_parameters(a=10.5), 0.01, "rk")
    assert not checked_step_error(other_p, 0.9 * U, np.zeros(1)).reused
    other_dt = make_stepper(plant, 0.011, "rk")
    assert not checked_step_error(other_dt, 0.9 * U, np.zeros(1)).reused
    other_m = make_stepper(plant, 0.01, "rk", number_of_finite_elements=16)
    assert not checked_step_error(other_m, 0.9 * U, np.zeros(1)).reused
    assert checked_step_error(make_stepper(plant, 0.01, "rk"), 0.9 * U, np.zeros(1)).reused


def test_compiled_run_hands_the_check_the_states_it_advanced():
    # the compiled loop's states give the check the replay's error, to round-off
    plant, F = stiff_plant(30.0), design_filter(1.0, order=1)
    ref = square(-0.5, 0.5, 2.0)
    run = simulate(plant, NIMC(F, ExactInverse(plant)), ref, 0.01, 4.0, engine="casadi")
    clear_check_cache()
    py = simulate(plant, NIMC(F, ExactInverse(plant)), ref, 0.01, 4.0, engine="numpy")
    assert run.meta["engine"] == "casadi" and py.meta["engine"] == "python"
    checks = [r.meta["integrator_check"]["attempts"] for r in (run, py)]
    assert [len(c) for c in checks] == [2, 2]  # 4 substeps are not enough here, 16 are
    for compiled, replayed in zip(*checks, strict=True):
        assert not compiled["reused"] and not replayed["reused"]
        assert compiled["step_error"] == pytest.approx(replayed["step_error"], rel=1e-6)
    assert checks[0][0]["step_error"] > RK_CHECK_TOLERANCE


def test_repeated_runs_are_the_same_numbers_as_a_fresh_process_would_give(readme_tank):
    tank, ref = readme_tank(), square(0.8, 1.6, 10.0)
    inverse = ExactInverse(tank)
    first = simulate(tank, NIMC(design_filter(2.0, order=1), inverse), ref, 0.01, 20.0)
    again = simulate(tank, NIMC(design_filter(2.0, order=1), inverse), ref, 0.01, 20.0)
    assert again.meta["integrator_check"]["attempts"][0]["reused"]
    np.testing.assert_array_equal(first.y, again.y)
    np.testing.assert_array_equal(first.y_d, again.y_d)
    # other numbers of the same structure: a run of its own, as the Python path gives it
    slow = simulate(tank, NIMC(design_filter(3.0, order=1), inverse), ref, 0.01, 20.0)
    py = simulate(
        tank, NIMC(design_filter(3.0, order=1), inverse), ref, 0.01, 20.0, "rk", engine="numpy"
    )
    assert slow.meta["engine"] == "casadi"
    assert np.max(np.abs(slow.y - first.y)) > 1e-3
    np.testing.assert_allclose(slow.y, py.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(slow.y_d, py.y_d, rtol=0, atol=1e-12)


def test_the_step_is_shared_by_equal_numbers_only(readme_tank):
    tank = readme_tank()
    inverse = ExactInverse(tank)
    y0 = np.array([1.0])

    def step(ts: float, inv: ExactInverse = inverse):
        c = NIMC(design_filter(ts, order=1), inv)
        c.reset(0.01, y0)
        return c.casadi_step().function

    assert step(2.0) is step(2.0)
    assert step(2.5) is not step(2.0)
    assert step(2.0, ExactInverse(tank.with_parameters(k=0.7))) is not step(2.0)


def test_exact_inverse_function_follows_a_replaced_plant(readme_tank):
    tank = readme_tank()
    inverse = ExactInverse(tank)
    D = np.array([[1.0, 0.1]])
    before = float(inverse.casadi_function()(D)[0])
    inverse.plant = tank.with_parameters(k=0.9)
    inverse._phi = type(inverse._phi)(inverse.plant)
    after = float(inverse.casadi_function()(D)[0])
    np.testing.assert_allclose(after, inverse(D)[0], rtol=1e-12)
    assert after != before


def test_fuzzy_inverse_function_follows_its_models_numbers(readme_tank):
    from nimc_toolbox.design import identify

    tank = readme_tank()
    inverse = identify(tank, design_filter(2.0, order=1)).inverse
    D = np.array([[1.2, 0.05]])
    f1 = inverse.casadi_function()
    assert inverse.casadi_function() is f1
    inverse.models[0].theta_ = inverse.models[0].theta_ + 0.01  # the model refitted
    f2 = inverse.casadi_function()
    assert f2 is not f1
    np.testing.assert_allclose(float(f2(D)[0]), inverse(D)[0], rtol=1e-12)
    # the RLS covariance is no part of the function, nor of its key (78 MB at 3125 rules)
    inverse.models[0].Q_ = 2.0 * inverse.models[0].Q_
    assert inverse.casadi_function() is f2
    from nimc_toolbox.controllers._fuzzy_inverse import _fingerprint

    assert len(pickle.dumps(_fingerprint(np.zeros(10**6)))) < 500
    assert _fingerprint(np.zeros(3)) != _fingerprint(np.array([0.0, 0.0, 1e-300]))


def test_filter_run_of_one_structure_uses_each_filters_own_numbers():
    e = np.random.default_rng(0).normal(size=(700, 2))
    for ts in (1.0, 2.0):
        F = [design_filter(ts, 0.8), design_filter(1.5 * ts, 0.9)]
        f = DiscreteFilter(F, 0.01)
        np.testing.assert_allclose(f.run_casadi(e), f.run(e), rtol=0, atol=1e-12)


def test_feature_maps_are_shared_by_equal_numbers_only():
    from nimc_toolbox.controllers._features import FeatureMap

    a = FeatureMap.robust(2, 0.01, 10.0)
    assert FeatureMap.robust(2, 0.01, 10.0) is a
    for other in (
        FeatureMap.robust(2, 0.01, 20.0),
        FeatureMap.robust(2, 0.02, 10.0),
        FeatureMap.robust_from_state(2, 0.01, 10.0),
        FeatureMap.dissertation(2, 0.01),
    ):
        assert other is not a
    assert not np.array_equal(a.A_w, FeatureMap.robust(2, 0.01, 20.0).A_w)
