"""The command smoother noise_sd gives a fixed NIMC, and the flip probability behind it."""

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, AdaptiveStrategy, ExactInverse
from nimc_toolbox.controllers._command_smoother import (
    FLIP_TARGET,
    MULTIPLE_STEP,
    CommandSmoother,
    check_smooth,
    flip_probability,
    smoothed_response,
    smoother_multiple,
)
from nimc_toolbox.controllers._noise_bandwidth import command_noise_response
from nimc_toolbox.exceptions import InvalidParameterError, NotCompilableError
from nimc_toolbox.filters import DiscreteFilter
from nimc_toolbox.references import square
from nimc_toolbox.simulation import effort_metrics

from .test_noise_bandwidth import F2, double_integrator

# ------------------------------------------------------------ flip probability


def monte_carlo_flips(h: np.ndarray, n: int = 400_000) -> float:
    """The fraction of sign flips of Δu for u = h * white noise, counted."""
    noise = np.random.default_rng(0).standard_normal(n)
    du = np.diff(lfilter(h, [1.0], noise))[len(h) :]
    return float(np.mean(du[1:] * du[:-1] < 0))


def test_white_command_flips_two_thirds():
    """Δ of white noise has ρ₁ = -1/2: arccos(-1/2)/π = 2/3, exactly."""
    assert flip_probability(np.array([1.0])) == pytest.approx(2.0 / 3.0, abs=1e-15)
    assert monte_carlo_flips(np.array([1.0])) == pytest.approx(2.0 / 3.0, abs=0.005)


@pytest.mark.parametrize("pole", [0.3, 0.8, -0.5])
def test_flip_probability_is_sheppards_against_a_count(pole):
    """h a first-order response, and h twice low-passed: the counted flips of a long
    white-noise run agree with arccos(ρ₁)/π (standard error ~0.001)."""
    h1 = pole ** np.arange(200)
    h2 = np.convolve(h1, h1)[:200]
    for h in (h1, h2):
        assert flip_probability(h) == pytest.approx(monte_carlo_flips(h), abs=0.006)


def test_flip_probability_of_nothing_is_nan():
    assert math.isnan(flip_probability(np.zeros(5)))


# ------------------------------------------------------------ the smoother


@pytest.mark.parametrize("cutoff_dt", [0.05, 0.5, 2.0])
def test_the_smoother_is_a_critically_damped_pair_in_closed_form(cutoff_dt):
    """From rest at 0, a unit step: two sections of pole a give
    1 - a^k - k (1 - a) a^k after k samples (the discrete 1 - e^{-t}(1 + t))."""
    s = CommandSmoother(cutoff_dt)
    a = math.exp(-cutoff_dt)
    s.step(np.zeros(2))
    got = np.array([s.step(np.ones(2))[0] for _ in range(60)])
    k = np.arange(1, 61)
    np.testing.assert_allclose(got, 1 - a**k - k * (1 - a) * a**k, rtol=1e-12, atol=1e-15)


def test_the_smoother_starts_at_the_first_command_and_does_not_mutate_it():
    s = CommandSmoother(0.3)
    u = np.array([2.5, -1.0])
    for _ in range(3):
        np.testing.assert_array_equal(s.step(u), u)
    np.testing.assert_array_equal(u, [2.5, -1.0])
    s.reset()
    np.testing.assert_array_equal(s.step(np.array([7.0, 0.0])), [7.0, 0.0])


def test_bad_smoother_settings_are_refused_with_their_names():
    with pytest.raises(InvalidParameterError, match="cutoff_dt"):
        CommandSmoother(0.0)
    with pytest.raises(InvalidParameterError, match="order"):
        CommandSmoother(0.1, order=0)
    inv = ExactInverse(double_integrator())
    with pytest.raises(InvalidParameterError, match="smooth_command must be"):
        NIMC(F2, inv, smooth_command="yes")
    with pytest.raises(InvalidParameterError, match="smooth_command=True needs"):
        NIMC(F2, inv, formulation="dissertation", smooth_command=True)


def impulse_through_smoother(h: np.ndarray, cutoff_dt: float, extra: int) -> np.ndarray:
    s = CommandSmoother(cutoff_dt)
    s.step(np.zeros(1))  # from rest
    return np.array([s.step(np.array([x]))[0] for x in np.concatenate([h, np.zeros(extra)])])


def test_smoothed_response_is_the_smoother_stepped_on_the_response():
    h = 0.7 ** np.arange(30) - 0.2 * 0.95 ** np.arange(30)
    g = smoothed_response(h, 0.4)
    np.testing.assert_allclose(g, impulse_through_smoother(h, 0.4, len(g) - 30), atol=1e-14)
    assert abs(g[-1]) < 1e-14


