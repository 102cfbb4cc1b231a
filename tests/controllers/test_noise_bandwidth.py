"""Where sensor noise reaches the input, and the inner loop that noise_sd lowers for it."""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.controllers._noise_bandwidth import (
    BANDWIDTH_STEP,
    INNER_FLOOR,
    command_noise_gain,
    noise_limited_bandwidth,
)
from nimc_toolbox.estimation import FiniteDifference, KalmanDifferentiator
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.filters import DiscreteFilter, design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square

F1 = design_filter(1.0, order=1)  # pole 4 / s
F2 = design_filter(1.5, 0.9)


def double_integrator() -> Plant:
    """y'' = u / 2 on [0, 1]: a linear plant whose inverse is u = 2 w."""
    return Plant(
        lambda d, u, p: 2.0 * d[2] - u,
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={},
        operating_range=[(0.0, 1.0)],
        name="double integrator",
    )


def first_order() -> Plant:
    return Plant(
        lambda d, u, p: d[1] + d[0] - u,
        order=1,
        outputs=["y"],
        inputs=["u"],
        parameters={},
        operating_range=[(0.0, 1.0)],
        name="lag",
    )


# ---------------------------------------------------------------- the gain, by hand


@pytest.mark.parametrize("lam_dt", [0.05, 0.3, 0.7])
def test_the_estimate_path_of_order_one_is_the_hand_computed_series(lam_dt):
    """Order 1, finite differences, a = 0 (no feedback path): x̂ = y_{k-1}, and
    w_k = v'_k + λ (v_k - x̂ - Δt w_{k-1}); a unit impulse on y gives w_k = -λ ρ^k with
    ρ = -λΔt, so ||Δh||² = λ² + λ² (1 - ρ)² / (1 - ρ²) = 2 λ² / (1 - λΔt)."""
    dt = 0.01
    lam = lam_dt / dt
    F = DiscreteFilter([F1], dt)
    g = command_noise_gain(1, dt, lam, FiniteDifference(1), F, a=0.0)
    assert g.shape == (1,)
    np.testing.assert_allclose(g[0], np.sqrt(2 * lam**2 / (1 - lam_dt)), rtol=1e-10)


def test_the_feedback_path_of_order_one_is_the_hand_computed_filter():
    """λ → 0 leaves the feedback path alone: w = v' with v the backward-Euler filter of
    e = -a d, d = y - v: v_k = (v_{k-1} + c e_k) / (1 + c), c = ω Δt, v' = ω (e - v).
    Iterated here by hand, independently of DiscreteFilter."""
    dt, omega = 0.01, float(np.abs(F1.poles()).max())
    c = omega * dt
    v, prev, total = 0.0, 0.0, 0.0
    for k in range(5000):
        y = 1.0 if k == 0 else 0.0
        e = -(y - v)
        v_new = (v + c * e) / (1 + c)
        w = omega * (e - v_new)
        total += (w - prev) ** 2
        prev, v = w, v_new
    g = command_noise_gain(1, dt, 1e-12, FiniteDifference(1), DiscreteFilter([F1], dt))
    np.testing.assert_allclose(g[0], np.sqrt(total), rtol=1e-6)


def test_the_estimate_feedback_attenuates_the_feedback_path():
    dt = 0.01
    F = DiscreteFilter([F1], dt)
    est = KalmanDifferentiator(1, bandwidth=8.0)
    measured = command_noise_gain(1, dt, 1e-12, est, F, feedback="measured")
    estimate = command_noise_gain(1, dt, 1e-12, est, F, feedback="estimate")
    assert estimate[0] < 0.5 * measured[0]
    # finite differences estimate y by y itself: both feedbacks are the same
    fd = [
        command_noise_gain(1, dt, 20.0, FiniteDifference(1), F, feedback=f)
        for f in ("measured", "estimate")
    ]
    np.testing.assert_allclose(fd[0], fd[1], rtol=1e-12)


def test_the_rule_is_the_largest_step_within_the_ratio_and_never_below_the_floor():
    dt, speed = 0.01, 3.0
    rel = np.array([1e-3])

    def gain(lam):  # a gain growing as λ²: the test is 1e-3 λ² <= ratio ω²
        return np.array([lam**2])

    ratio = 0.5
    bw = noise_limited_bandwidth(0.3, dt, 2, speed, rel, gain, ratio=ratio, floor=1.0)
    # by hand: λ <= ω sqrt(ratio / 1e-3) = 3 sqrt(500) = 67.08 / s, λΔt = 0.6708
    assert bw == 0.3  # already within
    bw = noise_limited_bandwidth(0.3, dt, 2, speed, rel, gain, ratio=0.01, floor=1.0)
    limit = speed * np.sqrt(0.01 / 1e-3) * dt  # 0.0949
    j = int(np.ceil(np.log(limit / 0.3) / np.log(BANDWIDTH_STEP)))
    assert bw == pytest.approx(0.3 * BANDWIDTH_STEP**j, rel=1e-12)
    assert bw <= limit < bw / BANDWIDTH_STEP
    # the floor: λ never below floor ω
    bw = noise_limited_bandwidth(0.3, dt, 2, speed, rel, gain, ratio=1e-9, floor=INNER_FLOOR)
    assert bw == pytest.approx(INNER_FLOOR * speed * dt)


