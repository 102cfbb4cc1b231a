"""State estimators against the true derivatives of known signals plus noise."""

import math

import numpy as np
import pytest

from nimc_toolbox.controllers._features import realized_weights
from nimc_toolbox.controllers._learning import LearningPairs
from nimc_toolbox.estimation import (
    ExtendedKalman,
    FiniteDifference,
    KalmanDifferentiator,
    SavitzkyGolay,
    StateEstimator,
    estimate_noise_sd,
    polynomial_weights,
    quantize,
    window_error_bound,
)
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.plants import make_stepper, seed_plant

DT = 0.01
W = 2.0  # rad/s of the test sine


def _run(est, y):
    est.reset(DT, y[:1])
    return np.array([est.update(y[k : k + 1], np.zeros(1))[:, 0] for k in range(len(y))])


def _sine(n_samples):
    t = np.arange(n_samples) * DT
    true = np.array([W**i * np.sin(W * t + i * math.pi / 2) for i in range(3)]).T
    return t, true


@pytest.mark.parametrize(
    "est", [FiniteDifference(2), SavitzkyGolay(2, 25), SavitzkyGolay(2, 41, degree=3)]
)
def test_window_estimators_meet_their_error_theory(est):
    """Bias within the Taylor bound, noise part with the predicted standard deviation."""
    sd = 1e-3
    t, true = _sine(3000)
    noise = np.random.default_rng(0).standard_normal(len(t)) * sd
    clean = _run(est, true[:, 0])
    noisy = _run(est, true[:, 0] + noise)
    at_sd, bias = window_error_bound(est.weights, DT, 0.0, est.degree, sd, W ** (est.degree + 1))
    k = slice(est.window, None)  # after the window has filled
    err_clean = np.abs(clean[k] - true[k]).max(axis=0)
    assert np.all(err_clean <= bias * (1 + 1e-9) + 1e-12)
    spread = (noisy[k] - clean[k]).std(axis=0)
    np.testing.assert_allclose(spread, at_sd, rtol=0.06)


def test_finite_difference_is_the_nimc_default_weights():
    from nimc_toolbox.controllers._features import derivative_weights

    np.testing.assert_allclose(
        FiniteDifference(3).weights[:3, ::-1], derivative_weights(3), atol=1e-12
    )


def test_kalman_differentiator_is_unbiased_on_its_model_with_the_predicted_covariance():
    """A quadratic follows the chain model exactly: the error is the stationary filter's."""
    sd = 1e-3
    n_samples = 8000
    t = np.arange(n_samples) * DT
    true = np.column_stack([0.3 * t**2 - t, 0.6 * t - 1.0, np.full_like(t, 0.6)])
    est = KalmanDifferentiator(2, bandwidth_samples=0.3, noise_sd=sd)
    noise = np.random.default_rng(1).standard_normal(n_samples) * sd
    est.reset(DT, true[:1, 0])
    est._x[:, 0] = true[0]  # start on the trajectory: no transient
    out = np.array(
        [
            est.update(true[k : k + 1, 0] + noise[k : k + 1], np.zeros(1))[:, 0]
            for k in range(n_samples)
        ]
    )
    err = out[1:] - true[1:]
    theory = np.sqrt(np.diag(est.noise_covariance))
    assert np.all(theory <= np.sqrt(np.diag(est.error_covariance)))
    np.testing.assert_allclose(err.std(axis=0), theory, rtol=0.08)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * theory / math.sqrt(n_samples / 200))
    # noise is reduced against finite differences on every level
    fd = _run(FiniteDifference(2), true[:, 0] + noise)
    assert np.all(err.std(axis=0) < (fd[3:] - true[3:]).std(axis=0))


def test_extended_kalman_beats_finite_differences_on_its_model():
    plant = seed_plant("pendulum", "4.1")
    sd = 1e-3
    stepper = make_stepper(plant, DT, "rk")
    stepper.reset(np.zeros(2))
    u = 0.05 * np.sin(np.arange(1500) * DT * 3.0)
    X = np.array([stepper.step([uk]) * 0 + stepper.state for uk in u])
    noise = np.random.default_rng(2).standard_normal(len(u)) * sd
    ekf = ExtendedKalman(plant, sd, input_sd=1e-4)
    ekf.reset(DT, np.zeros(1))
    est = np.array([ekf.update(X[k, :1] + noise[k], u[k : k + 1])[:2, 0] for k in range(len(u))])
    fd = _run(FiniteDifference(2), X[:, 0] + noise)[:, :2]
    k = slice(200, None)
    e_ekf = (est[k] - X[k]).std(axis=0)
    e_fd = (fd[k] - X[k]).std(axis=0)
    assert e_ekf[0] < 0.5 * sd
    assert e_ekf[1] < 0.1 * e_fd[1]


def test_estimate_noise_sd_reads_the_noise_of_a_smooth_signal():
    t, true = _sine(4000)
    for sd in (1e-4, 1e-3, 1e-2):
        y = true[:, 0] + np.random.default_rng(3).standard_normal(len(t)) * sd
        assert estimate_noise_sd(y)[0] == pytest.approx(sd, rel=0.06)
    # no noise: |∇³y| <= W³Δt³, so the estimate stays below W³Δt³ / sqrt(20)
    assert estimate_noise_sd(true[:, 0])[0] <= W**3 * DT**3 / math.sqrt(20)
    # quantised noise: the quantiser adds its uniform error, Δ²/12
    y = quantize(
        true[:, :1] + np.random.default_rng(4).standard_normal((len(t), 1)) * 1e-3, np.array([1e-3])
    )
    assert estimate_noise_sd(y)[0] == pytest.approx(math.sqrt(1e-6 + 1e-6 / 12), rel=0.06)


def test_estimators_are_state_estimators_and_check_input():
    for est in (FiniteDifference(1), SavitzkyGolay(2), KalmanDifferentiator(2)):
        assert isinstance(est, StateEstimator)
    with pytest.raises(InvalidParameterError, match="degree must be < window"):
        SavitzkyGolay(2, 3, degree=3)
    with pytest.raises(InvalidParameterError, match="order must be an integer >= 1"):
        FiniteDifference(0)
    with pytest.raises(InvalidParameterError, match="noise_sd"):
        ExtendedKalman(seed_plant("pendulum", "4.1"), 0.0)
    with pytest.raises(InvalidParameterError, match="N >= 11"):
        estimate_noise_sd(np.zeros(5))


def test_learning_pair_smoothing():
    """e = 0 is the realised window; e > 0 is exact on a polynomial of degree n + 1."""
    W0, _ = realized_weights(2, "robust")
    np.testing.assert_allclose(polynomial_weights(3, 4, 3, at=-1.5), W0, atol=1e-12)
    pairs = LearningPairs(2, "robust", DT, np.zeros(1), smoothing=4)
    assert pairs.lead == 5
    window = pairs.weights.shape[1]
    s = np.arange(window) - (window - 1) + 5.5  # sample times from t_{k-1/2}, in samples
    tt = s * DT
    y = 1.0 + 2.0 * tt - 3.0 * tt**2 + 4.0 * tt**3
    D = pairs.weights @ y
    np.testing.assert_allclose(D, [1.0, 2.0, -6.0], rtol=1e-7, atol=1e-7)
    with pytest.raises(InvalidParameterError, match="robust"):
        LearningPairs(2, "dissertation", DT, np.zeros(1), smoothing=2)
