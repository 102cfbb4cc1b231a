import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.fuzzy import (
    Implication,
    TConorm,
    TNorm,
    complement,
    default_aggregation,
    fuzzy_and,
    fuzzy_or,
    implication,
    t_conorm,
    t_norm,
)

unit = st.floats(0.0, 1.0)


@given(a=unit, b=unit, c=unit)
def test_t_norm_and_t_conorm_axioms(a, b, c):
    for kind in TNorm:
        assert t_norm(a, 1.0, kind) == pytest.approx(a)  # boundary
        assert t_norm(a, b, kind) == pytest.approx(t_norm(b, a, kind))  # commutative
        assert t_norm(t_norm(a, b, kind), c, kind) == pytest.approx(
            t_norm(a, t_norm(b, c, kind), kind)
        )
        assert t_norm(a, b, kind) <= min(a, b) + 1e-12  # every t-norm is below min
    for kind in TConorm:
        assert t_conorm(a, 0.0, kind) == pytest.approx(a)
        assert t_conorm(a, b, kind) == pytest.approx(t_conorm(b, a, kind))
        assert t_conorm(a, b, kind) >= max(a, b) - 1e-12  # every t-conorm is above max
        # De Morgan duality with the standard complement
    for tn, tc in zip(TNorm, TConorm, strict=True):
        assert t_conorm(a, b, tc) == pytest.approx(complement(t_norm(1 - a, 1 - b, tn)))


def test_the_operators_of_eq_2_13_and_2_15():
    a, b = 0.7, 0.6
    assert t_norm(a, b, "min") == 0.6
    assert t_norm(a, b, "product") == pytest.approx(0.42)
    assert t_norm(a, b, "bounded") == pytest.approx(0.3)
    assert t_conorm(a, b, "max") == 0.7
    assert t_conorm(a, b, "algebraic_sum") == pytest.approx(0.88)
    assert t_conorm(a, b, "bounded") == 1.0
    m = np.array([[0.9, 0.8, 0.7]])
    assert fuzzy_and(m, 1, "bounded")[0] == pytest.approx(0.4)
    assert fuzzy_or(m, 1, "algebraic_sum")[0] == pytest.approx(1 - 0.1 * 0.2 * 0.3)


def test_the_five_implications_of_eq_2_4_to_2_8():
    a, b = 0.8, 0.3
    want = {
        "mini": 0.3,
        "product": 0.24,
        "max_min": max(min(a, b), 1 - a),
        "boolean": max(b, 1 - a),
        "arithmetic": min(1.0, 1 - a + b),
    }
    for kind, value in want.items():
        assert implication(a, b, kind) == pytest.approx(value)
    # the implicative ones reduce to classical implication on {0, 1}
    for kind in ("max_min", "boolean", "arithmetic"):
        table = [float(implication(p, q, kind)) for p in (0.0, 1.0) for q in (0.0, 1.0)]
        assert table == [1.0, 1.0, 0.0, 1.0]


def test_default_aggregation_goes_with_the_implication():
    assert default_aggregation("mini") is TConorm.MAX
    assert default_aggregation("product") is TConorm.MAX
    for kind in ("max_min", "boolean", "arithmetic"):
        assert default_aggregation(kind) is TNorm.MIN
    assert Implication("boolean").conjunctive is False


def test_unknown_operator_names_raise():
    with pytest.raises(ValueError, match="kind must be one of"):  # still a ValueError
        t_norm(0.1, 0.2, "hamacher")


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: t_norm(0.1, 0.2, "hamacher"), r"kind must be one of \['min', 'product'"),
        (lambda: t_conorm(0.1, 0.2, "einstein"), r"kind must be one of \['max'"),
        (lambda: fuzzy_and(np.ones((2, 2)), 1, True), "kind must be one of"),
        (lambda: fuzzy_or(np.ones((2, 2)), 1, "sum"), "kind must be one of"),
        (lambda: implication(0.1, 0.2, "godel"), r"kind must be one of \['mini'"),
        (lambda: default_aggregation("godel"), "kind must be one of"),
    ],
)
def test_unknown_choices_are_typed_errors_listing_the_choices(call, match):
    with pytest.raises(InvalidParameterError, match=match):
        call()
