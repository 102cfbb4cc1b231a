"""The default integrator ``"rk_checked"``: RK4 that compiles, checked against CVODES."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, PID, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import RK_CHECK_TOLERANCE, make_stepper, rk_step_error
from nimc_toolbox.references import square

from ..own_plants import stiff_plant


def test_default_run_compiles_and_matches_cvodes(readme_tank):
    tank, F = readme_tank(), design_filter(2.0, order=1)
    ref = square(0.8, 1.6, 10.0)
    run = simulate(tank, NIMC(F, ExactInverse(tank), u_limit=[(0.0, 5.0)]), ref, 0.01, 20.0)
    ref_run = simulate(
        tank, NIMC(F, ExactInverse(tank), u_limit=[(0.0, 5.0)]), ref, 0.01, 20.0, "cvodes"
    )
    assert run.meta["integrator"] == "rk_checked"
    assert run.meta["engine"] == "casadi"
    assert ref_run.meta["engine"] == "python"
    check = run.meta["integrator_check"]
    assert check["ran_on"] == "rk" and check["substeps"] == 4
    assert 0.0 <= check["attempts"][0]["step_error"] <= RK_CHECK_TOLERANCE
    # 2,000 samples: the outputs stay within 1e-8 of the span (measured 4.4e-10)
    np.testing.assert_allclose(run.y, ref_run.y, rtol=0, atol=1e-8 * 0.8)
    np.testing.assert_allclose(run.mse, ref_run.mse, rtol=1e-5)


@pytest.mark.parametrize("a", [100.0, 300.0])
def test_stiff_plant_gets_more_substeps_and_keeps_cvodes_accuracy(a):
    plant, F = stiff_plant(300.0).with_parameters(a=a), design_filter(1.0, order=1)
    ref = square(-0.5, 0.5, 2.0)
    run = simulate(plant, PID(F, kp=0.5, ki=5.0, kd=0.0), ref, 0.01, 4.0)
    check = run.meta["integrator_check"]
    first = check["attempts"][0]
    assert first["substeps"] == 4 and first["step_error"] > RK_CHECK_TOLERANCE
    assert len(check["attempts"]) >= 2
    cv = simulate(plant, PID(F, kp=0.5, ki=5.0, kd=0.0), ref, 0.01, 4.0, "cvodes")
    np.testing.assert_allclose(run.y, cv.y, rtol=0, atol=1e-9)  # measured 8.6e-11 (a=100)
    m = check["substeps"]
    if check["ran_on"] == "cvodes":
        assert m is None and run.meta["engine"] == "python"
        return
    assert check["attempts"][-1]["step_error"] <= RK_CHECK_TOLERANCE
    # the accepted attempt is a clean run with that count, from the controller's start
    again = simulate(
        plant, PID(F, kp=0.5, ki=5.0, kd=0.0), ref, 0.01, 4.0, "rk", number_of_finite_elements=m
    )
    np.testing.assert_array_equal(run.y, again.y)
    np.testing.assert_array_equal(run.u, again.u)


def test_step_error_falls_with_substeps():
    plant = stiff_plant(300.0)
    U = np.tile([[0.5], [-0.5]], (50, 1))
    x0 = np.array([0.0])
    coarse = rk_step_error(make_stepper(plant, 0.01, "rk", number_of_finite_elements=4), U, x0)
    fine = rk_step_error(make_stepper(plant, 0.01, "rk", number_of_finite_elements=16), U, x0)
    assert fine < coarse / 50.0
    assert fine < 1e-5  # measured 1.9e-6 (coarse: see the ratio)


def test_given_substeps_are_the_first_tried(readme_tank):
    tank, F = readme_tank(), design_filter(2.0, order=1)
    run = simulate(
        tank,
        NIMC(F, ExactInverse(tank)),
        square(0.8, 1.6, 10.0),
        0.01,
        2.0,
        number_of_finite_elements=8,
    )
    assert run.meta["integrator_check"]["attempts"][0]["substeps"] == 8


def test_bad_substeps_option_is_named(readme_tank):
    with pytest.raises(Exception, match=r"number_of_finite_elements|refused"):
        simulate(
            readme_tank(),
            NIMC(design_filter(2.0, order=1), ExactInverse(readme_tank())),
            "square",
            0.01,
            1.0,
            number_of_finite_elements=-1,
        )


def test_past_the_last_count_the_run_is_made_on_cvodes(monkeypatch):
    import nimc_toolbox.simulation._checked as checked

    monkeypatch.setattr(checked, "RK_SUBSTEPS", (4,))
    plant, F = stiff_plant(300.0), design_filter(1.0, order=1)
    ref = square(-0.5, 0.5, 2.0)
    pid = PID(F, kp=0.5, ki=5.0, kd=0.0)
    run = simulate(plant, pid, ref, 0.01, 2.0)
    check = run.meta["integrator_check"]
    assert check["ran_on"] == "cvodes" and check["substeps"] is None
    cv = simulate(plant, PID(F, kp=0.5, ki=5.0, kd=0.0), ref, 0.01, 2.0, "cvodes")
    np.testing.assert_array_equal(run.y, cv.y)
    np.testing.assert_array_equal(run.u, cv.u)


class _Remembering:
    """A P controller whose reset keeps a count of its runs (state reset leaves alone)."""

    def __init__(self) -> None:
        self.runs = 0

    def reset(self, dt: float, y0: np.ndarray) -> None:
        self.runs += 1

    def step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        return 0.5 * (np.asarray(r) - np.asarray(y)) + np.asarray(r) + 1e-3 * self.runs


def test_a_second_attempt_starts_from_the_controller_the_caller_gave():
    plant = stiff_plant(300.0).with_parameters(a=100.0)
    ref = square(-0.5, 0.5, 2.0)
    ctrl = _Remembering()
    run = simulate(plant, ctrl, ref, 0.01, 2.0)
    check = run.meta["integrator_check"]
    assert len(check["attempts"]) >= 2  # the first count failed the check
    assert ctrl.runs == 1  # every attempt started from the caller's controller
    again = simulate(
        plant, _Remembering(), ref, 0.01, 2.0, "rk", number_of_finite_elements=check["substeps"]
    )
    np.testing.assert_array_equal(run.u, again.u)


def test_the_check_reads_a_state_space_plant_in_its_own_state():
    from nimc_toolbox.plants import StateSpacePlant

    plant = StateSpacePlant.from_state_space(
        lambda x, u, p: ca.vertcat(x[1], -2.0 * x[1] - x[0] + u),
        lambda x, p: x[0] + 0.1 * x[1],
        states=["a", "b"],
        inputs=["u"],
        outputs=["y"],
    )
    U = np.tile([[1.0], [-1.0]], (40, 1))
    x0 = np.zeros(2)
    coarse = rk_step_error(make_stepper(plant, 0.01, "rk"), U, x0)
    fine = rk_step_error(make_stepper(plant, 0.01, "rk", number_of_finite_elements=16), U, x0)
    # 4 and 16 substeps were both 1.05e-9 of the range from CVODES: its own noise
    assert coarse == 0.0 and fine == 0.0
    run = simulate(plant, PID(design_filter(2.0, 0.9), kp=2.0, ki=1.0, kd=0.5), "square", 0.01, 4.0)
    assert run.meta["engine"] == "casadi"
    assert run.meta["integrator_check"]["substeps"] == 4
