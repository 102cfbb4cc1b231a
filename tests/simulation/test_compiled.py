"""The compiled loop (engine="casadi") against the Python loop, an independent implementation.

The numpy Python path (``engine="numpy"``) evaluates every block with numpy (FeatureMap
products, the inverse's straight-line Python translation, DiscreteFilter's matrix on
[xi; e]); the compiled path
evaluates CasADi expressions built separately (nimc_symbolic, fbf_predict_symbolic), so
agreement to round-off checks both.
"""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, ExactInverse, StepFunction
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.exceptions import InvalidParameterError, NotCompilableError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant, seed_plant
from nimc_toolbox.simulation import _jit as jit
from nimc_toolbox.simulation import _runner as runner

F = design_filter(1.5, 0.9)


def constant(level):
    return lambda t: level


PLANTS = ["inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot"]


def both(plant, make, reference="square", t_final=20.0, integrator="rk", **kw):
    a = simulate(plant, make(), reference, 0.01, t_final, integrator, engine="numpy", **kw)
    b = simulate(plant, make(), reference, 0.01, t_final, integrator, engine="casadi", **kw)
    return a, b


def assert_same_run(a, b, tol=1e-9):
    assert a.meta["engine"] == "python" and b.meta["engine"].startswith("casadi")
    assert (a.diverged, a.t_diverged, a.y.shape) == (b.diverged, b.t_diverged, b.y.shape)
    scale = 1.0 + np.abs(a.u).max()
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=tol * scale)
    np.testing.assert_allclose(b.y, a.y, rtol=0, atol=tol * (1.0 + np.abs(a.y).max()))
    np.testing.assert_allclose(b.mse_until, a.mse_until, rtol=1e-9, atol=1e-18)
    assert set(a.signals) == set(b.signals)
    for key, value in a.signals.items():
        assert b.signals[key].shape == value.shape, key
        assert b.signals[key].dtype == value.dtype, key
        if value.size == 0:
            continue
        if value.dtype == bool:
            np.testing.assert_array_equal(b.signals[key], value, err_msg=key)
        else:
            np.testing.assert_allclose(
                b.signals[key], value, rtol=0, atol=tol * (1 + np.abs(value).max()), err_msg=key
            )


@pytest.mark.parametrize("name", PLANTS)
def test_exact_nimc_compiled_equals_python_on_every_seed_plant(name):
    model = seed_plant(name)
    a, b = both(seed_plant(name, "4.2"), lambda: NIMC(F, ExactInverse(model)))
    assert_same_run(a, b)
    assert not a.diverged


@pytest.mark.parametrize(
    "options",
    [
        {"formulation": "dissertation"},
        {"u_limit": 9.0, "du_limit": 60.0},
        {"a": 0.4, "inner_bandwidth": 0.2},
        {"structure": "classic"},
        {"discretization": "tustin"},
    ],
    ids=["dissertation", "limits", "gain", "classic", "tustin"],
)
def test_every_nimc_option_compiles_to_the_same_loop(options):
    model = seed_plant("inverted_pendulum")
    table = "4.2"
    if options.get("structure") == "classic":
        # under the 4.2 mismatch the classic loop is unstable (u ~ 1e4 within 9 s), and
        # a diverging loop amplifies round-off: compare it where it is stable
        options, table = {**options, "model": model}, "4.1"
    a, b = both(
        seed_plant("inverted_pendulum", table), lambda: NIMC(F, ExactInverse(model), **options)
    )
    assert not a.diverged
    assert_same_run(a, b)
    if "u_limit" in options:
        assert a.signals["saturated"].any()  # the limits acted, in both paths


def test_fuzzy_nimc_compiled_equals_python():
    model = seed_plant("inverted_pendulum")
    inverse = identify(model, F, IdentificationRecipe.dissertation(integrator="rk")).inverse
    a, b = both(seed_plant("inverted_pendulum", "4.3"), lambda: NIMC(F, inverse))
    assert_same_run(a, b)


def test_a_bound_violation_ends_both_paths_at_the_same_sample():
    model = seed_plant("inverted_pendulum")
    a, b = both(
        seed_plant("inverted_pendulum", "4.3"),
        lambda: NIMC(F, ExactInverse(model, scale=0.2)),
        bound=0.6,
    )
    assert a.diverged and "bound" in a.cause
    assert_same_run(a, b)
    assert b.cause == a.cause