# ---------------------------------------------------------------- in the loop


def noisy_run(controller, plant, sd, engine="auto", t_final=6.0):
    return simulate(
        plant,
        controller,
        square(0.3, 0.7, 4.0),
        0.01,
        t_final,
        "rk",
        measurement_noise=sd or None,
        seed=3,
        engine=engine,
    )


def test_the_noise_on_the_command_is_what_the_gain_predicts_and_is_attenuated():
    """On y'' = u / 2 (inverse u = 2 w) with 1 % noise: the command's noise per sample
    (noisy run minus the clean run of the same controller) is σ ||Δh|| (the open-loop
    gain; the plant's own feedback is slow), and noise_sd makes it much smaller than the
    default loop's."""
    plant, sd = double_integrator(), 0.01

    def command_noise(**options):
        runs = [noisy_run(NIMC(F2, ExactInverse(plant), **options), plant, s) for s in (sd, 0.0)]
        w = [r.signals["features"][:, 0, 2] for r in runs]
        return float(np.std(np.diff(w[0] - w[1])[100:]))

    tuned = command_noise(noise_sd=sd)
    c = NIMC(F2, ExactInverse(plant), noise_sd=sd)
    c.reset(0.01, np.zeros(1))
    lam = c.inner_bandwidth_used / 0.01
    predicted = (
        sd * command_noise_gain(2, 0.01, lam, c.estimator, c.discrete_filter, 1.0, c.feedback)[0]
    )
    assert tuned == pytest.approx(predicted, rel=0.2)
    default = command_noise()
    assert tuned < default / 20


def test_without_noise_sd_the_loop_is_bit_identical():
    plant = double_integrator()
    runs = [
        noisy_run(NIMC(F2, ExactInverse(plant), **kw), plant, 0.0, engine="python")
        for kw in ({}, {"noise_sd": 0.0}, {"feedback": "measured"}, {"noise_sd": None})
    ]
    for r in runs[1:]:
        np.testing.assert_array_equal(r.u, runs[0].u)
        np.testing.assert_array_equal(r.y, runs[0].y)
    c = NIMC(F2, ExactInverse(plant))
    assert c.feedback == "measured" and c.estimator is None


def test_the_estimate_feedback_changes_the_loop_only_when_asked():
    plant = double_integrator()
    est = KalmanDifferentiator(2, bandwidth=40.0)
    runs = {
        f: noisy_run(NIMC(F2, ExactInverse(plant), estimator=est, feedback=f), plant, 0.01)
        for f in ("measured", "estimate")
    }
    assert not np.allclose(runs["measured"].u, runs["estimate"].u)


def test_compiled_and_python_engines_agree_under_noise_sd():
    """The fixed NIMC noise_sd builds (estimate feedback, lowered λ, Kalman
    differentiator) gives the same run on both engines with the same seed (the adaptive
    one: tests/controllers/test_noise_learning.py); the command smoother is off here
    (compiled with it: tests/controllers/test_command_smoother.py)."""
    plant = first_order()
    sd = 0.01
    runs = {}
    for engine in ("python", "casadi"):
        c = NIMC(F1, ExactInverse(plant), noise_sd=sd, smooth_command=False)
        assert c.feedback == "estimate"
        runs[engine] = noisy_run(c, plant, sd, engine=engine, t_final=3.0)
    assert runs["casadi"].meta["engine"] != "python"
    np.testing.assert_allclose(runs["casadi"].u, runs["python"].u, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(runs["casadi"].y, runs["python"].y, rtol=1e-9, atol=1e-12)


def test_bad_feedback_is_refused_with_its_name():
    inv = ExactInverse(double_integrator())
    with pytest.raises(InvalidParameterError, match="feedback must be one of"):
        NIMC(F2, inv, feedback="filtered")
    with pytest.raises(InvalidParameterError, match="feedback='estimate' needs an estimator"):
        NIMC(F2, inv, feedback="estimate")
    assert NIMC(F2, inv, feedback="estimate", estimator=FiniteDifference(2)).feedback == (
        "estimate"
    )
