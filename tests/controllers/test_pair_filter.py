"""Learning pairs from a state-variable filter (issue 26, item 3): no differencing of y."""

import copy
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, FilteredPairs, LearningPairs
from nimc_toolbox.controllers._pair_filter import (
    PAIR_FILTER_CEILING,
    PAIR_FILTER_FLOOR,
    PAIR_FILTER_MULTIPLE,
    PAIR_FILTER_NOISE_RATIO,
    continuous_noise_gain,
    pair_filter_rule,
    pair_noise_gains,
)
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.exceptions import InvalidParameterError, NonFiniteError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.references import square

DT = 0.01


def run_pairs(pairs, y, u):
    """Feed the samples as the strategy does (output, then input); the pairs and indices."""
    out, at = [], []
    for j in range(len(y)):
        p = pairs.add_output(np.atleast_1d(y[j]))
        if p is not None:
            out.append(p)
            at.append(j)
        pairs.add_input(np.atleast_1d(u[j]))
    return out, np.asarray(at)


def l1_norm(i, k, w):
    """∫ |d^i/dt^i of the impulse response of w^k / (s + w)^k| dt (numerically)."""
    num = np.zeros(i + 1)
    num[0] = w**k
    den = np.poly(-w * np.ones(k))
    t = np.linspace(0.0, 40.0 * k / w, 20001)
    _, h = scipy.signal.impulse((num, den), T=t)
    return float(np.trapezoid(np.abs(h), t))


def test_a_pair_is_the_filtered_signals_derivatives_within_its_bias_and_noise_gain():
    # y = A sin(a t): the pair's D_i must be d^i/dt^i F[y] (steady state), off by the
    # first-order hold's interpolation error (|e| <= A a² Δt² / 8, passed through the
    # filter's i-th derivative: its impulse response's L1 norm) plus sd σ g_i of noise
    n, w, A, a, sd = 2, 30.0, 0.3, 2.0, 1e-3
    k = n + 1
    N = 6000
    t = np.arange(N) * DT
    y = A * np.sin(a * t)
    Fj = (w / (1j * a + w)) ** k
    true = np.array(
        [A * abs(Fj) * a**i * np.sin(a * t + np.angle(Fj) + i * np.pi / 2) for i in range(n + 1)]
    )
    clean, at = run_pairs(FilteredPairs(n, DT, y[:1], w), y, np.zeros(N))
    keep = at > 20 * (k + 3 * math.sqrt(k)) / (w * DT)  # the start forgotten (1e-20)
    D = np.array([p[0][0] for p in clean])[keep]  # (samples, n + 1)
    err = D - true[:, at[keep]].T
    bias = np.array([l1_norm(i, k, w) for i in range(n + 1)]) * A * a**2 * DT**2 / 8
    assert np.all(np.max(np.abs(err), axis=0) <= bias)
    # the bound is loose for a smooth signal: the filter averages the hold's error to its
    # mean over an interval, -Δt² y'' / 12, whose i-th derivative is Δt² A a^(2+i) / 12
    mean_hold = DT**2 * A * a ** (2.0 + np.arange(n + 1)) / 12
    ratio = np.max(np.abs(err), axis=0) / mean_hold
    assert np.all((ratio > 0.5) & (ratio < 3.0)), ratio
    noisy_y = y + sd * np.random.default_rng(3).standard_normal(N)
    noisy, _ = run_pairs(FilteredPairs(n, DT, y[:1], w), noisy_y, np.zeros(N))
    noise = np.array([p[0][0] for p in noisy])[keep] - D
    gains = pair_noise_gains(n, w, DT)
    np.testing.assert_allclose(np.std(noise, axis=0), sd * gains, rtol=0.12)
    assert np.all(np.max(np.abs(noise), axis=0) <= 5 * sd * gains)
    # and the noise of the raw window's second derivative, for scale: 30x more
    raw = LearningPairs(n, "robust", DT, np.zeros(1)).noise_gains()
    assert raw[2] > 30 * gains[2]


