"""The affine exact inverse as one template per plant structure (issue 32's fixed cost).

A new ExactInverse of the same plant with other parameters, threshold or scale must
find the same template and the same composed NIMC step, and give the numbers the
inverse built with its numbers as constants gives, bit for bit.
"""

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.controllers._lift import lift_constants
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant


def _base():
    return Plant(
        lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0.0)) - p.b * u,
        order=1,
        outputs=["h"],
        inputs=["q"],
        parameters={"k": 0.5, "b": 0.8},
        operating_range=[(0.8, 1.6)],
        input_range=[(0.0, np.inf)],
        name="tank",
    )


BASE = _base()


def _tank(k=0.5):
    return BASE.with_parameters(k=k)  # the copies share the residual: one structure


def _constant_form(inv):
    """The inverse built with its numbers as constants (the form before the template)."""
    phi = inv._phi
    D = ca.SX.sym("D", 1, 2)
    u, authority = phi.function(ca.vec(D), ca.DM(inv.plant.p))
    bad = ca.logic_not(authority >= inv.threshold)
    if inv.scale != 1.0:
        u = u * inv.scale
    bad = ca.logic_or(bad, ca.logic_not(ca.fabs(u[0]) < ca.inf))
    return ca.Function("ref", [D], [u, ca.if_else(bad, 1, 0)])


@pytest.mark.parametrize("scale", [1.0, 0.7])
def test_template_gives_the_constant_forms_numbers_bit_for_bit(scale):
    rng = np.random.default_rng(1)
    D = np.column_stack([rng.uniform(-0.5, 2.0, 200), rng.normal(scale=2.0, size=200)])
    # the authority is b = 0.8 everywhere: thresholds below, at and above it
    for k, threshold in ((0.3, 0.79), (0.5, 0.8), (0.91, 0.8), (0.5, 0.81)):
        inv = ExactInverse(_tank(k), scale=scale, authority_threshold=threshold)
        ref = _constant_form(inv)
        fn = inv.casadi_function()
        block = inv.casadi_block()
        lifted = lift_constants(fn)
        for row in D:
            want = [np.asarray(o).ravel() for o in ref(row[None, :])]
            for got in (
                fn(row[None, :]),
                block.parametric(row[None, :], block.numbers),
                lifted.function(row[None, :], lifted.constants),
            ):
                for g, w in zip(got, want, strict=True):
                    np.testing.assert_array_equal(np.asarray(g).ravel(), w)


def test_new_inverses_of_one_plant_share_the_template_and_the_step():
    F = design_filter(2.0, order=1)
    steps = []
    for k in (0.5, 0.6):
        inv = ExactInverse(_tank(k))
        c = NIMC(F, inv)
        c.reset(0.01, np.array([1.0]))
        steps.append((inv.casadi_block(), c.casadi_step()))
    (b1, s1), (b2, s2) = steps
    assert b1.parametric is b2.parametric
    assert not np.array_equal(b1.numbers, b2.numbers)
    assert s1.parametric.function is s2.parametric.function
    assert lift_constants(ExactInverse(_tank(0.7)).casadi_function()).function is b1.parametric
    # a plant built anew by the same factory: the same template (found by its instructions)
    assert ExactInverse(_base()).casadi_block().parametric is b1.parametric
    other = Plant(
        lambda d, u, p: d[1] + p.k * d[0] - p.b * u,
        order=1,
        outputs=["h"],
        inputs=["q"],
        parameters={"k": 0.5, "b": 0.8},
    )
    assert ExactInverse(other).casadi_block().parametric is not b1.parametric


def _fbf(seed, n_mf=3):
    from nimc_toolbox.fuzzy import FBFRegressor

    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 1.0, (200, 3))
    y = np.sin(X[:, 0]) + X[:, 1] * X[:, 2]
    return FBFRegressor(n_mf=n_mf).fit(X, y)


def test_fuzzy_template_gives_the_constant_forms_numbers_bit_for_bit():
    from nimc_toolbox.controllers import FuzzyInverse

    rng = np.random.default_rng(2)
    D = rng.normal(scale=2.0, size=(100, 1, 3))
    D[:5] *= 1e3  # far outside the domain too
    for seed in (0, 1):
        inv = FuzzyInverse([_fbf(seed)], 1, 2)
        fn, block = inv.casadi_function(), inv.casadi_block()
        for d in D:
            want = [np.asarray(o).ravel() for o in fn(d)]
            got = block.parametric(d, block.numbers)
            for g, w in zip(got, want, strict=True):
                np.testing.assert_array_equal(np.asarray(g).ravel(), w)
    # one template per shape, whatever the numbers; another shape is another template
    a, b = FuzzyInverse([_fbf(0)], 1, 2), FuzzyInverse([_fbf(1)], 1, 2)
    assert a.casadi_block().parametric is b.casadi_block().parametric
    c = FuzzyInverse([_fbf(0, n_mf=4)], 1, 2)
    assert c.casadi_block().parametric is not a.casadi_block().parametric


def test_new_fuzzy_inverses_share_the_nimc_step_and_run_as_their_constant_form():
    from nimc_toolbox import simulate
    from nimc_toolbox.controllers import FuzzyInverse

    plant = Plant(
        lambda d, u, p: d[2] + 0.5 * d[1] + ca.sin(d[0]) - u,
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={},
        operating_range=[(-0.5, 0.5)],
    )
    F = design_filter(2.0, 0.9)
    steps = []
    for seed in (0, 1):
        c = NIMC(F, FuzzyInverse([_fbf(seed)], 1, 2))
        c.reset(0.01, np.zeros(1))
        steps.append(c.casadi_step())
    assert steps[0].parametric.function is steps[1].parametric.function
    # the compiled run on the template equals one on the constant form bit for bit
    make = lambda: NIMC(F, FuzzyInverse([_fbf(1)], 1, 2))  # noqa: E731
    a = simulate(plant, make(), "square", 0.01, 2.0, "rk", engine="casadi")
    c = make()
    c.reset(0.01, np.zeros(1))
    fn = c.casadi_step().function  # the constant form, composed on request
    x, ys = c.casadi_step().x0, [a.y[0]]
    from nimc_toolbox.plants import make_stepper

    stepper = make_stepper(plant, 0.01, "rk")
    stepper.reset(np.zeros(2))
    for k in range(1, a.y.shape[0]):
        x, u, _, _ = (np.asarray(o).ravel() for o in fn(x, a.r[k], ys[-1]))
        ys.append(stepper.step(u))
    np.testing.assert_array_equal(np.array(ys), a.y)
