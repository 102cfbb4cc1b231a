"""``NIMC(noise_sd=)`` in the plant's own scales (issue 26): the learning pairs' width and
the adaptive loop on a sensor whose noise is a percent of the span (a ms-scale stage)."""

import copy

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, ExactInverse
from nimc_toolbox.controllers._learning import LearningPairs
from nimc_toolbox.controllers._noise_aware import (
    ADAPTIVE_ESTIMATOR_MULTIPLE,
    NOISY_INNER_BANDWIDTH,
    PAIR_NOISE_RATIO,
    PAIR_SMOOTHING,
    PAIR_WIDTH_LIMIT,
    pair_smoothing_rule,
)
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square


def stage() -> Plant:
    """A micro-stage in ms: x'' + c x' + k (x - 0.01) = g tanh(u), x in [5, 15] mm."""
    return Plant(
        lambda d, u, p: d[2] + p.c * d[1] + p.k * (d[0] - 0.01) - p.g * ca.tanh(u),
        order=2,
        outputs=["x"],
        inputs=["u"],
        parameters={"c": 0.8, "k": 0.5, "g": 0.01},
        operating_range=[(0.005, 0.015)],
        input_range=[(-2.0, 2.0)],
        name="stage",
    )


def pair_noise(e, dt, relative, speed, n=2):
    W = LearningPairs(n, "robust", dt, np.zeros(1), e).weights
    return relative * np.linalg.norm(W[n]) / speed**n


@pytest.mark.parametrize(
    ("dt", "relative", "speed"),
    [(0.1, 0.01, 0.47), (0.01, 1e-3, 3.13), (1e-3, 0.02, 40.0), (0.1, 0.3, 0.47)],
)
def test_the_pair_rule_is_the_narrowest_window_within_its_noise_ratio(dt, relative, speed):
    e = pair_smoothing_rule(2, dt, relative, speed)
    widest = max(PAIR_SMOOTHING, int(PAIR_WIDTH_LIMIT / (speed * dt)))
    assert PAIR_SMOOTHING <= e <= widest
    if e < widest:
        assert pair_noise(e, dt, relative, speed) <= PAIR_NOISE_RATIO
    if e > PAIR_SMOOTHING:  # one narrower is too noisy
        assert pair_noise(e - 1, dt, relative, speed) > PAIR_NOISE_RATIO


def test_the_pair_rule_widens_with_the_noise_in_the_plants_scales():
    # the micro-stage (1 % of its span, dt 0.1 ms, filter pole 0.47 / ms) needs more than 5
    assert pair_smoothing_rule(2, 0.1, 0.01, 0.47) == 10
    # Table 4.2 at 1e-3 rad (span 1, dt 0.01 s, pole 3.13 / s) keeps the floor
    assert pair_smoothing_rule(2, 0.01, 1e-3, 3.13) == PAIR_SMOOTHING
    # the same plant in other time units: the same window
    assert pair_smoothing_rule(2, 1e-4, 0.01, 470.0) == 10
    # far too much noise: the width limit
    assert pair_smoothing_rule(2, 0.1, 0.3, 0.47) == int(PAIR_WIDTH_LIMIT / (0.47 * 0.1))


def test_a_wide_dead_zone_keeps_the_fixed_loop_and_a_narrow_one_the_slower():
    plant = stage()
    F = design_filter(10.0, 0.9)
    fixed = NIMC(F, ExactInverse(plant), noise_sd=1e-4)
    wide = NIMC(F, ExactInverse(plant), adaptation=Adaptation(), noise_sd=1e-4)  # 1 % span
    narrow = NIMC(F, ExactInverse(plant), adaptation=Adaptation(), noise_sd=1e-6)
    # a quantiser of 1 % of the span: sigma = step / sqrt(12), a dead zone of 1.7 %
    quantised = NIMC(F, ExactInverse(plant), adaptation=Adaptation(), noise_sd=1e-4 / 12**0.5)
    plain = NIMC(F, ExactInverse(plant))  # the noise-free loop
    for c in (fixed, wide, narrow, quantised, plain):
        c.reset(0.1, np.full(1, 0.01))
    # a wide dead zone runs the fixed NIMC's whole loop: the noise rule's λ (measured on
    # si_small under 1 % noise: u peak 1.90 -> 0.71, chatter 0.69 -> 0.27), the estimator
    # at 4 λ and the command smoother
    same_noise = NIMC(F, ExactInverse(plant), noise_sd=1e-4 / 12**0.5)
    same_noise.reset(0.1, np.full(1, 0.01))
    assert quantised.inner_bandwidth_used == same_noise.inner_bandwidth_used
    assert wide.inner_bandwidth_used == fixed.inner_bandwidth_used < plain.inner_bandwidth_used
    for c in (wide, quantised, narrow):
        assert c.estimator.inner_multiple == ADAPTIVE_ESTIMATOR_MULTIPLE
        assert c.smooth_command
    assert wide._u_smoother.cutoff_dt == fixed._u_smoother.cutoff_dt
    assert wide.learning_smoothing_used == 10
    assert narrow.estimator.inner_multiple == ADAPTIVE_ESTIMATOR_MULTIPLE
    assert narrow.inner_bandwidth_used == NOISY_INNER_BANDWIDTH
    assert narrow.learning_smoothing_used == PAIR_SMOOTHING
    given = NIMC(
        F, ExactInverse(plant), adaptation=Adaptation(), noise_sd=1e-4, learning_smoothing=3
    )
    given.reset(0.1, np.full(1, 0.01))
    assert given.learning_smoothing_used == 3  # what the caller gives is kept


