"""The adaptive NIMC (§3.8 strategy + RLS on a FuzzyInverse) compiled against the Python loop.

The Python path runs AdaptiveStrategy, StabilityMonitor, LearningPairs and rls_update
with numpy; the compiled paths their CasADi translation (strategy_symbolic): in CasADi's
``mapaccum`` (``jit=False``, RLS with CasADi's matrix operations) and in the C loop
(``jit=True``: the exported controller's C with the hand-written in-place RLS update of
simulation/_rls_kernel.py), so the same events, inputs, outputs, MSE and adapted parameters
check all three.
"""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, ContinuousRLS
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.exceptions import NotCompilableError, RLSWindupWarning
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.simulation._jit import c_compiler

F = design_filter(1.5, 0.9)

LOOPS = {
    "mapaccum": (False, "casadi"),
    "c-loop": pytest.param(
        (True, "casadi-c-loop"),
        marks=pytest.mark.skipif(c_compiler() is None, reason="no C compiler for the C loop"),
    ),
}
"""The compiled engines: (jit, the meta["engine"] it reports)."""


@pytest.fixture(scope="module")
def inverse():
    recipe = IdentificationRecipe.dissertation(integrator="rk")
    return identify(seed_plant("inverted_pendulum"), F, recipe).inverse


def both(inverse, table, settings, loop, t_final=20.0, **options):
    plant = seed_plant("inverted_pendulum", table)
    out = []
    for engine in ("python", "casadi"):
        c = NIMC(F, inverse, adaptation=settings, **options)
        res = simulate(plant, c, "square", 0.01, t_final, "rk", engine=engine, jit=loop[0])
        out.append((res, c))
    return out


def assert_same_adaptive_run(py, cc, loop, tol=1e-9):
    (a, ca_), (b, cb) = py, cc
    assert a.meta["engine"] == "python" and b.meta["engine"] == loop[1]
    assert b.events() == a.events()  # same kinds at the same times
    assert (a.diverged, a.y.shape) == (b.diverged, b.y.shape)
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=tol * (1 + np.abs(a.u).max()))
    np.testing.assert_allclose(b.y, a.y, rtol=0, atol=tol * (1 + np.abs(a.y).max()))
    np.testing.assert_allclose(b.mse, a.mse, rtol=1e-9, atol=1e-18)
    assert set(a.signals) == set(b.signals)
    for key, value in a.signals.items():
        assert (b.signals[key].shape, b.signals[key].dtype) == (value.shape, value.dtype), key
        if value.dtype == bool or value.dtype.kind == "i":
            np.testing.assert_array_equal(b.signals[key], value, err_msg=key)
        elif value.size:
            scale = 1 + np.abs(value).max()
            np.testing.assert_allclose(b.signals[key], value, rtol=0, atol=tol * scale, err_msg=key)
    # the adapted copy is left as the Python path leaves it
    for m_py, m_cc in zip(ca_.adapted_inverse.models, cb.adapted_inverse.models, strict=True):
        scale = 1 + np.abs(m_py.theta_).max()
        np.testing.assert_allclose(m_cc.theta_, m_py.theta_, rtol=0, atol=tol * scale)
        np.testing.assert_allclose(m_cc.Q_, m_py.Q_, rtol=1e-9, atol=1e-9 * np.abs(m_py.Q_).max())
        assert (m_cc.n_updates_, m_cc.n_windup_) == (m_py.n_updates_, m_py.n_windup_)
    assert [(e.k, e.kind) for e in cb.events] == [(e.k, e.kind) for e in ca_.events]
    for e_py, e_cc in zip(ca_.events, cb.events, strict=True):
        assert e_cc.t == e_py.t
        np.testing.assert_allclose([e_cc.a, e_cc.pcf], [e_py.a, e_py.pcf], rtol=1e-9)
    assert cb.law.monitor.hold_left == ca_.law.monitor.hold_left
    np.testing.assert_allclose(cb.law.monitor.a, ca_.law.monitor.a, rtol=1e-12)


@pytest.mark.parametrize("loop", LOOPS.values(), ids=LOOPS.keys())
@pytest.mark.parametrize("table", ["4.2", "4.3"])
def test_default_adaptive_run_compiles_to_the_same_loop(inverse, table, loop):
    py, cc = both(inverse, table, Adaptation(), loop)
    assert py[0].events(), "the default settings should adapt on the mismatched plant"
    assert py[1].adapted_inverse.models[0].n_updates_ > 0
    assert_same_adaptive_run(py, cc, loop)


