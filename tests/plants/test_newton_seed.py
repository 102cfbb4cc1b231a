"""The backward-difference step unrolled into SX (NewtonSeedStepper) against the root-finder."""

import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.plants import (
    NewtonSeedStepper,
    SeedStepper,
    newton_unconverged,
    seed_plant,
    van_de_vusse,
)


def _inputs(plant, n=1500, seed=0):
    rng = np.random.default_rng(seed)
    scale = 5.0 if plant.n_outputs == 2 else 1.0
    return scale * rng.uniform(-1.0, 1.0, (n, plant.n_outputs))


@pytest.mark.parametrize("name", ["inverted_pendulum", "van_der_pol", "cylindrical_robot"])
def test_unrolled_newton_gives_the_root_finders_run(name):
    # open loop under random inputs: the inverted pendulum falls and swings, so a step
    # that stopped elsewhere than the root-finder (1e-12 apart) grows to 1e-8 by the end
    plant = seed_plant(name, "4.3")
    U = _inputs(plant)
    y_ref, x_ref = SeedStepper(plant, 0.01).run(U)
    fast = NewtonSeedStepper(plant, 0.01)
    assert fast.step_function.is_a("SXFunction")
    y, x = fast.run(U)
    # one output: bit for bit; the robot's 2x2 solve rounds differently
    tol = 0.0 if plant.n_outputs == 1 else 1e-12 * np.abs(y_ref).max()
    np.testing.assert_allclose(y, y_ref, rtol=0, atol=tol)
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=max(tol, 1e-9 * np.abs(x_ref).max()))
    assert newton_unconverged(fast, y, U, np.zeros(plant.n_states)).size == 0


def test_step_on_the_loop_path_matches_run():
    plant = seed_plant("van_der_pol")
    U = _inputs(plant, 50)
    fast = NewtonSeedStepper(plant, 0.01)
    y_run, _ = fast.run(U)
    fast.reset()
    stepped = [fast.step(u) for u in U]
    np.testing.assert_array_equal(np.array(stepped), y_run[1:])


def test_too_few_iterations_are_caught_by_the_check():
    # a made-up non-converging case: one Newton iteration per sample
    plant = seed_plant("inverted_pendulum", "4.3")
    U = _inputs(plant, 400)
    y_one, _ = NewtonSeedStepper(plant, 0.01, iterations=1).run(U)
    bad = newton_unconverged(SeedStepper(plant, 0.01), y_one, U, np.zeros(plant.n_states))
    assert bad.size > 0 and bad.min() >= 1 and bad.max() <= U.shape[0]
    y_ok, _ = NewtonSeedStepper(plant, 0.01).run(U)
    assert newton_unconverged(SeedStepper(plant, 0.01), y_ok, U, np.zeros(2)).size == 0
    # a run that left the finite numbers is not converged either
    y_nan = y_ok.copy()
    y_nan[100] = np.nan
    assert 100 in newton_unconverged(SeedStepper(plant, 0.01), y_nan, U, np.zeros(2))


def test_bad_arguments():
    with pytest.raises(InvalidParameterError, match="iterations"):
        NewtonSeedStepper(seed_plant("pendulum"), 0.01, iterations=0)
    with pytest.raises(InvalidParameterError, match="state-space"):
        NewtonSeedStepper(van_de_vusse(), 0.01)
