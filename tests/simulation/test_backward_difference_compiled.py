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
from nimc_toolbox.simulation import _seed_engine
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
    assert py.meta["engine"] == "python" and "newton_check" not in py.meta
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
    cc = _run(plant, make, "auto")
    check = cc.meta["newton_check"]
    assert check["iterations"] == 1 and check["unconverged_samples"] > 0
    assert check["ran_on"] == "python"
    assert cc.meta["engine"].startswith("python (the compiled run failed: its 1 Newton")
    np.testing.assert_array_equal(cc.y, py.y)  # the root-finder's run, bit for bit
    np.testing.assert_array_equal(cc.u, py.u)


def test_engine_python_keeps_the_root_finder():
    plant = seed_plant("pendulum")
    for engine, ran in (("python", "python-translated"), ("numpy", "python")):
        res = _run(plant, lambda: NIMC(F, ExactInverse(plant)), engine, t_final=0.5)
        assert res.meta["engine"] == ran and "newton_check" not in res.meta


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