@pytest.mark.parametrize("lam_dt", [0.025, 0.05])
def test_the_multiple_is_the_largest_whose_counted_flips_meet_the_target(lam_dt):
    """A white command (h = [1]): at the chosen c the smoothed noise, counted in a long
    run of CommandSmoother itself, flips at most FLIP_TARGET; at the next larger c of
    the grid it flips more (within the count's standard error)."""
    c = smoother_multiple(np.array([1.0]), lam_dt)

    def counted(mult):
        g = impulse_through_smoother(np.array([1.0]), mult * lam_dt, 2000)
        return monte_carlo_flips(g[np.abs(g) > 1e-18])

    assert counted(c) <= FLIP_TARGET + 0.006
    assert counted(c / MULTIPLE_STEP) > FLIP_TARGET - 0.006


def test_without_a_multiple_that_meets_the_target_the_least_flipping_is_taken():
    """A response that alternates (ρ₁ near -1) flips at every smoothing of the grid; the
    rule then takes the multiple of the smallest flip probability."""
    h = (-1.0) ** np.arange(400) * 0.999 ** np.arange(400)
    grid = [16 * MULTIPLE_STEP**j for j in range(40) if 16 * MULTIPLE_STEP**j >= 2]
    flips = [flip_probability(smoothed_response(h, m * 0.3)) for m in grid]
    assert min(flips) > FLIP_TARGET
    assert smoother_multiple(h, 0.3) == grid[int(np.argmin(flips))]


# ------------------------------------------------------------ in the NIMC


def run(c, plant, sd, engine="auto"):
    return simulate(
        plant,
        c,
        square(0.2, 0.8, 4.0),
        0.01,
        8.0,
        "rk",
        measurement_noise=sd,
        seed=3,
        engine=engine,
    )


def test_noise_sd_smooths_a_fixed_nimc_only():
    inv = ExactInverse(double_integrator())
    assert NIMC(F2, inv, noise_sd=0.01).smooth_command
    assert not NIMC(F2, inv).smooth_command
    assert not NIMC(F2, inv, noise_sd=0.0).smooth_command
    assert not NIMC(F2, inv, noise_sd=0.01, smooth_command=False).smooth_command
    assert NIMC(F2, inv, smooth_command=True).smooth_command


def test_the_adaptive_nimc_is_smoothed_only_when_noise_sd_says_so():
    """A law turns the default off unless ``with_law`` (noise_sd's own law, order >= 2:
    at the flip rule's c, not c = 4, Table 4.3's adaptive run stays below the fixed
    one); the dissertation's formulation has no λ for the cutoff."""
    sd = np.array([0.01])
    assert not check_smooth(None, sd, object(), True)
    # on under a law smooths the whole command (the learnt inverse moves u_ff)
    assert check_smooth(None, sd, object(), True, with_law=True) == "command"
    assert not check_smooth(None, None, object(), True, with_law=True)
    assert not check_smooth(None, sd, object(), False, with_law=True)
    assert check_smooth(None, sd, None, True) == "feedback"
    assert not check_smooth(None, sd, None, False)
    assert check_smooth(True, sd, object(), True) == "command"
    assert check_smooth(True, sd, None, True) == "feedback"
    assert check_smooth("feedback", sd, object(), True) == "feedback"  # given: kept
    assert not check_smooth(False, sd, object(), True, with_law=True)  # given: kept
    with pytest.raises(InvalidParameterError, match="smooth_command"):
        check_smooth("all", sd, None, True)
    di = ExactInverse(double_integrator())
    assert NIMC(F2, di, adaptation=Adaptation(), noise_sd=0.01).smooth_command
    assert not NIMC(F2, di, adaptation=Adaptation()).smooth_command  # noise-free: as before
    law = AdaptiveStrategy(Adaptation())  # a law the caller built is kept as it is
    assert not NIMC(F2, di, adaptation=law, noise_sd=0.01).smooth_command


