"""The controller's numbers as an input of the compiled loop: one loop per structure."""

from __future__ import annotations

import casadi as ca
import numpy as np

import nimc_toolbox.controllers._inverse_template as _inverse_template
import nimc_toolbox.controllers._lift as lift
from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import make_stepper
from nimc_toolbox.references import square
from nimc_toolbox.simulation._compiled import closed_loop_function, lifted_loop, run_compiled


def _sample(a: float, b: float, e: float, squash=ca.tanh) -> ca.Function:
    x = ca.SX.sym("x", 3)
    y = ca.SX.sym("y")
    out = ca.vertcat(
        a * x[0] + ca.sqrt(ca.fabs(x[1])) ** e,
        ca.if_else(x[2] > b, ca.fmin(x[0], b), ca.exp(-x[1] / a)),
        squash(y * b) - x[2] ** 3,
    )
    return ca.Function("sample", [x, y], [out, a * y], ["x", "y"], ["out", "scaled"])


def test_the_lifted_function_gives_the_original_numbers_and_is_shared_by_structure():
    rng = np.random.default_rng(0)
    points = [(rng.normal(size=3), rng.normal()) for _ in range(20)]
    f, g = _sample(0.7, 1.2, 2.5), _sample(-3.0, 0.1, 0.7)
    lf, lg = lift.lift_constants(f), lift.lift_constants(g)
    assert lf is not None and lg is not None
    assert lf.function is lg.function  # other numbers, same structure: one function
    assert not np.array_equal(lf.constants, lg.constants)
    for fun, lifted in ((f, lf), (g, lg)):
        for x, y in points:
            want = [np.asarray(v) for v in fun(x, y)]
            got = [np.asarray(v) for v in lifted.function(x, y, lifted.constants)]
            for w, h in zip(want, got, strict=True):
                np.testing.assert_array_equal(h, w)
    out, scaled = f(*f.sx_in())
    other = lift.lift_constants(ca.Function("o", f.sx_in(), [out * 2, scaled]))
    assert other is not None and other.function is not lf.function
    # one operation apart (sin for tanh), the same registers: its own function
    h = _sample(0.7, 1.2, 2.5, squash=ca.sin)
    lh = lift.lift_constants(h)
    assert lh is not None and lh.function is not lf.function
    x, y = points[0]
    np.testing.assert_array_equal(np.asarray(lh.function(x, y, lh.constants)[0]), h(x, y)[0])


def test_an_operation_it_does_not_replay_leaves_the_function_as_it_is(readme_tank, monkeypatch):
    monkeypatch.setattr(lift, "_UNARY_SAFE", lift._UNARY_SAFE - {ca.OP_SQRT})
    monkeypatch.setattr(lift, "_CACHE", {})
    monkeypatch.setattr(lift, "_SEEN", {})  # what it lifts here must not outlive the patch
    assert lift.lift_constants(_sample(0.5, 1.2, 2.5)) is None
    stepper = make_stepper(readme_tank(), 0.01, "rk")
    stepper.reset(np.array([1.0]))
    # the inverse through lift_constants (not its own template, which has no walk)
    monkeypatch.delattr(ExactInverse, "casadi_block")
    monkeypatch.setattr(_inverse_template, "register_lifted", lambda *args: None)
    c = NIMC(design_filter(2.0, order=1), ExactInverse(readme_tank()))
    c.reset(0.01, np.array([1.0]))
    step = c.casadi_step()
    loop, numbers = lifted_loop(stepper.step_function, step, 1)
    assert numbers.size == 0  # the tank's sqrt: the loop keeps its constants
    assert loop is closed_loop_function(stepper.step_function, step, 1)


def test_two_nimc_of_one_structure_run_one_loop_with_their_own_numbers(readme_tank):
    tank = readme_tank()
    drifted = tank.with_parameters(k=0.9)
    ref = square(0.8, 1.6, 10.0)
    loops = []
    for ts, top in ((2.0, 3.0), (3.0, 2.0)):  # other coefficients and limits, one structure
        F = design_filter(ts, order=1)

        def make(F=F, top=top):
            return NIMC(F, ExactInverse(tank), u_limit=[(0.0, top)])

        compiled = simulate(drifted, make(), ref, 0.01, 6.0, "rk", engine="casadi")
        python = simulate(drifted, make(), ref, 0.01, 6.0, "rk", engine="python")
        assert compiled.meta["engine"] == "casadi"
        np.testing.assert_allclose(compiled.y, python.y, rtol=0, atol=1e-12)
        np.testing.assert_allclose(compiled.u, python.u, rtol=0, atol=1e-12)
        # and to the bit what the loop with the numbers as constants gives
        stepper = make_stepper(drifted, 0.01, "rk")
        y0 = stepper.reset(np.array([0.8]))
        c = make()
        c.reset(0.01, y0)
        step = c.casadi_step()
        z0 = np.concatenate([stepper.internal_state, step.x0, y0])
        r = compiled.r
        d = np.zeros_like(r)
        loop, numbers = lifted_loop(stepper.step_function, step, 1)
        assert numbers.size > 0
        loops.append(loop)
        mine = run_compiled(loop, z0, r, d, np.r_[drifted.p, numbers], bound=1e6, jit=False)
        plain = closed_loop_function(stepper.step_function, step, 1)
        ref_run = run_compiled(plain, z0, r, d, drifted.p, bound=1e6, jit=False)
        np.testing.assert_array_equal(mine.u, ref_run.u)
        np.testing.assert_array_equal(mine.signals, ref_run.signals)
    assert loops[0] is loops[1]


def test_a_sensor_loop_keeps_its_quantiser_apart_from_the_numbers(readme_tank):
    tank = readme_tank()
    F = design_filter(2.0, order=1)
    ref = square(0.8, 1.6, 10.0)
    runs = [
        simulate(
            tank,
            NIMC(F, ExactInverse(tank)),
            ref,
            0.01,
            4.0,
            "rk",
            engine=engine,
            measurement_noise=0.002,
            quantization=0.005,
            seed=3,
        )
        for engine in ("casadi", "python")
    ]
    assert runs[0].meta["engine"] == "casadi"
    np.testing.assert_allclose(runs[0].y, runs[1].y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(runs[0].u, runs[1].u, rtol=0, atol=1e-12)