def test_a_linear_plants_filtered_pair_satisfies_its_equation():
    # y'' + a y' + b y = c u with u held per sample (exact ZOH): F commutes with the
    # derivatives, so u_f = (D2 + a D1 + b D0) / c up to the hold of y (measured max
    # 1.7e-3 at w = 30 for |u| <= 1.5)
    a, b, c = 3.0, 20.0, 5.0
    A = np.array([[0.0, 1.0], [-b, -a]])
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2] = A * DT, [0.0, c * DT]
    E = scipy.linalg.expm(M)
    N = 2000
    t = np.arange(N) * DT
    u = np.sin(1.3 * t) + 0.5 * np.sign(np.sin(0.4 * t))
    x, ys = np.zeros(2), []
    for j in range(N):
        ys.append(x[0])
        x = E[:2, :2] @ x + E[:2, 2] * u[j]
    pairs, _ = run_pairs(FilteredPairs(2, DT, np.zeros(1), 30.0), np.array(ys), u)
    res = [(D[0, 2] + a * D[0, 1] + b * D[0, 0]) / c - uf[0] for D, uf in pairs]
    assert len(res) > N - 100
    assert np.max(np.abs(res)) < 5e-3


def test_no_pair_while_the_filters_remember_their_start_or_a_limited_input():
    P = FilteredPairs(2, DT, np.zeros(1), 30.0)
    m = P.memory
    assert m == math.ceil((3 + 3 * math.sqrt(3)) / (30.0 * DT))
    got = []
    for j in range(3 * m):
        got.append(P.add_output(np.zeros(1)) is not None)
        P.add_input(np.ones(1), usable=(j != 2 * m))
    first = got.index(True)
    assert first == m + 1  # the first output only starts the window; then m samples
    assert all(got[first : 2 * m + 1])
    assert not any(got[2 * m + 1 : 3 * m + 1])  # the limited input's memory


def test_the_noise_gain_is_the_continuous_formula_at_a_small_step():
    for n in (1, 2, 3):
        g = pair_noise_gains(n, 5.0, DT)  # w Δt = 0.05
        ref = [continuous_noise_gain(i, n + 1, 5.0, DT) for i in range(n + 1)]
        np.testing.assert_allclose(g, ref, rtol=0.06)


def test_the_rule_picks_w_in_the_loops_scales():
    omega = 3.0
    assert pair_filter_rule(2, DT, omega, None, None) == PAIR_FILTER_MULTIPLE * omega
    assert pair_filter_rule(2, DT, omega, None, 4.0) == 4.0 * omega
    assert pair_filter_rule(2, DT, omega, 0.0, 500.0) == pytest.approx(1.0 / DT)  # w Δt <= 1
    rel = 0.1  # inside the clamps: the top derivative's noise is the ratio of its scale
    w = pair_filter_rule(2, DT, omega, rel, None)
    assert PAIR_FILTER_FLOOR * omega < w < PAIR_FILTER_CEILING * omega
    g = continuous_noise_gain(2, 3, w, DT)
    assert rel * g == pytest.approx(PAIR_FILTER_NOISE_RATIO * omega**2)
    assert pair_filter_rule(2, DT, omega, 10.0, None) == PAIR_FILTER_FLOOR * omega
    # in other units (ms, an output near 1e-2): the same w in those units
    assert pair_filter_rule(2, 1e-4, 300.0, 0.01, None) <= 1e4


@pytest.mark.parametrize(
    "make",
    [
        lambda: Adaptation(pairs="raw"),
        lambda: Adaptation(pair_bandwidth=0.0),
        lambda: Adaptation(pair_bandwidth=float("nan")),
        lambda: FilteredPairs(2, DT, np.zeros(1), 0.0),
        lambda: FilteredPairs(2, DT, np.zeros(1), 10.0, filter_order=2),
    ],
)
def test_bad_pair_settings_are_refused_by_name(make):
    with pytest.raises(
        (InvalidParameterError, NonFiniteError), match=r"pairs|pair_bandwidth|speed|filter_order"
    ):
        make()


@pytest.fixture(scope="module")
def inverse():
    F = design_filter(1.5, 0.9)
    recipe = IdentificationRecipe.dissertation(n_mf=3, n_samples=400, integrator="rk")
    return F, identify(seed_plant("pendulum"), F, recipe).inverse


