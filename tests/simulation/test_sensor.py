"""Sensors in simulate: the controller sees the measurement, MSE judges the true output."""

import numpy as np
import pytest

import nimc_toolbox as nt
from nimc_toolbox.controllers import NIMC, NMPC, Adaptation, ExactInverse, FuzzyInverse
from nimc_toolbox.estimation import (
    FiniteDifference,
    KalmanDifferentiator,
    SavitzkyGolay,
    measurement_noise,
    quantize,
)
from nimc_toolbox.exceptions import InvalidParameterError, ShapeError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.fuzzy import FBFRegressor
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.simulation._jit import c_compiler

F = design_filter(1.5, 0.9)
DESIGN, PLANT = seed_plant("pendulum", "4.1"), seed_plant("pendulum", "4.2")


class Seen:
    """A proportional controller that records what it is given."""

    def __init__(self):
        self.seen = []

    def reset(self, dt, y0):
        self.seen = [np.array(y0, dtype=float)]

    def step(self, r, y):
        self.seen.append(np.array(y, dtype=float))
        return 2.0 * (np.asarray(r) - np.asarray(y))


def test_controller_sees_the_measurement_and_mse_judges_the_true_output():
    c = Seen()
    res = nt.simulate(
        PLANT, c, "square", 0.01, 2.0, "rk", measurement_noise=1e-2, quantization=5e-3, seed=4
    )
    noise = measurement_noise(1e-2, res.t, 1, 4)
    meas = quantize(res.y + noise, np.array([5e-3]))
    seen = np.array(c.seen[1:])  # what step saw: y_0 ... y_{N-1}
    np.testing.assert_array_equal(seen, meas[:-1])
    np.testing.assert_array_equal(res.signals["y_measured"], meas[1:])
    assert res.meta["y0_measured"] == meas[0].tolist()
    assert not np.allclose(seen, res.y[:-1], atol=1e-3)  # the noise did reach the controller
    np.testing.assert_allclose(res.mse, ((res.y[1:] - res.y_d[1:]) ** 2).mean(axis=0), rtol=1e-15)
    mse_measured = ((meas[1:] - res.y_d[1:]) ** 2).mean(axis=0)
    assert abs(mse_measured[0] - res.mse[0]) > 1e-5  # the measurement's MSE holds the noise
    # the same seed measures the same noise; another seed does not
    again = nt.simulate(PLANT, Seen(), "square", 0.01, 2.0, "rk", measurement_noise=1e-2, seed=4)
    other = nt.simulate(PLANT, Seen(), "square", 0.01, 2.0, "rk", measurement_noise=1e-2, seed=5)
    assert not np.array_equal(again.y, other.y)
    np.testing.assert_array_equal(
        again.y,
        nt.simulate(PLANT, Seen(), "square", 0.01, 2.0, "rk", measurement_noise=1e-2, seed=4).y,
    )


def test_compiled_and_python_engines_agree_with_the_same_seed():
    runs = {}
    for engine in ("python", "casadi"):
        c = NIMC(F, ExactInverse(DESIGN))
        runs[engine] = nt.simulate(
            PLANT,
            c,
            "square",
            0.01,
            5.0,
            "rk",
            engine=engine,
            measurement_noise=1e-3,
            quantization=1e-3,
            seed=2,
        )
    a, b = runs["python"], runs["casadi"]
    assert b.meta["engine"] == "casadi"
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-12)
    clean = nt.simulate(PLANT, NIMC(F, ExactInverse(DESIGN)), "square", 0.01, 5.0, "rk")
    assert np.abs(clean.u - a.u).max() > 0.1  # the noise changed what the controller did


@pytest.mark.skipif(c_compiler() is None, reason="no C compiler")
def test_c_loop_and_python_agree_with_the_same_seed():
    """The adaptive NIMC in the C loop measures the same noise and quantiser as Python."""
    rng = np.random.default_rng(0)
    D = rng.uniform([-0.6, -2.0, -12.0], [0.6, 2.0, 12.0], size=(400, 3))
    exact = ExactInverse(DESIGN)
    u = np.array([exact(d[None, :])[0] for d in D])
    inv = FuzzyInverse([FBFRegressor(n_mf=3, domain=(-12, 12)).fit(D, u)], 1, 2)
    runs = {}
    for engine in ("python", "auto"):
        c = NIMC(F, inv, adaptation=Adaptation(), learning_smoothing=3)
        runs[engine] = nt.simulate(
            PLANT,
            c,
            "square",
            0.01,
            3.0,
            "rk",
            engine=engine,
            measurement_noise=1e-4,
            quantization=1e-4,
            seed=7,
        )
    a, b = runs["python"], runs["auto"]
    assert b.meta["engine"] == "casadi-c-loop"
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-9 * (1 + np.abs(a.u).max()))
    np.testing.assert_allclose(b.y, a.y, rtol=0, atol=1e-9 * (1 + np.abs(a.y).max()))
    np.testing.assert_array_equal(b.signals["y_measured"], a.signals["y_measured"])