def test_the_adaptive_nimc_is_no_worse_than_the_fixed_one_on_a_noisy_micro_stage():
    """The user trial: a ms-scale stage, noise 1 % of the span, the plant drifted.

    Before the pair rule and the wide-dead-zone rule the adaptive run grew (MSE 3.3e-7,
    27x the fixed loop's 1.2e-8, with README-default identification). The fixed NIMC's
    command smoother (on by default under noise_sd) trades a little accuracy for the
    input. Measured with the learned-range rule (``_noise_range``: λΔt 0.188 -> 0.111,
    the command's noise rms 0.34 -> 0.09 of the learned x'' half-range): unsmoothed MSE
    1.0e-7, u peak 0.44, chatter 0.63; smoothed 1.4e-7 / 0.33 / 0.29; adaptive 4.8e-8 /
    0.30 / 0.30 (before the rule: 2.7e-8 / 2.18 / 0.68, 3.4e-8 / 0.42 / 0.42 and 3.2e-8
    / 0.42 / 0.42). The adaptive NIMC (a dead zone of 6 % of the span) runs that
    smoothed loop and learns on it.
    """
    plant = stage()
    F = design_filter(10.0, 0.9)
    recipe = IdentificationRecipe(n_samples=400, integrator="rk")
    inverse = identify(plant, F, recipe).inverse
    drifted = plant.with_parameters(c=1.2, g=0.008)
    runs = {}
    for name, adaptation, smooth in (
        ("fixed", None, False),
        ("smoothed", None, None),
        ("adaptive", Adaptation(), None),
    ):
        c = NIMC(
            F, copy.deepcopy(inverse), adaptation=adaptation, noise_sd=1e-4, smooth_command=smooth
        )
        runs[name] = simulate(
            drifted, c, square(6e-3, 1.4e-2, 40.0), 0.1, 80.0, "rk", measurement_noise=1e-4, seed=1
        )
    assert runs["fixed"].verdict.kind.value in ("tracking", "inaccurate")
    # the adaptive NIMC runs the smoothed fixed loop under a wide dead zone
    assert runs["adaptive"].verdict.kind.value in ("tracking", "inaccurate")
    assert runs["adaptive"].mse[0] <= 1.05 * runs["smoothed"].mse[0]
    assert np.max(np.abs(runs["adaptive"].u)) < np.max(np.abs(runs["fixed"].u))
    assert runs["smoothed"].verdict.kind.value in ("tracking", "inaccurate")
    assert runs["smoothed"].mse[0] <= 1.5 * runs["fixed"].mse[0]
    assert np.max(np.abs(runs["smoothed"].u)) < np.max(np.abs(runs["fixed"].u))
    chatter = {k: r.metrics()["x"]["chatter"] for k, r in runs.items()}
    assert chatter["smoothed"] < 0.5 * chatter["fixed"]
    assert chatter["adaptive"] < 0.5 * chatter["fixed"]


def test_the_wide_adaptive_nimc_that_cannot_learn_is_the_fixed_nimc_sample_by_sample():
    """Independent reference: the fixed NIMC under the same noise_sd. An adaptive NIMC on
    an inverse it cannot adapt, with a wide dead zone (1 % noise: 6 % of the span), is
    the fixed loop; u agrees to round-off (the supervisor and the law act on nothing)."""
    plant = stage()
    F = design_filter(10.0, 0.9)
    runs = [
        simulate(
            plant,
            NIMC(F, ExactInverse(plant), adaptation=adaptation, noise_sd=1e-4),
            square(6e-3, 1.4e-2, 40.0),
            0.1,
            30.0,
            "rk",
            measurement_noise=1e-4,
            seed=2,
        )
        for adaptation in (None, Adaptation())
    ]
    np.testing.assert_allclose(runs[1].u, runs[0].u, rtol=0, atol=1e-12)
    assert np.max(np.abs(runs[0].u)) > 0.1  # a run that moved


def test_a_first_order_adaptive_nimc_keeps_its_estimator_under_a_wide_dead_zone():
    tank = Plant(
        lambda d, u, p: d[1] + 0.5 * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u,
        order=1,
        outputs=["h"],
        inputs=["q"],
        parameters={},
        operating_range=[(0.8, 1.6)],
    )
    c = NIMC(
        design_filter(2.0, order=1), ExactInverse(tank), adaptation=Adaptation(), noise_sd=8e-3
    )
    assert c.estimator.inner_multiple == ADAPTIVE_ESTIMATOR_MULTIPLE  # 6 σ / s = 6 %
    # no smoother on order 1 (the tank's adaptive run: 1.4e-5 -> 3.9e-5 with it)
    assert not c.smooth_command
