"""Steps built once per structure and shared: the results are those of a fresh build."""

from __future__ import annotations

import numpy as np
import pytest

import nimc_toolbox.filters._discrete as discrete
import nimc_toolbox.plants._steppers as steppers
from nimc_toolbox import simulate
from nimc_toolbox.controllers import PIDFLC
from nimc_toolbox.filters import DiscreteFilter, design_filter
from nimc_toolbox.plants import make_stepper
from nimc_toolbox.references import square

from ..own_plants import readme_tank


def _tank():
    return readme_tank(input_range=None)


def _pidflc(F, ke: float, ku: float) -> PIDFLC:
    return PIDFLC(F, kind="pid", ke=ke, kd=0.05, ku=ku, ki=0.3)


def test_pidflc_candidates_share_one_step_and_keep_their_own_gains():
    tank, F = _tank(), design_filter(2.0, order=1)
    ref = square(0.8, 1.6, 10.0)
    steps = []
    for ke, ku in [(1.0, 1.0), (3.0, 0.4)]:
        compiled = simulate(tank, _pidflc(F, ke, ku), ref, 0.01, 6.0, "rk", engine="casadi")
        python = simulate(tank, _pidflc(F, ke, ku), ref, 0.01, 6.0, "rk", engine="python")
        assert compiled.meta["engine"] == "casadi"
        np.testing.assert_allclose(compiled.y, python.y, rtol=0, atol=1e-12)
        np.testing.assert_allclose(compiled.u, python.u, rtol=0, atol=1e-12)
        c = _pidflc(F, ke, ku)
        c.reset(0.01, np.array([0.8]))
        steps.append(c.casadi_step())
    assert steps[0].function is steps[1].function
    assert not np.array_equal(steps[0].x0, steps[1].x0)  # the gains ride in the state


def test_filter_design_is_reused_only_for_the_same_filter_and_dt():
    F = design_filter(1.5, 0.9)
    a, b = DiscreteFilter(F, 0.01), DiscreteFilter(F, 0.01)
    c = DiscreteFilter(F, 0.02)
    assert a._G is b._G and c._G is not a._G
    with pytest.raises(ValueError, match="read-only"):
        a._G[0, 0] = 1.0
    e = np.sin(np.arange(300) * 0.05)
    out_b, out_c = b.run(e), c.run(e)
    discrete._DESIGNS.clear()
    np.testing.assert_array_equal(out_b, DiscreteFilter(F, 0.01).run(e))
    np.testing.assert_array_equal(out_c, DiscreteFilter(F, 0.02).run(e))
    # a filter's own state is its own
    a.reset(np.array([1.0]))
    np.testing.assert_array_equal(b.state, np.zeros_like(b.state))


def test_drifted_plant_shares_the_step_but_runs_with_its_own_parameters():
    tank = _tank()
    drifted = tank.with_parameters(k=0.9)
    U = np.full((200, 1), 0.7)
    x0 = np.array([1.0])
    s1, s2 = make_stepper(tank, 0.01, "rk"), make_stepper(drifted, 0.01, "rk")
    assert s1.step_function is s2.step_function
    y_nom, _ = s1.run(U, x0)
    y_dr, _ = s2.run(U, x0)
    s2.reset(x0)
    y_steps = np.array([s2.step(u) for u in U])
    steppers._BUILT.clear()
    y_fresh, _ = make_stepper(drifted, 0.01, "rk").run(U, x0)
    np.testing.assert_array_equal(y_dr, y_fresh)
    np.testing.assert_array_equal(y_steps[:, 0], y_fresh[1:, 0])
    assert np.abs(y_nom - y_dr).max() > 1e-2
    # another dt is another step: the same as built afresh
    y_01, _ = make_stepper(tank, 0.01, "rk").run(U, x0)
    y_02, _ = make_stepper(tank, 0.02, "rk").run(U, x0)
    steppers._BUILT.clear()
    np.testing.assert_array_equal(y_02, make_stepper(tank, 0.02, "rk").run(U, x0)[0])
    assert np.abs(y_02 - y_01).max() > 1e-3
