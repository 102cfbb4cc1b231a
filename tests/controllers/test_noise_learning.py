"""Learning that noise cannot break (issue 26, item 3): the dead zone on pure noise."""

import copy

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import (
    NIMC,
    Adaptation,
    AdaptiveStrategy,
    SupervisedStrategy,
    Supervision,
)
from nimc_toolbox.controllers._noise_aware import (
    ADAPTIVE_ESTIMATOR_MULTIPLE,
    DEAD_ZONE_SIGMAS,
    NOISY_INNER_BANDWIDTH,
    PAIR_SMOOTHING,
)
from nimc_toolbox.controllers._noise_bandwidth import INNER_FLOOR
from nimc_toolbox.controllers._protocols import operating_span
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.estimation import KalmanDifferentiator
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.references import steps

F = design_filter(1.5, 0.9, rule="dissertation")
SD = 2e-3
"""Sensor noise (rad): twice the Table 4.2 benchmark's largest level."""


@pytest.fixture(scope="module")
def inverse():
    recipe = IdentificationRecipe.dissertation(n_mf=3, n_samples=400, integrator="rk")
    return identify(seed_plant("pendulum"), F, recipe).inverse


def at_rest(inverse, law, engine="auto", **options):
    """The pendulum held at 0 by a constant reference: only the sensor's noise moves d.

    The loop is the one ``noise_sd`` sets up (Kalman differentiator, slower inner loop,
    smoothed pairs); with finite differences and λΔt = 0.3 the noise shakes the plant
    itself by 3.5 σ (|d| up to 15 σ), which no dead zone on the noise level can tell
    from an error.
    """
    c = NIMC(F, copy.deepcopy(inverse), adaptation=law, noise_sd=SD, **options)
    res = simulate(
        seed_plant("pendulum", "4.2"),
        c,
        steps([0.0], [0.0]),
        0.01,
        5.0,
        "rk",
        measurement_noise=SD,
        seed=4,
        engine=engine,
    )
    return res, c


def updates(c):
    return sum(m.n_updates_ for m in c.adapted_inverse.models)


@pytest.mark.parametrize("engine", ["python", "casadi"])
def test_the_dead_zone_stops_learning_on_pure_noise(inverse, engine):
    # AdaptiveStrategy: a law noise_sd leaves as it is, and one that compiles
    _, c0 = at_rest(inverse, AdaptiveStrategy(Adaptation(scale=1.0, dead_zone=0.0)), engine)
    assert updates(c0) > 100  # the large-error criterion (1e-3 rad) fires on noise
    zone = AdaptiveStrategy(Adaptation(scale=1.0, dead_zone=DEAD_ZONE_SIGMAS * SD))
    quiet, c1 = at_rest(inverse, zone, engine)
    assert quiet.meta["engine"] == ("python" if engine == "python" else "casadi-c-loop")
    assert updates(c1) == 0
    for m, m0 in zip(c1.adapted_inverse.models, inverse.models, strict=True):
        np.testing.assert_array_equal(m.theta_, m0.theta_)
    assert not quiet.diverged


def test_the_supervised_strategy_noise_sd_builds_keeps_the_dead_zone(inverse):
    _, c = at_rest(inverse, Adaptation(scale=1.0))
    assert isinstance(c.law, SupervisedStrategy)
    assert c.law.settings.dead_zone == DEAD_ZONE_SIGMAS * SD
    assert updates(c) == 0
    # the prediction-error dead zone alone (no dead zone on d) cuts learning on noise
    # (on pairs of a fixed width: the pair rule would widen them at 2e-3 rad)
    pairs = {"learning_smoothing": PAIR_SMOOTHING}
    _, c = at_rest(inverse, Adaptation(scale=1.0, dead_zone=0.0), **pairs)
    law = SupervisedStrategy(Adaptation(scale=1.0, dead_zone=0.0))
    _, raw = at_rest(inverse, law, **pairs)
    assert 0 < updates(c) < updates(raw) / 3  # measured 28 against > 100


