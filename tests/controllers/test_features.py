import numpy as np
import pytest

from nimc_toolbox.controllers._features import (
    FeatureMap,
    derivative_weights,
    dissertation_features,
    error_gains,
    robust_features,
    taylor_matrix,
)


def test_dissertation_features_are_eq_3_26():
    dt = 0.01
    v = np.array([0.5, -0.2])
    past = np.array([[0.48, -0.19], [0.45, -0.17]])  # y_{k-1}, y_{k-2}
    D = dissertation_features(v, past, dt)
    np.testing.assert_allclose(D[:, 0], v)
    np.testing.assert_allclose(D[:, 1], (v - past[0]) / dt)
    np.testing.assert_allclose(D[:, 2], (v - 2 * past[0] + past[1]) / dt**2)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_derivative_weights_are_exact_on_polynomials(n):
    rng = np.random.default_rng(0)
    c = rng.standard_normal(n + 1)
    h = 0.1
    t = -h * np.arange(n + 1)
    y = np.polyval(c, t)
    W = derivative_weights(n)
    for i in range(n):
        want = np.polyval(np.polyder(c, i), 0.0) * h**i if i else np.polyval(c, 0.0)
        assert W[i] @ y == pytest.approx(want, rel=1e-10, abs=1e-12)


def test_taylor_matrix_integrates_a_constant_top_derivative():
    Phi, Gamma = taylor_matrix(2, 0.5)
    x = np.array([1.0, 2.0])  # y, y'
    np.testing.assert_allclose(Phi @ x + Gamma * 3.0, [1 + 2 * 0.5 + 1.5 * 0.25, 2 + 1.5])
    np.testing.assert_allclose(error_gains(2, 4.0), [16.0, 8.0])  # (s + 4)^2


def test_robust_features_on_an_exact_trajectory_command_its_acceleration():
    """If y follows y(t) = v(t) = a + b t + c t^2 exactly, w = 2c and x_mid is exact."""
    a, b, c, dt = 0.3, -0.4, 0.7, 0.01
    n = 2
    tk = 1.0

    def y(t):
        return a + b * t + c * t**2

    past = np.array([[y(tk - dt * (1 + m))] for m in range(n + 1)])  # y_{k-1} ...
    V = np.array([[y(tk), b + 2 * c * tk, 2 * c]])
    args = (
        dt,
        derivative_weights(n),
        error_gains(n, 30.0),
        taylor_matrix(n, dt),
        taylor_matrix(n, dt / 2),
    )
    D = robust_features(V, past, np.array([2 * c]), *args)
    tm = tk - dt / 2
    np.testing.assert_allclose(D[0], [y(tm), b + 2 * c * tm, 2 * c], rtol=1e-10)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_feature_map_equals_the_reference_functions(n):
    rng = np.random.default_rng(n)
    dt, q = 0.01, 2
    V = rng.standard_normal((q, n + 1))
    past = rng.standard_normal((n + 1, q))
    w = rng.standard_normal(q)
    args = (
        dt,
        derivative_weights(n),
        error_gains(n, 25.0),
        taylor_matrix(n, dt),
        taylor_matrix(n, dt / 2),
    )
    np.testing.assert_allclose(
        FeatureMap.robust(n, dt, 25.0)(V, past, w),
        robust_features(V, past, w, *args),
        rtol=1e-10,
        atol=1e-8,
    )
    np.testing.assert_allclose(
        FeatureMap.dissertation(n, dt)(V, past, w),
        dissertation_features(V[:, 0], past[:n], dt),
        rtol=1e-10,
        atol=1e-6,
    )