EVENTFUL = Adaptation(maxe_floor=None, reset="update", recheck=True, hold_steps=30, K=1.2)
"""eq 3.35 as printed (pcf = 1 at the first sample), the seed's literal reset after every
update, eq 3.33 checked during the hold too: stability events and a-holds."""


@pytest.mark.parametrize("loop", LOOPS.values(), ids=LOOPS.keys())
def test_a_variant_with_stability_events_and_holds_compiles_to_the_same_loop(inverse, loop):
    py, cc = both(inverse, "4.3", EVENTFUL, loop, t_final=6.0)
    kinds = {kind for _, kind in py[0].events()}
    assert {"stability", "large_error", "episode_end"} <= kinds
    assert py[0].a.min() < 1.0
    assert_same_adaptive_run(py, cc, loop)


@pytest.mark.parametrize("loop", LOOPS.values(), ids=LOOPS.keys())
def test_rls_every_sample_with_input_limits_compiles_to_the_same_loop(inverse, loop):
    settings = Adaptation(error_threshold=0.0, forgetting=0.99)
    out = both(inverse, "4.2", settings, loop, t_final=3.0, u_limit=7.0, du_limit=200.0)
    assert out[0][0].signals["saturated"].any()  # saturated inputs are not learnt from
    assert out[0][1].adapted_inverse.models[0].n_updates_ > 50
    assert_same_adaptive_run(*out, loop)


@pytest.mark.parametrize("loop", LOOPS.values(), ids=LOOPS.keys())
def test_relative_thresholds_and_a_dead_zone_compile_to_the_same_loop(inverse, loop):
    """The inverse states its range (span 0.4); a scale per output and a dead zone."""
    settings = Adaptation(scale=0.37, dead_zone=1e-3, error_threshold=5e-4)  # zone > threshold
    py, cc = both(inverse, "4.2", settings, loop, t_final=6.0)
    adapting = py[0].signals["adapting"]
    assert adapting.any() and not adapting.all()
    assert_same_adaptive_run(py, cc, loop)


def test_the_compiled_run_adapts_a_copy_and_restarts_from_the_given_inverse(inverse):
    theta0 = inverse.models[0].theta_.copy()
    c = NIMC(F, inverse, adaptation=Adaptation(error_threshold=0.0))
    simulate(seed_plant("inverted_pendulum", "4.2"), c, "square", 0.01, 1.0, "rk")
    np.testing.assert_array_equal(inverse.models[0].theta_, theta0)
    assert np.abs(c.adapted_inverse.models[0].theta_ - theta0).max() > 0


def test_other_laws_stay_on_the_python_path(inverse):
    plant = seed_plant("inverted_pendulum", "4.2")
    c = NIMC(F, inverse, adaptation=ContinuousRLS())
    assert simulate(plant, c, "square", 0.01, 0.5, "rk").meta["engine"] == "python"
    with pytest.raises(NotCompilableError, match="ContinuousRLS"):
        simulate(plant, c, "square", 0.01, 0.5, "rk", engine="casadi")


@pytest.mark.parametrize("loop", LOOPS.values(), ids=LOOPS.keys())
def test_a_run_stopped_by_the_bound_ends_at_the_same_sample_with_the_same_state(inverse, loop):
    plant = seed_plant("inverted_pendulum", "4.2")
    out = []
    for engine in ("python", "casadi"):
        c = NIMC(F, inverse, adaptation=Adaptation(error_threshold=0.0))
        res = simulate(plant, c, "square", 0.01, 20.0, "rk", engine=engine, jit=loop[0], bound=0.15)
        out.append((res, c))
    (a, ca_), (b, cb) = out
    assert a.diverged and b.diverged and b.meta["engine"] == loop[1]
    assert b.t_diverged == a.t_diverged
    assert b.cause.split(" y = ")[0] == a.cause.split(" y = ")[0]  # y to round-off
    assert b.y.shape == a.y.shape and a.y.shape[0] > 50
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-9 * (1 + np.abs(a.u).max()))
    m_py, m_cc = ca_.adapted_inverse.models[0], cb.adapted_inverse.models[0]
    assert m_cc.n_updates_ == m_py.n_updates_ > 50
    np.testing.assert_allclose(
        m_cc.theta_, m_py.theta_, rtol=0, atol=1e-9 * np.abs(m_py.theta_).max()
    )
    np.testing.assert_allclose(m_cc.Q_, m_py.Q_, rtol=0, atol=1e-9 * np.abs(m_py.Q_).max())


