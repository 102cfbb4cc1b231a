import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from nimc_toolbox.fuzzy import fbf_basis, fbf_predict, grid_centres

CENTRES = np.tile(grid_centres(5, (-6.0, 6.0)), (3, 1))
SIGMA = np.full(3, 3.0)

anywhere = st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False)


def test_default_grid_is_fig_4_4():
    np.testing.assert_array_equal(grid_centres(5, (-6, 6)), [-6, -3, 0, 3, 6])
    np.testing.assert_array_equal(grid_centres(1, (-6, 6)), [0])


@settings(max_examples=300)
@given(z=arrays(float, (4, 3), elements=anywhere))
def test_basis_sums_to_one_everywhere(z):
    p = fbf_basis(z, CENTRES, SIGMA)
    assert p.shape == (4, 125)
    assert np.all(np.isfinite(p))
    assert np.all(p >= 0)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)


@given(
    z=arrays(float, (3, 2), elements=st.floats(-50, 50)),
    sigma=st.floats(0.01, 10.0),
)
def test_basis_sums_to_one_for_narrow_and_wide_terms(z, sigma):
    centres = np.tile(grid_centres(5, (-6.0, 6.0)), (2, 1))
    p = fbf_basis(z, centres, np.full(2, sigma))
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)


def test_basis_is_eq_2_31_written_out():
    rng = np.random.default_rng(0)
    z = rng.uniform(-7, 7, size=(20, 3))
    p = fbf_basis(z, CENTRES, SIGMA)
    c = CENTRES[0]
    for s in range(z.shape[0]):
        mu = [np.exp(-(((z[s, i] - c) / 3.0) ** 2)) for i in range(3)]
        pseudo = np.array(
            [mu[0][j] * mu[1][k] * mu[2][m] for j in range(5) for k in range(5) for m in range(5)]
        )
        np.testing.assert_allclose(p[s], pseudo / pseudo.sum(), rtol=1e-12)


def test_far_outside_the_domain_the_edge_rule_takes_all_weight():
    p = fbf_basis(np.array([[1e6, -1e250, 0.0]]), CENTRES, SIGMA)
    w_mid = np.exp(-((np.array([-6, -3, 0, 3, 6]) / 3.0) ** 2))
    want = np.zeros((5, 5, 5))
    want[4, 0, :] = w_mid / w_mid.sum()
    np.testing.assert_allclose(p[0], want.ravel(), atol=1e-300)


def test_predict_kernel_equals_basis_times_theta():
    rng = np.random.default_rng(1)
    z = rng.uniform(-8, 8, size=(500, 3))
    theta = rng.standard_normal(125)
    np.testing.assert_allclose(
        fbf_predict(z, CENTRES, SIGMA, theta), fbf_basis(z, CENTRES, SIGMA) @ theta, rtol=1e-12
    )


def test_seed_one_input_four_rule_example_by_hand():
    # eq 2.25-2.28: mu_j(x) = exp(-(x - x_j)^2 / 2), x_j = -3, -1, 1, 3, i.e. sigma = sqrt(2)
    centres = grid_centres(4, (-3.0, 3.0))[None, :]
    np.testing.assert_array_equal(centres[0], [-3, -1, 1, 3])
    sigma = np.array([np.sqrt(2.0)])
    # at x = 0: mu = (e^-4.5, e^-0.5, e^-0.5, e^-4.5)
    e1, e2 = np.exp(-4.5), np.exp(-0.5)
    want0 = np.array([e1, e2, e2, e1]) / (2 * e1 + 2 * e2)
    # at x = 1: mu = (e^-8, e^-2, e^0, e^-2)
    m = np.array([np.exp(-8), np.exp(-2), 1.0, np.exp(-2)])
    want1 = m / m.sum()
    p = fbf_basis(np.array([[0.0], [1.0]]), centres, sigma)
    np.testing.assert_allclose(p, [want0, want1], rtol=1e-14)
    theta = np.array([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(
        fbf_predict(np.array([[0.0]]), centres, sigma, theta), [2.5], rtol=1e-14
    )
    np.testing.assert_allclose(
        fbf_predict(np.array([[1.0]]), centres, sigma, theta), [want1 @ theta], rtol=1e-14
    )
