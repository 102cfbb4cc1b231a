"""The Python path on the translated symbolic step (engine="python") against CasADi.

The translated step (``simulation._translated``) is the controller's ``casadi_step()``
written out as Python floats; it must give the CasADi function's numbers on any input
(the same operations in the same order: equal bit for bit), and a run on it the
compiled engine's run, bit for bit. ``engine="numpy"`` keeps the
controller's own numpy ``step``.
"""

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse, StepFunction
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import make_stepper, seed_plant
from nimc_toolbox.simulation._translated import translated_step

F = design_filter(1.5, 0.9)
PLANT = seed_plant("inverted_pendulum")


def _step(**options):
    c = NIMC(F, ExactInverse(PLANT), **options)
    c.reset(0.01, np.array([0.1]))
    return c.casadi_step()


@pytest.mark.parametrize("options", [{}, {"u_limit": 9.0, "du_limit": 60.0}], ids=["plain", "lim"])
def test_translated_step_equals_the_casadi_function_on_random_inputs(options):
    step = _step(**options)
    f = translated_step(step)
    assert f is not None
    par = step.parametric
    fn = step.function if par is None else par.function
    rng = np.random.default_rng(0)
    for _ in range(50):
        x = step.x0 + rng.normal(scale=0.3, size=step.x0.size)
        r, y = rng.uniform(-0.5, 0.5, 1), rng.uniform(-0.5, 0.5, 1)
        got = f(x.tolist(), r.tolist(), y.tolist())
        args = [x, r, y] + ([] if par is None else [par.numbers])
        want = [np.asarray(o, dtype=float).ravel() for o in fn(*args)]
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)  # bit for bit (measured)


def test_a_sample_python_cannot_evaluate_is_evaluated_by_casadi():
    # 1 / y in a branch if_else discards: Python raises at y = 0, CasADi gives 0
    x, r, y = ca.SX.sym("x", 1), ca.SX.sym("r", 1), ca.SX.sym("y", 1)
    u = ca.if_else(y > 0, 1 / y, r)
    fn = ca.Function("s", [x, r, y], [x + 1, u, ca.SX(0, 1), ca.SX(0)])
    f = translated_step(StepFunction(function=fn, x0=np.zeros(1)))
    assert f(([0.0]), [2.0], [0.0])[1] == [2.0]
    assert f([0.0], [2.0], [4.0])[1] == [0.25]


@pytest.mark.parametrize(
    "options", [{}, {"u_limit": 9.0, "du_limit": 60.0}, {"a": 0.4}], ids=["plain", "lim", "a"]
)
def test_engine_python_gives_the_compiled_engines_run(options):
    plant = seed_plant("inverted_pendulum", "4.2")
    runs = [
        simulate(
            plant, NIMC(F, ExactInverse(PLANT), **options), "square", 0.01, 5.0, "rk", engine=e
        )
        for e in ("python", "casadi", "numpy")
    ]
    a, b, c = runs
    assert a.meta["engine"] == "python-translated"
    assert b.meta["engine"] == "casadi" and c.meta["engine"] == "python"
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.u, b.u)
    assert set(a.signals) == set(b.signals)
    for key, value in b.signals.items():
        np.testing.assert_array_equal(a.signals[key], value, err_msg=key)
    # the numpy path: other rounding, the same run to a few ulps a step
    np.testing.assert_allclose(c.y, a.y, rtol=0, atol=1e-12)


def test_a_bound_violation_ends_the_translated_run_where_the_compiled_one_ends():
    plant = seed_plant("inverted_pendulum", "4.3")
    a, b = (
        simulate(
            plant,
            NIMC(F, ExactInverse(PLANT, scale=0.2)),
            "square",
            0.01,
            20.0,
            "rk",
            engine=e,
            bound=0.6,
        )
        for e in ("python", "casadi")
    )
    assert a.diverged and a.meta["engine"] == "python-translated"
    assert (a.t_diverged, a.cause, a.y.shape) == (b.t_diverged, b.cause, b.y.shape)


def test_engine_python_on_cvodes_and_without_a_symbolic_step():
    class Hold:  # a controller with no casadi_step: the numpy path
        def reset(self, dt, y0):
            pass

        def step(self, r, y):
            return np.zeros(1)

    res = simulate(PLANT, Hold(), "square", 0.01, 0.2, "rk", engine="python")
    assert res.meta["engine"] == "python"
    c = NIMC(F, ExactInverse(PLANT))
    res = simulate(PLANT, c, "square", 0.01, 0.5, "cvodes", engine="python")
    assert res.meta["engine"] == "python-translated"
    auto = simulate(PLANT, NIMC(F, ExactInverse(PLANT)), "square", 0.01, 0.5, "cvodes")
    assert auto.meta["engine"] == "python"  # auto keeps the numpy path on CVODES
    np.testing.assert_allclose(res.y, auto.y, rtol=0, atol=1e-12)
    assert make_stepper(PLANT, 0.01, "cvodes") is not None


def test_a_lost_inverse_ends_the_translated_run_with_the_compiled_fault():
    from nimc_toolbox.plants import Plant

    plant = Plant(
        lambda d, u, p: d[2] + d[1] + d[0] - ca.fmax(0.0, 1.0 - d[0]) * u,
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={},
    )
    a, b = (
        simulate(
            plant,
            NIMC(F, ExactInverse(plant)),
            lambda t: 1.5,
            0.01,
            10.0,
            "rk",
            x0=np.zeros(2),
            engine=e,
        )
        for e in ("python", "casadi")
    )
    assert a.meta["engine"] == "python-translated"
    assert a.diverged and a.cause.startswith("NotInvertibleError")
    assert (a.t_diverged, a.cause) == (b.t_diverged, b.cause)
    np.testing.assert_array_equal(a.y, b.y)
    for key, value in b.signals.items():
        np.testing.assert_array_equal(a.signals[key], value, err_msg=key)


def test_the_adaptive_nimc_stays_on_its_numpy_step():
    # its step updates L x L covariances (a staged step): not translated
    from nimc_toolbox.controllers import Adaptation, FuzzyInverse
    from nimc_toolbox.fuzzy import FBFRegressor

    rng = np.random.default_rng(0)
    X = rng.uniform(-1.0, 1.0, (200, 3))
    model = FBFRegressor(n_mf=3).fit(X, X[:, 2] - np.sin(X[:, 0]))
    c = NIMC(F, FuzzyInverse([model], 1, 2), adaptation=Adaptation(scale=1.0))
    res = simulate(PLANT, c, "square", 0.01, 0.3, "rk", engine="python")
    assert res.meta["engine"] == "python"


def test_a_noisy_sensor_and_a_progress_bar_on_the_translated_step():
    plant = seed_plant("inverted_pendulum", "4.2")
    a, b = (
        simulate(
            plant,
            NIMC(F, ExactInverse(PLANT)),
            "square",
            0.01,
            2.0,
            "rk",
            engine=e,
            measurement_noise=1e-4,
            quantization=1e-5,
            seed=3,
            progress=(e == "python"),
        )
        for e in ("python", "casadi")
    )
    assert a.meta["engine"] == "python-translated"
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.signals["y_measured"], b.signals["y_measured"])
