"""``integrator="backward_difference"`` on the compiled engines, checked after the run.

engine="auto" runs the seed stepper's root-finder step unrolled into SX
(NewtonSeedStepper) in the compiled loop, checks every sample against the root-finder's
stopping rule and replays on the Python path (the root-finder) where it fails.
"""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.experiments.reproduction._builders import build_controller, identify_for
from nimc_toolbox.experiments.reproduction._scenarios import Scenario
from nimc_toolbox.experiments.reproduction._specs import plant_spec
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.simulation import _runner, _seed_engine
from nimc_toolbox.simulation._jit import c_compiler

F = design_filter(1.5, 0.9)


def _run(plant, make, engine, t_final=5.0, **kw):
    return simulate(
        plant, make(), "square", 0.01, t_final, "backward_difference", engine=engine, **kw
    )


@pytest.mark.parametrize("name", ["van_der_pol", "cylindrical_robot"])
def test_auto_compiles_and_matches_the_python_run(name):
    plant = seed_plant(name, "4.2")
    model = seed_plant(name)

    def make():
        return NIMC(F, ExactInverse(model), formulation="dissertation")

    py = _run(plant, make, "numpy")
    cc = _run(plant, make, "auto")
    assert py.meta["engine"] == "python"
    # the Python path runs the unrolled step on a single-output plant, the root-finder else
    assert ("newton_check" in py.meta) == (plant.n_outputs == 1)
    assert cc.meta["engine"].startswith("casadi")
    check = cc.meta["newton_check"]
    assert check["ran_on"] == "compiled" and check["unconverged_samples"] == 0
    assert cc.y.shape == py.y.shape
    np.testing.assert_allclose(cc.y, py.y, rtol=0, atol=1e-12 * (1 + np.abs(py.y).max()))
    np.testing.assert_allclose(cc.u, py.u, rtol=0, atol=1e-10 * (1 + np.abs(py.u).max()))
    np.testing.assert_allclose(cc.mse, py.mse, rtol=1e-6)


def test_an_unconverged_compiled_run_is_replayed_on_the_root_finder(monkeypatch):
    # a made-up non-converging case: one Newton iteration per sample
    monkeypatch.setattr(_seed_engine, "ITERATIONS", 1)
    plant = seed_plant("inverted_pendulum", "4.3")

    def make():
        return NIMC(F, ExactInverse(seed_plant("inverted_pendulum")), formulation="dissertation")

    py = _run(plant, make, "numpy")
    assert py.meta["newton_check"]["replayed"]  # the Python path's unrolled step too
    cc = _run(plant, make, "auto")
    check = cc.meta["newton_check"]
    assert check["iterations"] == 1 and check["unconverged_samples"] > 0
    assert check["ran_on"] == "python"
    assert cc.meta["engine"].startswith("python (the compiled run failed: its 1 Newton")
    np.testing.assert_array_equal(cc.y, py.y)  # the root-finder's run, bit for bit
    np.testing.assert_array_equal(cc.u, py.u)


@pytest.mark.parametrize("name", ["pendulum", "van_der_pol", "inverted_pendulum"])
def test_python_path_runs_the_unrolled_step_bit_for_bit(monkeypatch, name):
    # single output: the unrolled Newton step in Python floats, checked after the run,
    # is the root-finder's run bit for bit (and several times cheaper a sample)
    plant, model = seed_plant(name, "4.2"), seed_plant(name)

    def make():
        return NIMC(F, ExactInverse(model), formulation="dissertation")

    fast = {e: _run(plant, make, e, t_final=2.0) for e in ("python", "numpy")}
    monkeypatch.setattr(_runner, "python_seed_stepper", lambda *a: None)  # the root-finder
    slow = {e: _run(plant, make, e, t_final=2.0) for e in ("python", "numpy")}
    for engine, ran in (("python", "python-translated"), ("numpy", "python")):
        check = fast[engine].meta["newton_check"]
        assert fast[engine].meta["engine"] == ran and check["ran_on"] == "python"
        assert not check["replayed"] and check["unconverged_samples"] == 0
        assert "newton_check" not in slow[engine].meta
        np.testing.assert_array_equal(fast[engine].y, slow[engine].y)
        np.testing.assert_array_equal(fast[engine].u, slow[engine].u)


def test_python_path_keeps_the_root_finder_for_two_outputs():
    plant = seed_plant("cylindrical_robot")
    res = _run(plant, lambda: NIMC(F, ExactInverse(plant)), "numpy", t_final=0.2)
    assert res.meta["engine"] == "python" and "newton_check" not in res.meta


@pytest.mark.skipif(c_compiler() is None, reason="no C compiler for the C loop")
def test_adaptive_dissertation_loop_compiles_on_backward_differences():
    # the reproduction's adaptive loop: the dissertation formulation keeps a one-sample
    # learning window, whose symbolic step sliced a 1 x 1 buffer to 1 x 0 and raised
    spec = plant_spec("pendulum")
    ident = identify_for(spec, "dissertation")
    sc = Scenario("pendulum", "4.2", t_final=5.0)

    def make():
        return build_controller("adaptive", sc, "dissertation", ident)

    py = _run(sc.plant, make, "python")
    cc = _run(sc.plant, make, "auto")
    assert cc.meta["engine"] == "casadi-c-loop"
    assert cc.meta["newton_check"]["ran_on"] == "compiled"
    assert len(py.events()) > 0 and cc.events() == py.events()
    np.testing.assert_allclose(cc.y, py.y, rtol=0, atol=1e-9 * (1 + np.abs(py.y).max()))
