"""The exact NIMC on a plant not affine in u, compiled (an unrolled Newton inverse).

engine="auto" runs the root-finding inverse as a fixed number of Newton iterations in
SX started from the previous input, checks every sample against the Python path's
root-finder after the run and replays on the Python path where a sample disagrees.
"""

import functools

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse, _inverse_models
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import AGREEMENT_RTOL, PlantInverse, inverse_agrees, newton_inverse
from nimc_toolbox.references import square

from ..own_plants import squared_heater as _heater
from ..own_plants import tanh_stage as _stage

CASES = {
    "heater": (_heater, design_filter(6.0, order=1), square(335.0, 365.0, 2.0), 0.01, 4.0),
    "stage": (_stage, design_filter(0.05, 0.9), square(0.007, 0.013, 0.02), 1e-4, 0.04),
}


def _runs(name, engine, plant=None):
    make, F, ref, dt, t_final = CASES[name]
    model = make()
    plant = model if plant is None else plant
    return simulate(plant, NIMC(F, ExactInverse(model)), ref, dt, t_final, engine=engine)


@pytest.mark.parametrize("name", ["heater", "stage"])
def test_auto_compiles_and_matches_the_python_run(name):
    py = _runs(name, "numpy")
    cc = _runs(name, "auto")
    assert py.meta["engine"] == "python"
    assert cc.meta["engine"] == "casadi"  # the old code ran it on the Python path
    assert py.verdict.kind == cc.verdict.kind and not cc.diverged
    assert cc.u.shape == py.u.shape
    np.testing.assert_allclose(cc.u, py.u, rtol=1e-12, atol=0)
    np.testing.assert_allclose(cc.y, py.y, rtol=1e-12, atol=0)


def test_drifted_plant_compiles_and_matches():
    plant = _heater().with_parameters(g=35.0)
    py = _runs("heater", "numpy", plant)
    cc = _runs("heater", "auto", plant)
    assert cc.meta["engine"] == "casadi"
    np.testing.assert_allclose(cc.u, py.u, rtol=1e-12, atol=0)


def test_too_few_iterations_replay_on_the_python_path(monkeypatch):
    """One Newton iteration does not converge: the check fails and Python replays."""
    py = _runs("stage", "numpy")
    one = functools.partial(newton_inverse, iterations=1)
    monkeypatch.setattr(_inverse_models, "newton_inverse", one)
    cc = _runs("stage", "auto")
    assert cc.meta["engine"].startswith("python (the compiled run failed: the unrolled Newton")
    np.testing.assert_array_equal(cc.u, py.u)
    np.testing.assert_array_equal(cc.y, py.y)


def test_agreement_check_finds_a_moved_root():
    plant = _heater()
    py = _runs("heater", "numpy")
    D = py.signals["features"]
    roots = py.signals["u_command"]
    assert inverse_agrees(PlantInverse(plant), D, roots)[0] is None
    moved = roots.copy()
    moved[40] *= 1.0 + 1e3 * AGREEMENT_RTOL  # another number than the root-finder's
    bad, worst = inverse_agrees(PlantInverse(plant), D, moved)
    assert bad == 41 and worst > AGREEMENT_RTOL
    moved = roots.copy()
    moved[0] += 1e-6  # sample 1: the Python inverse itself
    assert inverse_agrees(PlantInverse(plant), D, moved)[0] == 1
    lost = np.zeros(len(roots), dtype=bool)
    lost[40] = True  # "no root" where the Python path's search finds one
    assert inverse_agrees(PlantInverse(plant), D, roots, lost)[0] == 41


def test_unrolled_inverse_starts_from_the_steady_input():
    """From u = 0 (singular for u^2) it starts at the steady input: the positive root."""
    plant = _heater()
    f = newton_inverse(plant)
    d = [350.0, 2.0]  # tau T' + T - 300 = 54 = 50 u^2
    u, authority, accepted = f(d, [0.0], plant.p)
    assert float(accepted) == 1.0
    np.testing.assert_allclose(float(u), np.sqrt(54.0 / 50.0), rtol=1e-12)
    assert float(authority) > 0
    u, _, accepted = f([290.0, 0.0], [0.5], plant.p)  # cooling: no real root
    assert float(accepted) == 0.0


def test_saturating_where_no_root_compiles_and_matches():
    """Under u_limit the heater's cooling steps have no root: the input saturates at 0.

    The lost samples are found again after the run and the Python path's whole search
    must find no root there too; the old code ran it on the Python path.
    """
    make, _, ref, dt, t_final = CASES["heater"]
    F = design_filter(0.5, order=1)  # faster than the heater cools by itself
    runs = {
        engine: simulate(
            make(), NIMC(F, ExactInverse(make()), u_limit=3.0), ref, dt, t_final, engine=engine
        )
        for engine in ("numpy", "auto")
    }
    py, cc = runs["numpy"], runs["auto"]
    assert cc.meta["engine"] == "casadi"
    assert "inverse_lost" not in cc.signals  # the step's helper signal is not the user's
    assert py.signals["saturated"].any() and (py.u[1:] == 0.0).any()  # some were lost
    np.testing.assert_allclose(cc.u, py.u, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(cc.y, py.y, rtol=1e-12, atol=0)


def test_unrolled_inverse_accepts_what_the_root_search_accepts():
    """A flat tanh: Newton stops on its step (1e-12) at |f| = 1.5e-9, which the Python
    path's root search accepts (1e-9 (1 + max|D| + max|u|)) though its warm call's
    stricter test (1e-9 (1 + max(|D|, |u|))) does not; the unrolled inverse must too."""
    plant = _stage()
    # sample 1453 of bench_compare's stage run (level-major: x, x', x''), its last root
    d = [0.006994212089967724, -0.0009818054628312175, 0.21651453332473108]
    last = 0.36499167897604784
    py = PlantInverse(plant)
    py.last_root = np.array([last])
    u_py = py(np.array(d).reshape(3, 1).T)
    assert u_py[0] == 0.3649900398720243
    f = float(plant.residual_function(d, u_py, plant.p))
    assert 1e-9 * (1 + max(max(map(abs, d)), abs(u_py[0]))) < abs(f)  # the warm test fails
    u, _, accepted = newton_inverse(plant)(d, [last], plant.p)
    assert float(accepted) == 1.0
    assert float(u) == u_py[0]


def test_export_and_python_control_refuse_the_checked_step(tmp_path):
    """Their step would run the fixed iterations without the check after the run."""
    from nimc_toolbox.codegen import export_c
    from nimc_toolbox.controllers import controller_iosys
    from nimc_toolbox.exceptions import NotCompilableError

    make, F, *_ = CASES["heater"]
    controller = NIMC(F, ExactInverse(make()))
    with pytest.raises(NotCompilableError, match="checked against the Python path"):
        export_c(controller, tmp_path / "c", 0.01, [350.0])
    with pytest.raises(NotCompilableError, match="checked against the Python path"):
        controller_iosys(controller, 0.01, [350.0])