def test_the_estimate_feedback_gives_the_same_adaptive_run_on_both_engines(inverse):
    """noise_sd's feedback="estimate" with §3.8's strategy learning (no dead zone): the
    compiled C loop (the law sees d = ŷ - v there too) and the Python path agree."""
    runs = {}
    for engine in ("python", "casadi"):
        law = AdaptiveStrategy(Adaptation(scale=1.0, dead_zone=0.0))
        runs[engine] = at_rest(inverse, law, engine)
    (py, c_py), (cc, c_cc) = runs["python"], runs["casadi"]
    assert c_py.feedback == c_cc.feedback == "estimate"
    assert cc.meta["engine"] == "casadi-c-loop"
    assert updates(c_cc) == updates(c_py) > 100
    np.testing.assert_allclose(cc.u, py.u, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(cc.y, py.y, rtol=1e-8, atol=1e-10)


# ---------------------------------------------------------------- NIMC(..., noise_sd=)


def test_without_noise_sd_nothing_changes(inverse):
    for sd in (None, 0.0, [0.0]):
        c = NIMC(F, inverse, adaptation=Adaptation(), noise_sd=sd)
        assert c.estimator is None and c.learning_smoothing == 0
        assert type(c.law).__name__ == "AdaptiveStrategy"
        assert c.law.settings.dead_zone is None
    c0, c1 = NIMC(F, inverse), NIMC(F, inverse, noise_sd=0.0)
    c0.reset(0.01, np.zeros(1))
    c1.reset(0.01, np.zeros(1))
    assert c0.inner_bandwidth_used == c1.inner_bandwidth_used > NOISY_INNER_BANDWIDTH


def test_noise_sd_sets_the_estimator_of_a_fixed_nimc_and_lowers_its_inner_loop(inverse):
    c = NIMC(F, inverse, noise_sd=1e-3)
    assert isinstance(c.estimator, KalmanDifferentiator)
    # at the lowered λ an estimator at 2 λ destabilised an accurate inverse's loop
    assert c.estimator.inner_multiple == ADAPTIVE_ESTIMATOR_MULTIPLE
    assert c.law is None and c.learning_smoothing == 0
    assert c.feedback == "estimate"
    c.reset(0.01, np.zeros(1))
    free = NIMC(F, inverse)
    free.reset(0.01, np.zeros(1))
    # the noise rule lowers λ (docs/sensors.md), never below INNER_FLOOR filter speeds
    speed = float(np.abs(F.poles()).max())
    assert INNER_FLOOR * speed * 0.01 <= c.inner_bandwidth_used < free.inner_bandwidth_used
    given = NIMC(F, inverse, noise_sd=1e-3, inner_bandwidth=0.25)
    given.reset(0.01, np.zeros(1))
    assert given.inner_bandwidth_used == 0.25  # what the caller gives is kept


def test_noise_sd_sets_the_adaptive_nimc_together(inverse):
    span = float(np.max(operating_span(inverse)))
    # 1e-3 rad: a dead zone of 0.6 % of the span (2e-3 would be wide: the fixed loop's)
    c = NIMC(F, inverse, adaptation=Adaptation(), noise_sd=1e-3)
    assert isinstance(c.law, SupervisedStrategy)
    assert c.law.settings.dead_zone == pytest.approx(DEAD_ZONE_SIGMAS * 1e-3 / span)
    assert c.learning_smoothing == PAIR_SMOOTHING
    assert c.estimator.inner_multiple == ADAPTIVE_ESTIMATOR_MULTIPLE
    c.reset(0.01, np.zeros(1))
    assert c.inner_bandwidth_used == NOISY_INNER_BANDWIDTH
    # what the caller gives is kept
    sup = SupervisedStrategy(Adaptation(dead_zone=0.5), Supervision(window=7))
    est = KalmanDifferentiator(2, bandwidth_samples=0.2)
    c = NIMC(
        F,
        inverse,
        adaptation=sup,
        noise_sd=2e-3,
        estimator=est,
        learning_smoothing=2,
        inner_bandwidth=0.2,
    )
    assert c.law.settings.dead_zone == 0.5 and c.law.supervision.window == 7
    assert c.estimator is est and c.learning_smoothing == 2
    c.reset(0.01, np.zeros(1))
    assert c.inner_bandwidth_used == 0.2


@pytest.mark.parametrize("bad", [-1e-3, np.nan, [1e-3, 1e-3], "x", [[1e-3]]])
def test_a_bad_noise_sd_is_refused_by_name(inverse, bad):
    with pytest.raises(InvalidParameterError, match="noise_sd"):
        NIMC(F, inverse, noise_sd=bad)


def test_noise_sd_keeps_the_adaptive_nimc_learning_through_an_encoders_noise(inverse):
    """Table 4.2's pendulum, the 27-rule model, 1e-3 rad of noise (issue 26's goals)."""

    def mse_peak(noise, **options):
        c = NIMC(F, copy.deepcopy(inverse), **options)
        res = simulate(
            seed_plant("pendulum", "4.2"),
            c,
            "square",
            0.01,
            10.0,
            "rk",
            measurement_noise=noise or None,
            seed=1,
        )
        m = res.metrics()["theta"]
        return res.mse[0], m["u_peak"], m["chatter"]

    fixed, _, _ = mse_peak(1e-3)
    literal, _, _ = mse_peak(1e-3, adaptation=Adaptation())
    _, clean_peak, _ = mse_peak(0.0, adaptation=Adaptation())
    assert literal > 10 * fixed  # the literal strategy learns the noise (MSE 0.7, u 673)
    own_clean, _, _ = mse_peak(0.0, adaptation=Adaptation(), noise_sd=1e-3)
    noisy, peak, chatter = mse_peak(1e-3, adaptation=Adaptation(), noise_sd=1e-3)
    # measured with the command smoother (without it: 7.2e-5 / 6.0 / 0.53)
    assert noisy < fixed / 100  # 3.6e-4 against the fixed 0.047
    assert noisy < 3 * own_clean  # 1.45x the same settings without noise
    assert peak < 2 * clean_peak  # 9.0 against 4.96
    assert chatter <= 0.3  # 0.155


def test_a_first_order_adaptive_nimc_keeps_its_inner_loop_under_noise_sd():
    import casadi as ca

    from nimc_toolbox.controllers import ExactInverse
    from nimc_toolbox.plants import Plant

    tank = Plant(
        lambda d, u, p: d[1] + 0.5 * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u,
        order=1,
        outputs=["h"],
        inputs=["q"],
        parameters={},
        operating_range=[(0.8, 1.6)],
    )
    F1 = design_filter(2.0, order=1)
    free = NIMC(F1, ExactInverse(tank), adaptation=Adaptation())
    noisy = NIMC(F1, ExactInverse(tank), adaptation=Adaptation(), noise_sd=8e-3)
    for c in (free, noisy):
        c.reset(0.01, np.ones(1))
    assert noisy.inner_bandwidth_used == free.inner_bandwidth_used > NOISY_INNER_BANDWIDTH
    assert isinstance(noisy.estimator, KalmanDifferentiator)


def test_noise_sd_keeps_a_law_the_caller_built(inverse):
    class Mine(SupervisedStrategy):
        pass

    law = Mine(Adaptation())
    c = NIMC(F, inverse, adaptation=law, noise_sd=1e-3)
    assert c.law is law and law.settings.dead_zone is None
    assert c.learning_smoothing == PAIR_SMOOTHING  # the rest is still set


def test_the_prediction_dead_zone_skips_pairs_the_model_explains_within_their_noise(inverse):
    from nimc_toolbox.controllers import AdaptationContext

    law = SupervisedStrategy(Adaptation(), Supervision(noise_sd=1e-3))
    law.reset(AdaptationContext(0.01, np.zeros(1), copy.deepcopy(inverse), 2, "robust", 1.0))
    W = law.strategy.pairs.weights
    np.testing.assert_allclose(law._feature_noise[0], 1e-3 * np.linalg.norm(W, axis=1))
    D = np.array([[0.05, 0.1, 0.5]])
    u = np.asarray(law.inverse(D), dtype=float)
    assert law._within_noise(D, u)  # predicted exactly: nothing to learn
    assert law._within_noise(D, u + 1e-3)
    assert not law._within_noise(D, u + 10.0)
    off = SupervisedStrategy(Adaptation())
    off.reset(AdaptationContext(0.01, np.zeros(1), copy.deepcopy(inverse), 2, "robust", 1.0))
    assert off._feature_noise is None and "noise" not in off.n_skipped


@pytest.mark.parametrize(
    "kw", [{"noise_sd": -1e-3}, {"noise_sd": np.nan}, {"prediction_dead_zone": -1.0}]
)
def test_bad_supervision_noise_settings_are_refused_by_name(kw):
    with pytest.raises(InvalidParameterError, match=next(iter(kw))):
        Supervision(**kw)
