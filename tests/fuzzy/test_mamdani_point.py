"""One point of a Mamdani system (a controller's sample) is the vectorised path, bit for bit.

The one-point path computes the premise degrees in Python floats
(:mod:`nimc_toolbox.fuzzy._mamdani_point`); a batch of several points takes the
vectorised numpy path. The degrees must be the same floats, and so must the output at
one point with and without the fast path (a batch's centroid products may round
differently from a single row's: BLAS picks its kernel by shape), for every term shape the
fast path takes (triangles, trapezoids with vertical sides, shoulders), both t-norms,
rule weights, don't-care inputs and points outside the universes.
"""

import copy

import numpy as np
import pytest

from nimc_toolbox.fuzzy import LinguisticVariable, MamdaniSystem, Rule, Trapezoidal, Triangular
from nimc_toolbox.fuzzy._mamdani_point import point_plan

A = LinguisticVariable(
    "a",
    (-2.0, 3.0),
    {
        "low": Trapezoidal(-2.0, -2.0, -1.0, 0.5),  # a vertical left side (a step)
        "mid": Triangular(-1.0, 0.3, 1.7),
        "high": Trapezoidal(0.5, 2.0, 3.0, 3.0),  # a vertical right side
    },
)
B = LinguisticVariable.uniform("b", (0.0, 10.0), 5)
Y = LinguisticVariable.uniform("y", (-1.0, 1.0), 5)
RULES = [
    Rule({"a": "low", "b": B.labels[0]}, Y.labels[0], weight=0.7),
    Rule({"a": "mid", "b": B.labels[2]}, Y.labels[2]),
    Rule({"a": "high"}, Y.labels[4], weight=0.35),  # b is a don't-care input
    Rule({"b": B.labels[4]}, Y.labels[3]),
    Rule({"a": "mid", "b": B.labels[1]}, Y.labels[1], weight=0.9),
    Rule({"a": "low", "b": B.labels[3]}, Y.labels[2]),
]
POINTS = np.column_stack(
    [
        np.random.default_rng(3).uniform(-3.0, 4.0, 300),  # past both ends of a's universe
        np.random.default_rng(4).uniform(-1.0, 11.0, 300),
    ]
)
POINTS[:3] = [[-1.0, 2.5], [0.5, 5.0], [2.0, 10.0]]  # on the corners of the terms


def assert_same_point(fls, got, want):
    """Bit for bit, but to round-off on the mini + centroid kernel (``_clipped_sums``)."""
    if fls._scalar is not None and fls._scalar.sums is not None:
        assert abs(got - want) <= 1e-13 * (fls.output.universe[1] - fls.output.universe[0])
    else:
        assert got == want


@pytest.mark.parametrize("and_method", ["min", "product"])
@pytest.mark.parametrize(
    ("implication", "defuzzifier"),
    [
        ("mini", "centroid"),
        ("product", "centre_average"),
        ("max_min", "centroid"),
        ("mini", "maximum"),
    ],
)
def test_one_point_equals_the_batch_row_bit_for_bit(and_method, implication, defuzzifier):
    fls = MamdaniSystem(
        [A, B],
        Y,
        RULES,
        and_method=and_method,
        implication=implication,
        defuzzifier=defuzzifier,
        default=0.0,
    )
    assert fls._point is not None  # the fast path is the one under test
    slow = copy.deepcopy(fls)
    slow._point = slow._scalar = None  # the vectorised path, at the same single point
    batch_firing = fls.firing(POINTS)
    for i, x in enumerate(POINTS):
        one = x[None, :].copy()
        np.testing.assert_array_equal(fls.firing(one)[0], batch_firing[i])
        assert_same_point(fls, fls.evaluate(one)[0], slow.evaluate(one)[0])
        assert fls.evaluate(x.tolist())[0] == slow.evaluate(one)[0]  # a list: checked path
    assert np.ptp(batch_firing, axis=0).min() > 0  # every rule fired somewhere


def test_gaussian_terms_and_bounded_tnorm_keep_the_vectorised_path():
    g = LinguisticVariable.uniform("g", (-1.0, 1.0), 3, shape="gaussian")
    fls = MamdaniSystem([g], Y, [Rule({"g": g.labels[0]}, Y.labels[0])])
    assert fls._point is None
    tri = MamdaniSystem([A, B], Y, RULES, and_method="bounded")
    assert tri._point is None
    assert point_plan([A, B], tri._term_idx, tri._weights, tri.and_method) is None
    x = np.array([[0.2, 4.0]])
    np.testing.assert_array_equal(tri.firing(x), tri.firing(np.vstack([x, x]))[:1])


@pytest.mark.parametrize("and_method", ["min", "product"])
def test_a_two_clause_table_takes_the_pair_path_bit_for_bit(and_method):
    table = [
        Rule({"a": ta, "b": tb}, Y.labels[(i + j) % 5], weight=1.0 - 0.05 * j)
        for i, ta in enumerate(A.labels)
        for j, tb in enumerate(B.labels)
    ]
    fls = MamdaniSystem([A, B], Y, table, and_method=and_method, default=0.0)
    assert fls._point.pairs is not None
    slow = copy.deepcopy(fls)
    slow._point = slow._scalar = None
    batch_firing = fls.firing(POINTS)
    for i, x in enumerate(POINTS):
        one = x[None, :].copy()
        np.testing.assert_array_equal(fls.firing(one)[0], batch_firing[i])
        assert_same_point(fls, fls.evaluate(one)[0], slow.evaluate(one)[0])