def test_a_lost_inverse_ends_the_compiled_run_where_the_python_one_raises():
    import casadi as ca

    plant = Plant(
        lambda d, u, p: d[2] + d[1] + d[0] - ca.fmax(0.0, 1.0 - d[0]) * u,
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={},
    )
    a, b = both(plant, lambda: NIMC(F, ExactInverse(plant)), constant(1.5), 10.0, x0=np.zeros(2))
    assert a.diverged and "NotInvertibleError" in a.cause and "NotInvertibleError" in b.cause
    assert_same_run(a, b)
    # the compiled cause names the point, like the Python one
    assert "[[1.00" in b.cause


def test_output_disturbance_reaches_both_paths_alike():
    model = seed_plant("pendulum")
    t = np.arange(1001) * 0.01
    a, b = both(
        seed_plant("pendulum", "4.2"),
        lambda: NIMC(F, ExactInverse(model)),
        t_final=10.0,
        output_disturbance=0.05 * (t > 4.0),
    )
    assert_same_run(a, b)


def test_auto_compiles_only_what_it_can():
    plant = seed_plant("pendulum")
    exact = simulate(plant, NIMC(F, ExactInverse(plant)), "square", 0.01, 1.0, "rk")
    assert exact.meta["engine"] == "casadi"
    cvodes = simulate(plant, NIMC(F, ExactInverse(plant)), "square", 0.01, 1.0, "cvodes")
    assert cvodes.meta["engine"] == "python"  # an integrator call is not straight-line code
    default = simulate(plant, NIMC(F, ExactInverse(plant)), "square", 0.01, 1.0)
    assert default.meta["engine"] == "casadi"  # "rk_checked": RK4 checked against cvodes
    adaptive = NIMC(F, ExactInverse(plant), adaptation=Adaptation())
    res = simulate(plant, adaptive, "square", 0.01, 1.0, "rk")
    assert res.meta["engine"] == "python"
    with pytest.raises(NotCompilableError, match="adaptive"):
        simulate(plant, adaptive, "square", 0.01, 1.0, "rk", engine="casadi")


def test_a_controller_without_a_symbolic_step_is_refused_by_name():
    class Hold:
        def reset(self, dt, y0):
            pass

        def step(self, r, y):
            return np.zeros(1)

    plant = seed_plant("pendulum")
    with pytest.raises(NotCompilableError, match="Hold"):
        simulate(plant, Hold(), "square", 0.01, 1.0, "rk", engine="casadi")
    assert simulate(plant, Hold(), "square", 0.01, 1.0, "rk").meta["engine"] == "python"
    with pytest.raises(InvalidParameterError, match="engine"):
        simulate(plant, Hold(), "square", 0.01, 1.0, "rk", engine="numba")


def test_engine_casadi_on_an_integrator_plant_agrees_and_replays_a_failure():
    model = seed_plant("pendulum")
    a, b = both(
        seed_plant("pendulum", "4.2"),
        lambda: NIMC(F, ExactInverse(model)),
        t_final=5.0,
        integrator="cvodes",
    )
    # CVODES's adaptive steps turn round-off differences of u into ~1e-9 of y
    assert_same_run(a, b, tol=1e-7)


@pytest.mark.skipif(jit.c_compiler() is None, reason="no C compiler (gcc/cc) on this machine")
def test_jit_gives_the_interpreted_result_and_reuses_its_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("NIMC_CACHE_DIR", str(tmp_path))
    plant = seed_plant("pendulum")
    runs = [
        simulate(plant, NIMC(F, ExactInverse(plant)), "square", 0.01, 3.0, "rk", jit=flag)
        for flag in (False, True, True)
    ]
    assert [r.meta["engine"] for r in runs] == ["casadi", "casadi-jit", "casadi-jit"]
    libraries = list(tmp_path.glob("*.so"))
    assert len(libraries) == 1  # the second JIT run found the first one's library
    for r in runs[1:]:
        np.testing.assert_allclose(r.u, runs[0].u, rtol=0, atol=1e-12)


def test_step_function_checks_its_layout():
    plant = seed_plant("pendulum")
    c = NIMC(F, ExactInverse(plant))
    with pytest.raises(NotCompilableError, match="reset"):
        c.casadi_step()
    c.reset(0.01, np.zeros(1))
    sf = c.casadi_step()
    assert isinstance(sf, StepFunction)
    with pytest.raises(InvalidParameterError, match="x0"):
        StepFunction(sf.function, np.zeros(sf.n_states + 1), sf.signals, sf.faults)
    with pytest.raises(InvalidParameterError, match="slots"):
        StepFunction(sf.function, sf.x0, sf.signals[:-1], sf.faults)
    assert "fault code 7" in sf.fault_message(7)


