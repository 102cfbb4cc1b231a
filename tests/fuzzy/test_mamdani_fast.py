"""The fast Mamdani kernels give the general path's floats, bit for bit.

:mod:`nimc_toolbox.fuzzy._mamdani_fast` replaces the batch premise (gathered columns
instead of an array of ones reduced), the merged max aggregation (term supports in row
blocks instead of an ``(n, terms, grid)`` array) and, at one point, the whole
premise-to-set pass. Each is compared with the general path of the same system (every
fast plan switched off) for every implication, t-norm and defuzzifier, don't-care
inputs, rule weights, Gaussian terms, points outside the universes and more rows than
one block of the aggregation.
"""

import copy

import numpy as np
import pytest

from nimc_toolbox.exceptions import NumericalError
from nimc_toolbox.fuzzy import LinguisticVariable, MamdaniSystem, Rule, Trapezoidal, Triangular
from nimc_toolbox.fuzzy._mamdani_fast import merged_degrees, merged_max_set, supports

A = LinguisticVariable(
    "a",
    (-2.0, 3.0),
    {
        "low": Trapezoidal(-2.0, -2.0, -1.0, 0.5),
        "mid": Triangular(-1.0, 0.3, 1.7),
        "high": Trapezoidal(0.5, 2.0, 3.0, 3.0),
    },
)
B = LinguisticVariable.uniform("b", (0.0, 10.0), 5)
C = LinguisticVariable.uniform("c", (-1.0, 1.0), 3, shape="gaussian")
Y = LinguisticVariable.uniform("y", (-1.0, 1.0), 5)
RULES = [
    Rule({"a": "low", "b": B.labels[0]}, Y.labels[0], weight=0.7),
    Rule({"a": "mid", "b": B.labels[2]}, Y.labels[2]),
    Rule({"a": "high"}, Y.labels[4], weight=0.35),  # b is a don't-care input
    Rule({"b": B.labels[4]}, Y.labels[3]),
    Rule({"a": "mid", "b": B.labels[1]}, Y.labels[1], weight=0.9),
    Rule({"a": "low", "b": B.labels[3]}, Y.labels[2]),
]
RNG = np.random.default_rng(7)
POINTS = np.column_stack([RNG.uniform(-3.0, 4.0, 1200), RNG.uniform(-1.0, 11.0, 1200)])
POINTS[:3] = [[-1.0, 2.5], [0.5, 5.0], [2.0, 10.0]]  # on corners of the terms

FAST = ("_point", "_point_set", "_firing_plan", "_max_set", "_scalar")


def general(fls: MamdaniSystem) -> MamdaniSystem:
    """A copy of ``fls`` with every fast plan switched off (the general path)."""
    slow = copy.deepcopy(fls)
    for attr in FAST:
        setattr(slow, attr, None)
    return slow


def assert_same_everywhere(fls: MamdaniSystem, X: np.ndarray) -> None:
    slow = general(fls)
    np.testing.assert_array_equal(fls.firing(X), slow.firing(X))
    np.testing.assert_array_equal(fls.output_set(X), slow.output_set(X))
    np.testing.assert_array_equal(fls.evaluate(X), slow.evaluate(X))
    for x in X[:40]:
        one = x[None, :].copy()
        assert_same_point(fls, fls.evaluate(one)[0], slow.evaluate(one)[0])


def assert_same_point(fls: MamdaniSystem, got: float, want: float) -> None:
    """Bit for bit, but to round-off where the centroid's grid sums are prepared.

    The mini + centroid one-point kernel (:mod:`nimc_toolbox.fuzzy._clipped_sums`)
    sums in another order; everything else at one point is the same floats.
    """
    scalar = fls._scalar
    if scalar is not None and scalar.sums is not None:
        lo, hi = fls.output.universe
        assert abs(got - want) <= 1e-13 * (hi - lo)
    else:
        assert got == want


@pytest.mark.parametrize("and_method", ["min", "product", "bounded"])
@pytest.mark.parametrize(
    ("implication", "defuzzifier"),
    [
        ("mini", "centroid"),
        ("product", "centroid"),
        ("mini", "maximum"),
        ("product", "maximum"),
        ("product", "centre_average"),
        ("max_min", "centroid"),
        ("boolean", "centroid"),
    ],
)
def test_fast_paths_equal_the_general_path(and_method, implication, defuzzifier):
    fls = MamdaniSystem(
        [A, B],
        Y,
        RULES,
        and_method=and_method,
        implication=implication,
        defuzzifier=defuzzifier,
        default=0.25,
    )
    assert_same_everywhere(fls, POINTS)


