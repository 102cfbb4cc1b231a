"""The C loop (simulation/_c_loop.py) driven directly, against the Python loop of simulate.

simulate routes only the adaptive NIMC there; the driver itself takes any compiled
controller, so a non-adaptive one checks its timing, stopping rule and recording
without the RLS update in the way.
"""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.exceptions import CompileCacheWarning
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import make_stepper, seed_plant
from nimc_toolbox.references import reference_signal
from nimc_toolbox.simulation import _c_loop as c_loop
from nimc_toolbox.simulation import _jit as jit

pytestmark = pytest.mark.skipif(jit.c_compiler() is None, reason="no C compiler on PATH")

F = design_filter(1.5, 0.9)
DT = 0.01


def c_run(plant, controller, t_final, bound=1e6):
    """The C loop over the run simulate(engine="python") makes, from the same start."""
    ref = simulate(plant, controller, "square", DT, t_final, "rk", engine="python", bound=bound)
    stepper = make_stepper(plant, DT, "rk")
    stepper.reset(np.r_[ref.y[0], 0.0])
    controller.reset(DT, ref.y[0].copy())
    step = controller.casadi_step()
    N = round(t_final / DT)
    r = reference_signal("square", plant, np.arange(N + 1) * DT)
    z0 = np.concatenate([stepper.internal_state, step.x0, ref.y[0]])
    sources = c_loop.loop_sources(stepper.step_function, step, DT)
    run = c_loop.run_c_loop(
        sources, stepper.step_function, step, z0, r, np.zeros_like(r), plant.p, bound=bound
    )
    return ref, run, step


def test_the_c_loop_runs_the_python_loop(monkeypatch, tmp_path):
    monkeypatch.setenv("NIMC_CACHE_DIR", str(tmp_path))
    plant = seed_plant("inverted_pendulum", "4.2")
    ref, run, step = c_run(plant, NIMC(F, ExactInverse(seed_plant("inverted_pendulum"))), 5.0)
    assert run.engine == "casadi-c-loop" and run.u.shape == (500, 1)
    np.testing.assert_allclose(run.u, ref.u[1:], rtol=0, atol=1e-9 * np.abs(ref.u).max())
    np.testing.assert_allclose(run.y, ref.y[1:], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(run.fault, 0.0)
    e = step.unpack(run.signals)["e"]
    np.testing.assert_allclose(e, ref.signals["e"], rtol=0, atol=1e-9)
    assert len(list(tmp_path.glob("c_loop_*.so"))) == 1


def test_the_c_loop_stops_at_the_sample_that_leaves_the_bound(monkeypatch, tmp_path):
    monkeypatch.setenv("NIMC_CACHE_DIR", str(tmp_path))
    plant = seed_plant("inverted_pendulum", "4.2")
    ref, run, _ = c_run(plant, NIMC(F, ExactInverse(seed_plant("inverted_pendulum"))), 5.0, 0.15)
    assert ref.diverged
    k = round(ref.t_diverged / DT)
    assert run.u.shape[0] == k  # the bad sample is the last one recorded
    assert abs(run.y[-1, 0]) > 0.15 >= np.abs(run.y[:-1]).max()
    np.testing.assert_allclose(run.y[-1], ref.y[k], rtol=1e-9)


def test_a_second_build_is_the_cached_library(monkeypatch, tmp_path):
    monkeypatch.setenv("NIMC_CACHE_DIR", str(tmp_path))
    plant = seed_plant("inverted_pendulum")
    c = NIMC(F, ExactInverse(plant))
    c.reset(DT, np.zeros(1))
    stepper = make_stepper(plant, DT, "rk")
    sources = c_loop.loop_sources(stepper.step_function, c.casadi_step(), DT)
    first = c_loop.build_library(sources)
    stamp = first.stat().st_mtime_ns
    again = c_loop.build_library(dict(sources))
    assert again == first and again.stat().st_mtime_ns == stamp
    broken = dict(sources, **{"nimc_loop_driver.c": "this is not C"})
    with pytest.raises(RuntimeError, match="did not compile"):
        c_loop.build_library(broken)
    assert len(list(tmp_path.glob("c_loop_*.so"))) == 1  # nothing half-written


def test_an_unwritable_cache_means_no_c_loop_not_an_error(monkeypatch, tmp_path):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    monkeypatch.setenv("NIMC_CACHE_DIR", str(blocker / "jit"))
    plant = seed_plant("inverted_pendulum")
    c = NIMC(F, ExactInverse(plant))
    c.reset(DT, np.zeros(1))
    stepper = make_stepper(plant, DT, "rk")
    with pytest.warns(CompileCacheWarning, match="another engine"):
        lib = c_loop.build_library(c_loop.loop_sources(stepper.step_function, c.casadi_step(), DT))
    assert lib is None
