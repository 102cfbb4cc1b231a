import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nimc_toolbox.exceptions import InvalidParameterError, NonFiniteError
from nimc_toolbox.fuzzy import (
    Gaussian,
    GeneralizedBell,
    MembershipFunction,
    Sigmoid,
    Trapezoidal,
    Triangular,
    gaussian,
    trapezoidal,
    triangular,
)

finite = st.floats(-1e6, 1e6, allow_nan=False)


def piecewise_triangle(x, a, b, c):
    """Eq 2.17 written literally, one point at a time."""
    if x <= a or x > c:
        return 0.0
    if x <= b:
        return (x - a) / (b - a)
    return (x - c) / (b - c)


def test_gaussian_matches_eq_2_16():
    x = np.linspace(-5, 5, 11)
    np.testing.assert_allclose(gaussian(x, 1.0, 2.0), np.exp(-(((x - 1.0) / 2.0) ** 2)), rtol=1e-15)
    assert gaussian(1.0, 1.0, 2.0) == 1.0


def test_triangle_matches_eq_2_17_away_from_degenerate_edges():
    a, b, c = -1.0, 0.5, 2.0
    x = np.linspace(-3, 4, 141)
    want = [piecewise_triangle(v, a, b, c) for v in x]
    np.testing.assert_allclose(triangular(x, a, b, c), want, atol=1e-15)


def test_trapezoid_matches_eq_2_18():
    a, b, c, d = -2.0, -1.0, 1.0, 3.0
    x = np.array([-3, -2, -1.5, -1, 0, 1, 2, 3, 4.0])
    want = [0, 0, 0.5, 1, 1, 1, 0.5, 0, 0]
    np.testing.assert_allclose(trapezoidal(x, a, b, c, d), want, atol=1e-15)


def test_shoulder_terms_reach_one_at_their_vertical_edge():
    # a == b: a left shoulder. Eq 2.17 as printed gives 0 at x == a == b.
    x = np.array([-2.0, -1.0, 0.0, 1.0])
    np.testing.assert_allclose(triangular(x, -1, -1, 1), [0, 1, 0.5, 0])
    np.testing.assert_allclose(trapezoidal([-2.0, -0.5, 0.0, 1.0], -1, 0, 1, 1), [0, 0.5, 1, 1])
    assert float(trapezoidal(1.0, -1, 0, 1, 1)) == 1.0


@given(x=finite, a=finite, w1=st.floats(0, 1e3), w2=st.floats(1e-3, 1e3))
def test_memberships_lie_in_unit_interval(x, a, w1, w2):
    b, c = a + w1, a + w1 + w2
    for mf in (Triangular(a, b, c), Gaussian(a, w2), GeneralizedBell(w2, 2.0, a), Sigmoid(1.0, a)):
        v = float(mf(x))
        assert 0.0 <= v <= 1.0
    assert float(Triangular(a, b, c)(b)) == 1.0


def test_terms_follow_the_protocol_and_report_their_peak():
    terms = [Gaussian(1, 1), Triangular(0, 1, 2), Trapezoidal(0, 1, 3, 4), GeneralizedBell(1, 2, 5)]
    assert [t.peak for t in terms] == [1, 1, 2, 5]
    assert all(isinstance(t, MembershipFunction) for t in terms)
    s = Sigmoid(2.0, 1.0)
    assert float(s(s.peak)) == pytest.approx(0.99)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Triangular(1, 0, 2), "a <= b <= c"),
        (lambda: Triangular(1, 1, 1), "a < c"),
        (lambda: Trapezoidal(0, 2, 1, 3), "a <= b <= c <= d"),
        (lambda: Gaussian(0, 0), "sigma must be > 0"),
        (lambda: Gaussian(0, -1), "sigma must be > 0"),
        (lambda: GeneralizedBell(0, 1, 0), "a must be > 0"),
        (lambda: Sigmoid(0, 1), "non-zero"),
        (lambda: Gaussian("x", 1), "c must be a real number"),
        (lambda: Gaussian("0.5", 1), "c must be a real number, got '0.5'"),
        (lambda: Gaussian(0.0, True), r"sigma must be a real number, got True \(a bool\)"),
        (lambda: Triangular(False, 0.5, 1), "a must be a real number"),
        (lambda: Trapezoidal(0, 1, 2, True), "d must be a real number"),
        (lambda: GeneralizedBell(1, True, 0), "b must be a real number"),
        (lambda: Sigmoid(True, 0), "a must be a real number"),
    ],
)
def test_invalid_parameters_raise_naming_them(make, match):
    with pytest.raises(InvalidParameterError, match=match):
        make()


def test_non_finite_parameters_raise():
    with pytest.raises(NonFiniteError, match="c must be finite"):
        Gaussian(np.nan, 1.0)
    with pytest.raises(NonFiniteError, match="b must be finite"):
        Triangular(0, np.inf, 1)