@pytest.mark.parametrize("mode", [None, "command"])
def test_the_run_applies_the_smoother_to_the_command_and_the_chatter_drops(mode):
    """On y'' = u / 2 with 1 % noise: the applied input is the smoother (ω_c = 4 λ) of
    the inverse's command 2 w ("command"), or (the default, "feedback") 2 v_r'' plus
    the smoother of 2 w - 2 v_r'', v_r the filter driven by r alone; the run's chatter
    without the smoother is what arccos(ρ₁)/π of the loop's noise response predicts,
    and the smoother takes it below 0.3."""
    plant, sd = double_integrator(), 0.01
    c = NIMC(F2, ExactInverse(plant), noise_sd=sd, smooth_command=mode)
    assert c.smooth_command == (mode or "feedback")
    res = run(c, plant, sd)
    assert res.meta["engine"] != "python"  # compiled, the smoother in its state
    lam_dt = c.inner_bandwidth_used
    h = command_noise_response(
        2, 0.01, lam_dt / 0.01, c.estimator, c.discrete_filter, 1.0, c.feedback
    )
    assert c._u_smoother.cutoff_dt == pytest.approx(smoother_multiple(h[:, 0], lam_dt) * lam_dt)
    s = CommandSmoother(c._u_smoother.cutoff_dt)
    w = res.signals["features"][:, 0, 2]
    if mode == "command":
        expected = np.array([s.step(np.array([2.0 * wk]))[0] for wk in w])
    else:  # an independent filter on r alone: u_ff = 2 v_r''
        f = DiscreteFilter(F2, 0.01)
        f.reset(np.asarray(res.meta["y0_measured"]))  # the NIMC starts at the measured y_0
        u_ff = np.array(
            [2.0 * f.step(np.array([rk]))[0, 2] for rk in res.r[1:, 0]]
        )  # step k takes r_k
        expected = np.array(
            [uf + s.step(np.array([2.0 * wk - uf]))[0] for wk, uf in zip(w, u_ff, strict=True)]
        )
    np.testing.assert_allclose(res.u[1:, 0], expected, rtol=1e-12, atol=1e-12)

    raw = NIMC(F2, ExactInverse(plant), noise_sd=sd, smooth_command=False)
    res_raw = run(raw, plant, sd, engine="python")
    chatter_raw = effort_metrics(res_raw.u[:, 0])["chatter"]
    chatter = effort_metrics(res.u[:, 0])["chatter"]
    raw.reset(0.01, np.zeros(1))
    h = command_noise_response(
        2,
        0.01,
        raw.inner_bandwidth_used / 0.01,
        raw.estimator,
        raw.discrete_filter,
        1.0,
        raw.feedback,
    )[:, 0]
    assert chatter_raw == pytest.approx(flip_probability(h), abs=0.08)
    assert chatter_raw > 0.45
    assert chatter < 0.3
    assert res.mse[0] < 3 * res_raw.mse[0]


def test_smoothing_the_feedback_only_removes_the_lag_of_a_right_model():
    """The inverse is the plant's own (y'' = u / 2): smoothing the whole command delays
    the reference's feedforward (clean sensor: 5.9e-6, unsmoothed 6.5e-7); smoothing
    what the measurement adds (the default) leaves 1.2e-6, and under 1 % noise the
    two chatter alike (0.23) with the feedback mode no less accurate."""
    plant = double_integrator()
    res = {}
    for sd in (None, 0.01):
        for mode in ("command", "feedback"):
            c = NIMC(F2, ExactInverse(plant), noise_sd=0.01, smooth_command=mode)
            res[sd, mode] = run(c, plant, sd)
    assert res[None, "feedback"].mse[0] < 0.3 * res[None, "command"].mse[0]
    noisy = {m: res[0.01, m] for m in ("command", "feedback")}
    assert noisy["feedback"].mse[0] <= noisy["command"].mse[0]
    chatter = {m: r.metrics()["y"]["chatter"] for m, r in noisy.items()}
    assert chatter["feedback"] < 0.3
    assert abs(chatter["feedback"] - chatter["command"]) < 0.02


def test_the_compiled_smoother_gives_the_python_run_and_adaptation_stays_python():
    """The compiled step carries the sections and the started flag in its state."""
    plant = double_integrator()
    runs = {}
    for engine in ("numpy", "casadi"):  # numpy: NIMC.step itself
        c = NIMC(F2, ExactInverse(plant), noise_sd=0.01, u_limit=5.0)
        assert c.smooth_command
        runs[engine] = run(c, plant, 0.01, engine=engine)
    assert runs["casadi"].meta["engine"] != "python"
    np.testing.assert_allclose(runs["casadi"].u, runs["numpy"].u, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(runs["casadi"].y, runs["numpy"].y, rtol=1e-12, atol=1e-12)
    c = NIMC(F2, ExactInverse(plant), noise_sd=0.01, smooth_command="command")
    c.reset(0.01, np.zeros(1))
    names = c.casadi_step().state_names
    assert names[-3:] == ("smoother[0].{u[0]}", "smoother[1].{u[0]}", "smoother_started")
    c = NIMC(F2, ExactInverse(plant), noise_sd=0.01)  # "feedback": the filter on r after
    c.reset(0.01, np.zeros(1))
    names = c.casadi_step().state_names
    nf = c.discrete_filter.state.size
    assert names[-nf - 1 :] == (
        "smoother_started",
        *(f"feedforward_filter[{i}]" for i in range(nf)),
    )
    c = NIMC(F2, ExactInverse(plant), adaptation=Adaptation(), smooth_command=True)
    c.reset(0.01, np.zeros(1))
    with pytest.raises(NotCompilableError, match="smooth_command"):
        c.casadi_step()