def test_the_plans_are_taken_where_they_apply():
    mini = MamdaniSystem([A, B], Y, RULES, default=0.0)
    assert mini._firing_plan is not None and mini._max_set is not None
    assert mini._point_set is not None
    assert MamdaniSystem([A, B], Y, RULES, and_method="bounded")._firing_plan is None
    assert MamdaniSystem([A, B], Y, RULES, implication="max_min")._max_set is None
    assert MamdaniSystem([A, B], Y, RULES, aggregation="algebraic_sum")._max_set is None


@pytest.mark.parametrize("and_method", ["min", "product"])
def test_three_inputs_with_gaussians_and_a_full_table(and_method):
    table = [
        Rule({"a": ta, "b": tb, "c": tc}, Y.labels[(i + j + k) % 5], weight=1.0 - 0.1 * k)
        for i, ta in enumerate(A.labels)
        for j, tb in enumerate(B.labels)
        for k, tc in enumerate(C.labels)
    ]
    X = np.column_stack([POINTS, RNG.uniform(-1.5, 1.5, POINTS.shape[0])])
    fls = MamdaniSystem([A, B, C], Y, table, and_method=and_method, default=0.0)
    if and_method == "product":  # more than two factors: the general reduction
        assert fls._firing_plan is None
    assert_same_everywhere(fls, X)


@pytest.mark.parametrize("and_method", ["min", "product"])
def test_a_two_clause_table_at_one_point(and_method):
    table = [
        Rule({"a": ta, "b": tb}, Y.labels[(i + j) % 5], weight=1.0 - 0.05 * j)
        for i, ta in enumerate(A.labels)
        for j, tb in enumerate(B.labels)
    ]
    for imp in ("mini", "product"):
        fls = MamdaniSystem([A, B], Y, table, and_method=and_method, implication=imp, default=0.0)
        assert fls._point_set.pairs is not None
        assert_same_everywhere(fls, POINTS[:200])


def test_no_rule_firing_keeps_its_error_and_default():
    rules = [Rule({"a": "mid"}, Y.labels[1])]
    x = np.array([[-1.5, 3.0]])  # a = -1.5 lies outside "mid"
    with pytest.raises(NumericalError, match="no rule fires"):
        MamdaniSystem([A, B], Y, rules).evaluate(x)
    with pytest.raises(NumericalError, match="no rule fires"):
        MamdaniSystem([A, B], Y, rules).evaluate(np.vstack([x, [[0.3, 3.0]]]))
    fls = MamdaniSystem([A, B], Y, rules, default=-0.5)
    assert fls.evaluate(x)[0] == -0.5
    np.testing.assert_array_equal(fls.evaluate(np.vstack([x, x])), [-0.5, -0.5])


def test_merged_max_set_visits_only_the_supports_and_every_block():
    G = np.array([[0.0, 0.5, 1.0, 0.5, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.5, 1.0]])
    assert supports(G) == [(1, 4), (4, 6)]
    assert supports(np.zeros((1, 4))) == [(0, 0)]
    a = np.random.default_rng(0).uniform(0, 1, (1100, 2))  # three blocks of rows
    for product in (False, True):
        want = (a[:, :, None] * G if product else np.minimum(a[:, :, None], G)).max(axis=1)
        np.testing.assert_array_equal(merged_max_set(a, G, supports(G), product), want)


def test_merged_degrees_are_the_reduceat_of_the_general_path():
    table = [
        Rule({"a": ta, "b": tb}, Y.labels[(i + j) % 5], weight=1.0 - 0.05 * j)
        for i, ta in enumerate(A.labels)
        for j, tb in enumerate(B.labels)
    ]
    fls = MamdaniSystem([A, B], Y, table, default=0.0)
    a = fls.firing(POINTS)
    want = np.maximum.reduceat(a[:, fls._order], fls._starts, axis=1)
    np.testing.assert_array_equal(merged_degrees(a, fls._max_set.groups), want)
    assert min(g.size for g in fls._max_set.groups) == 3  # 15 rules onto 5 terms


def test_a_batch_runs_on_one_blas_thread(monkeypatch):
    from threadpoolctl import threadpool_info

    seen = []
    inner = MamdaniSystem._evaluate

    def spy(self, X):
        seen.append({lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"})
        return inner(self, X)

    monkeypatch.setattr(MamdaniSystem, "_evaluate", spy)
    fls = MamdaniSystem([A, B], Y, RULES, default=0.0)
    fls.evaluate(POINTS)
    assert seen and seen[-1] <= {1}