def adaptive_run(inverse, pairs, sd, engine="auto", t_final=10.0):
    F, inv = inverse
    c = NIMC(F, copy.deepcopy(inv), adaptation=Adaptation(pairs=pairs))
    res = simulate(
        seed_plant("pendulum", "4.2"),
        c,
        square(-0.2, 0.2, 10.0),
        DT,
        t_final,
        "rk",
        measurement_noise=sd,
        seed=1,
        engine=engine,
    )
    return res, c


def test_filtered_pairs_keep_the_literal_adaptive_loop_learning_through_an_encoders_noise(
    inverse,
):
    # §3.8's strategy as reproduce runs it (finite differences, λΔt 0.3), 1e-3 rad of
    # noise: the window's second derivative carries ~24 rad/s² of noise and RLS learns
    # it (measured: MSE 1.69 or divergence); the filter's pairs learn (measured 4.07e-5)
    window, _ = adaptive_run(inverse, "window", 1e-3)
    filtered, c = adaptive_run(inverse, "filter", 1e-3)
    assert window.diverged or float(window.mse[0]) > 1e-2
    assert not filtered.diverged and float(filtered.mse[0]) < 1e-4
    assert sum(m.n_updates_ for m in c.adapted_inverse.models) > 0
    assert isinstance(c.law.pairs, FilteredPairs)


def test_the_default_pairs_are_the_window(inverse):
    _, c = adaptive_run(inverse, "window", None, t_final=0.1)
    assert isinstance(c.law.pairs, LearningPairs)
    assert Adaptation().pairs == "window"


@pytest.mark.parametrize("jit", [None, False])
def test_compiled_and_python_engines_agree_on_the_filter_pairs_with_the_same_seed(inverse, jit):
    # 3 s at 1e-3 rad: the learning transient, RLS steps and events included
    py, cp = adaptive_run(inverse, "filter", 1e-3, engine="python", t_final=3.0)
    F, inv = inverse
    cc = NIMC(F, copy.deepcopy(inv), adaptation=Adaptation(pairs="filter"))
    co = simulate(
        seed_plant("pendulum", "4.2"),
        cc,
        square(-0.2, 0.2, 10.0),
        DT,
        3.0,
        "rk",
        measurement_noise=1e-3,
        seed=1,
        engine="casadi",
        jit=jit,
    )
    assert co.meta["engine"].startswith("casadi")
    steps = sum(m.n_updates_ for m in cp.adapted_inverse.models)
    assert steps > 50
    assert sum(m.n_updates_ for m in cc.adapted_inverse.models) == steps
    np.testing.assert_allclose(co.u, py.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(co.y, py.y, rtol=0, atol=1e-12)
    for m, mp in zip(cc.adapted_inverse.models, cp.adapted_inverse.models, strict=True):
        np.testing.assert_allclose(m.theta_, mp.theta_, rtol=0, atol=1e-8)
    assert [(e.k, e.kind) for e in cc.law.events] == [(e.k, e.kind) for e in cp.law.events]


def test_a_mimo_run_with_filter_pairs_compiles_to_the_same_loop():
    # the robot: two outputs, two FBF models (the filters' k x q states column by column)
    from nimc_toolbox.controllers import inverse_structure

    F = design_filter(4 / (0.9 * 4.5), 0.9, rule="dissertation")
    robot = seed_plant("cylindrical_robot")
    recipe = IdentificationRecipe.dissertation(n_mf=3, integrator="rk")
    inv = identify(robot, F, recipe, structure=inverse_structure(robot)).inverse
    out = []
    for engine in ("python", "casadi"):
        c = NIMC(F, copy.deepcopy(inv), adaptation=Adaptation(pairs="filter"))
        res = simulate(
            seed_plant("cylindrical_robot", "4.3"),
            c,
            "square",
            DT,
            3.0,
            "rk",
            engine=engine,
            measurement_noise=1e-3,
            seed=1,
        )
        out.append((res, [m.n_updates_ for m in c.adapted_inverse.models]))
    (py, n_py), (co, n_co) = out
    assert co.meta["engine"].startswith("casadi")
    assert n_py == n_co and min(n_py) > 50
    np.testing.assert_allclose(co.u, py.u, rtol=0, atol=1e-8)