@pytest.mark.parametrize("loop", LOOPS.values(), ids=LOOPS.keys())
def test_the_compiled_run_warns_of_wind_up_as_the_python_run_does(loop):
    """The Python path warns at the first step the safeguard acts; the compiled one after
    the run, with the count, which is the Python run's n_windup_."""
    small = identify(
        seed_plant("inverted_pendulum"),
        F,
        IdentificationRecipe.dissertation(n_samples=400, n_mf=3, integrator="rk"),
    ).inverse
    out = []
    for engine in ("python", "casadi"):
        c = NIMC(F, small, adaptation=Adaptation(error_threshold=0.0, forgetting=0.95))
        with pytest.warns(RLSWindupWarning, match="wind-up safeguard acted") as caught:
            simulate(
                seed_plant("inverted_pendulum", "4.2"),
                c,
                "square",
                0.01,
                5.0,
                "rk",
                engine=engine,
                jit=loop[0],
            )
        out.append((c.adapted_inverse.models[0].n_windup_, [str(w.message) for w in caught]))
    (n_py, _), (n_cc, messages) = out
    assert n_cc == n_py > 100
    assert any(f"[{n_cc} times in the compiled run]" in m for m in messages)


@pytest.mark.parametrize("loop", LOOPS.values(), ids=LOOPS.keys())
def test_a_mimo_adaptive_run_with_two_models_compiles_to_the_same_loop(loop):
    """The robot: two FBF models (81 and 27 rules), two covariances, two RLS blocks."""
    from nimc_toolbox.controllers import inverse_structure

    F_robot = design_filter(4 / (0.9 * 4.5), 0.9, rule="dissertation")
    robot = seed_plant("cylindrical_robot")
    recipe = IdentificationRecipe.dissertation(n_mf=3, integrator="rk")
    ident = identify(robot, F_robot, recipe, structure=inverse_structure(robot))
    assert ident.inverse.n_rules == [81, 27]
    out = []
    for engine in ("python", "casadi"):
        c = NIMC(F_robot, ident.inverse, adaptation=Adaptation())
        res = simulate(
            seed_plant("cylindrical_robot", "4.3"),
            c,
            "square",
            0.01,
            10.0,
            "rk",
            engine=engine,
            jit=loop[0],
        )
        out.append((res, c))
    assert all(m.n_updates_ > 50 for m in out[0][1].adapted_inverse.models)
    assert_same_adaptive_run(*out, loop)


def test_the_staged_step_with_numpys_rls_is_the_one_function_step(inverse):
    """pre, rls_update (numpy/BLAS, in place) and post give the CasADi step's outputs."""
    from nimc_toolbox.fuzzy import rls_update

    c = NIMC(F, inverse, adaptation=Adaptation(error_threshold=0.0, forgetting=0.99))
    c.reset(0.01, np.zeros(1))
    step = c.casadi_step()
    staged = step.staged
    assert staged is not None and staged.n_cov == 125 * 125
    x = step.x0.copy()
    xs, cov = staged.split(x)
    np.testing.assert_array_equal(staged.join(xs, cov), x)
    updates = 0
    for k in range(200):
        r = np.array([0.1 if (k // 100) % 2 == 0 else -0.1])
        y = np.array([0.05 * np.sin(0.03 * k)])
        x_next, u, sig, fault = (np.asarray(v).ravel() for v in step.function(x, r, y))
        xm, req, aux = (np.asarray(v).ravel() for v in staged.pre(xs, r, y))
        for b in staged.blocks:
            if req[b.request_at] != 0.0:
                L, at = b.n_params, b.request_at
                theta = xm[b.theta_at : b.theta_at + L].copy()
                Q = cov[b.cov_at : b.cov_at + L * L].reshape(L, L, order="F").copy(order="C")
                acted = rls_update(theta, Q, req[at + 2 : at + 2 + L], req[at + 1], 0.99)
                xm[b.theta_at : b.theta_at + L] = theta
                cov[b.cov_at : b.cov_at + L * L] = Q.ravel(order="F")
                xm[b.counts_at : b.counts_at + 2] += [1.0, float(acted)]
                updates += 1
        xs, u2, sig2, fault2 = (np.asarray(v).ravel() for v in staged.post(xm, aux, r, y, 0.0))
        x = x_next
        np.testing.assert_allclose(u2, u, rtol=0, atol=1e-9)
        np.testing.assert_allclose(sig2, sig, rtol=0, atol=1e-9 * (1 + np.abs(sig).max()))
        np.testing.assert_allclose(staged.join(xs, cov), x, rtol=0, atol=1e-9 * np.abs(x).max())
        assert fault2 == fault == 0
    assert updates == 198  # every sample once the learning window holds a pair