def test_fbf_symbolic_prediction_equals_the_numeric_kernel_far_out_too():
    import casadi as ca

    from nimc_toolbox.fuzzy import FBFRegressor

    rng = np.random.default_rng(3)
    X = rng.uniform(-2, 2, (400, 3))
    model = FBFRegressor(n_mf=5).fit(X, np.sin(X[:, 0]) + X[:, 1] * X[:, 2])
    x = ca.SX.sym("x", 3)
    f = ca.Function("f", [x], [model.predict_symbolic(x)])
    Xt = rng.uniform(-4, 4, (500, 3))
    Xt[:20] *= 1e6  # far outside the domain: every plain Gaussian underflows
    got = np.asarray(f.map(Xt.shape[0])(Xt.T)).ravel()
    np.testing.assert_allclose(got, model.predict(Xt), rtol=1e-12, atol=1e-12)


def test_filter_and_limits_blocks_equal_their_numeric_steps():
    import casadi as ca

    from nimc_toolbox.controllers._limits import input_limits
    from nimc_toolbox.filters import DiscreteFilter

    rng = np.random.default_rng(4)
    filt = DiscreteFilter([F, design_filter(3.0, 0.7)], 0.01, method="tustin")
    step = filt.casadi_step()
    filt.reset(np.array([0.2, -0.1]))
    xi = filt.state
    for e in rng.normal(size=(50, 2)):
        xi, V = step(xi, e)
        np.testing.assert_allclose(np.asarray(V).ravel(), filt.step(e).ravel(), atol=1e-13)
    np.testing.assert_allclose(np.asarray(xi).ravel(), filt.state, atol=1e-13)
    limits = input_limits([(0.0, 1.0), (-2.0, 2.0)], 2, [5.0, np.inf])
    u, up = ca.SX.sym("u", 2), ca.SX.sym("up", 2)
    applied, flag = limits.apply_symbolic(u, up, 0.01)
    g = ca.Function("g", [u, up], [applied, flag])
    for _ in range(200):
        uc, prev = rng.normal(scale=2, size=2), rng.uniform(-0.5, 1.5, size=2)
        a, lim = limits.apply(uc, prev, 0.01)
        ga, gl = g(uc, prev)
        np.testing.assert_array_equal(np.asarray(ga).ravel(), a)
        np.testing.assert_array_equal(np.asarray(gl).ravel() > 0.5, lim)


def test_auto_runs_the_adaptive_fuzzy_nimc_only_in_the_c_loop(monkeypatch):
    """The adaptive step is staged; "auto" compiles it only into the C loop (mapaccum copies
    its covariance every sample and is slower than Python), so not with jit=False nor
    without a C compiler, nor on a plant CasADi writes no straight-line C for."""
    model = seed_plant("inverted_pendulum")
    inverse = identify(
        model, F, IdentificationRecipe.dissertation(n_samples=400, n_mf=3, integrator="rk")
    )
    adaptive = NIMC(F, inverse.inverse, adaptation=Adaptation())
    plant = seed_plant("inverted_pendulum", "4.2")
    run = lambda **kw: simulate(plant, adaptive, "square", 0.01, 0.5, "rk", **kw)  # noqa: E731
    if jit.c_compiler() is not None:
        assert run().meta["engine"] == "casadi-c-loop"
        assert run(engine="casadi").meta["engine"] == "casadi-c-loop"
    assert run(jit=False).meta["engine"] == "python"
    assert run(engine="casadi", jit=False).meta["engine"] == "casadi"
    cvodes = simulate(plant, adaptive, "square", 0.01, 0.5, "cvodes")
    assert cvodes.meta["engine"] == "python"
    # an internal model on CVODES: CasADi writes no C for the controller's step
    classic = NIMC(
        F,
        inverse.inverse,
        adaptation=Adaptation(),
        structure="classic",
        model=model,
        model_integrator="cvodes",
    )
    assert simulate(plant, classic, "square", 0.01, 0.3, "rk").meta["engine"] == "python"
    forced = simulate(plant, classic, "square", 0.01, 0.3, "rk", engine="casadi")
    assert forced.meta["engine"] == "casadi"
    monkeypatch.setattr(runner, "c_compiler", lambda: None)
    assert run().meta["engine"] == "python"
    assert run(engine="casadi").meta["engine"] == "casadi"