@pytest.mark.parametrize(
    "est", [KalmanDifferentiator(2, bandwidth_samples=0.3), SavitzkyGolay(2, 12)], ids=repr
)
def test_a_nimc_with_an_estimator_compiles_and_agrees_with_python(est):
    runs = {}
    for engine in ("python", "casadi"):
        c = NIMC(F, ExactInverse(DESIGN), estimator=est)
        runs[engine] = nt.simulate(
            PLANT, c, "square", 0.01, 3.0, "rk", engine=engine, measurement_noise=1e-3, seed=1
        )
    assert runs["casadi"].meta["engine"] == "casadi"
    np.testing.assert_allclose(runs["casadi"].u, runs["python"].u, rtol=0, atol=1e-11)


def test_finite_difference_estimator_is_the_default_to_round_off():
    kw = dict(measurement_noise=1e-3, seed=1)
    a = nt.simulate(PLANT, NIMC(F, ExactInverse(DESIGN)), "square", 0.01, 3.0, "rk", **kw)
    b = nt.simulate(
        PLANT,
        NIMC(F, ExactInverse(DESIGN), estimator=FiniteDifference(2)),
        "square",
        0.01,
        3.0,
        "rk",
        **kw,
    )
    assert b.meta["engine"] == a.meta["engine"] == "casadi"
    c = NIMC(F, ExactInverse(DESIGN), estimator=FiniteDifference(2))
    d = nt.simulate(PLANT, c, "square", 0.01, 3.0, "rk", engine="python", **kw)
    np.testing.assert_allclose(d.u, a.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9)


def test_sensor_arguments_are_checked():
    t = np.arange(11) * 0.1
    assert measurement_noise(None, t, 2, None).shape == (11, 2)
    np.testing.assert_array_equal(measurement_noise(np.ones(11), t, 1), np.ones((11, 1)))
    np.testing.assert_array_equal(measurement_noise(lambda s: 2 * s, t, 1)[:, 0], 2 * t)
    sd = measurement_noise([0.0, 1.0], np.arange(5000) * 0.1, 2, 0)
    assert sd[:, 0].std() == 0 and sd[:, 1].std() == pytest.approx(1.0, rel=0.05)
    with pytest.raises(ShapeError, match="measurement_noise"):
        measurement_noise(np.ones(7), t, 1)
    with pytest.raises(InvalidParameterError, match="measurement_noise must be >= 0"):
        measurement_noise(-1.0, t, 1)
    with pytest.raises(InvalidParameterError, match="quantization must be >= 0"):
        nt.simulate(PLANT, Seen(), "step", 0.01, 0.1, "rk", quantization=-1.0)
    np.testing.assert_array_equal(
        quantize(np.array([[0.26, 0.26], [-0.24, -0.24]]), np.array([0.5, 0.0])),
        [[0.5, 0.26], [0.0, -0.24]],
    )


def test_the_nmpc_takes_an_estimator_finite_differences_are_its_default():
    kw = dict(measurement_noise=1e-3, seed=1)
    a = nt.simulate(PLANT, NMPC(F, DESIGN), "square", 0.01, 0.4, "rk", **kw)
    b = nt.simulate(
        PLANT, NMPC(F, DESIGN, estimator=FiniteDifference(2)), "square", 0.01, 0.4, "rk", **kw
    )
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-9)
    c = nt.simulate(
        PLANT,
        NMPC(F, DESIGN, estimator=KalmanDifferentiator(2, bandwidth_samples=0.3)),
        "square",
        0.01,
        0.4,
        "rk",
        **kw,
    )
    assert np.abs(np.diff(c.u[1:, 0])).sum() < 0.5 * np.abs(np.diff(a.u[1:, 0])).sum()
    with pytest.raises(InvalidParameterError, match="estimator has order 1"):
        NMPC(F, DESIGN, estimator=FiniteDifference(1))


def test_a_kalman_differentiator_with_inner_multiple_follows_the_nimc_inner_loop():
    est = KalmanDifferentiator(2, inner_multiple=2.0)
    c = NIMC(F, ExactInverse(DESIGN), estimator=est, inner_bandwidth=0.2)
    c.reset(0.01, np.zeros(1))
    assert est.bandwidth_used == pytest.approx(2.0 * 0.2 / 0.01)
    c = NIMC(F, ExactInverse(DESIGN), estimator=est, inner_bandwidth=0.9)
    c.reset(0.01, np.zeros(1))
    assert est.bandwidth_used == pytest.approx(1.2 / 0.01)  # MATCH_CAP
    free = KalmanDifferentiator(2, bandwidth_samples=0.3)
    NIMC(F, ExactInverse(DESIGN), estimator=free).reset(0.01, np.zeros(1))
    assert free.bandwidth_used == pytest.approx(30.0)
