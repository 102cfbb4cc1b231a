import numpy as np
import pytest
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


def reference_weights(z, centres, sigma):
    """Normalised memberships of one input by eq 2.16 in 800-digit decimal arithmetic."""
    from decimal import Decimal, localcontext

    with localcontext() as ctx:
        ctx.prec = 800
        zd, s2 = Decimal(z), Decimal(sigma) ** 2
        sq = [(zd - Decimal(c)) ** 2 for c in centres]
        top = min(sq)
        w = [((top - q) / s2).exp() for q in sq]  # each w_k / w_nearest, no under/overflow
        total = sum(w)
        return np.array([float(v / total) for v in w])


MAX = np.finfo(float).max
FAR = [1e3, 1e17, 1e50, 1e99, 1e100, 1e101, 1e300, MAX]


@pytest.mark.parametrize("z", FAR + [-v for v in FAR] + [22.0, -25.0, 40.0])
def test_far_outside_the_weight_is_exact_and_on_the_edge_term(z):
    # (z - c)^2 rounds to one value for every centre once |z| > ~1e17: the stable path
    # must not take that for "all terms equally far" (it returned the rule average)
    p = fbf_basis(np.array([[z, 0.0, -z]]), CENTRES, SIGMA)
    w = [reference_weights(v, CENTRES[0], 3.0) for v in (z, 0.0, -z)]
    want = np.einsum("i,j,k->ijk", *w).ravel()
    np.testing.assert_allclose(p[0], want, rtol=1e-12, atol=1e-300)
    assert np.isfinite(p).all() and p.sum() == pytest.approx(1.0, rel=1e-14)
    if abs(z) >= 1e3:  # all weight on the nearest edge term (the README's promise)
        edge = 4 if z > 0 else 0
        one_hot = np.zeros(5)
        one_hot[edge] = 1.0
        np.testing.assert_allclose(p[0].reshape(5, 5, 5).sum(axis=(1, 2)), one_hot, atol=1e-280)
        np.testing.assert_allclose(
            p[0].reshape(5, 5, 5).sum(axis=(0, 1)), one_hot[::-1], atol=1e-280
        )


@pytest.mark.parametrize("sigma", [0.01, 1.0, 3.0, 50.0])
def test_far_outside_with_narrow_and_wide_terms(sigma):
    centres = np.tile(grid_centres(5, (-6.0, 6.0)), (1, 1))
    for z in (60.0, 1e5, 1e17, -1e99, 1e300, -MAX):
        p = fbf_basis(np.array([[z]]), centres, np.array([sigma]))
        np.testing.assert_allclose(
            p[0], reference_weights(z, centres[0], sigma), rtol=1e-12, atol=1e-300
        )


def test_infinite_normalised_inputs_are_the_limit():
    # z = x * scale overflows to inf for |x| near the largest float: the limit is the edge
    p = fbf_basis(np.array([[np.inf, -np.inf, 0.0]]), CENTRES, SIGMA)
    want = np.zeros((5, 5, 5))
    want[4, 0, :] = reference_weights(0.0, CENTRES[0], 3.0)
    np.testing.assert_allclose(p[0], want.ravel(), rtol=1e-12, atol=1e-300)
