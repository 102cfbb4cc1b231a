"""One point of a Mamdani system (a controller's sample) against §2.3 written out in numpy.

``MamdaniSystem.evaluate`` of one float row takes a fused kernel
(:mod:`nimc_toolbox.fuzzy._mamdani_scalar`; for mini + centroid the grid sums of
:mod:`nimc_toolbox.fuzzy._clipped_sums`, by inclusion-exclusion) where it applies, and
the array paths elsewhere. Every option is compared here, at one point, with a
reference that shares no code with the package: the memberships from the terms'
corners, the premise t-norm (eq 2.9, 2.10, bounded), the rule weight, each rule's
implication on the grid (eq 2.4-2.8), the aggregation (eq 2.14) and the defuzzifier
(eq 2.19-2.21, trapezoidal rule), for the PID-FLC's 7 x 7 table and for a system of
trapezoids with vertical sides, rule weights and a don't-care input.
"""

import numpy as np
import pytest

from nimc_toolbox.controllers._pidflc import macvicar_whelan
from nimc_toolbox.exceptions import NonFiniteError, NumericalError
from nimc_toolbox.fuzzy import LinguisticVariable, MamdaniSystem, Rule, Trapezoidal, Triangular
from nimc_toolbox.fuzzy._clipped_sums import MAX_SUBSETS, clipped_sums, clipped_sums_plan

A = LinguisticVariable(
    "a",
    (-2.0, 3.0),
    {
        "low": Trapezoidal(-2.0, -2.0, -1.0, 0.5),  # a vertical left side
        "mid": Triangular(-1.0, 0.3, 1.7),
        "high": Trapezoidal(0.5, 2.0, 3.0, 3.0),  # a vertical right side
    },
)
B = LinguisticVariable.uniform("b", (0.0, 10.0), 5)
Y = LinguisticVariable(
    "y",
    (-1.0, 1.0),
    {  # unequal, overlapping three at a time near 0 (subsets of three in the sums)
        "n": Trapezoidal(-1.0, -1.0, -0.6, 0.1),
        "z": Triangular(-0.5, 0.0, 0.4),
        "p": Triangular(-0.2, 0.5, 1.0),
        "pp": Trapezoidal(0.3, 0.9, 1.0, 1.0),
    },
)
RULES = [
    Rule({"a": "low", "b": B.labels[0]}, "n", weight=0.7),
    Rule({"a": "mid", "b": B.labels[2]}, "z"),
    Rule({"a": "high"}, "pp", weight=0.35),  # b is a don't-care input
    Rule({"b": B.labels[4]}, "p"),
    Rule({"a": "mid", "b": B.labels[1]}, "p", weight=0.9),
    Rule({"a": "low", "b": B.labels[3]}, "z"),
    Rule({"a": "mid", "b": B.labels[3]}, "n"),
]
TABLE = [  # every rule two clauses: the pair lookup
    Rule({"a": ta, "b": tb}, Y.labels[(i + j) % 4], weight=1.0 - 0.05 * j)
    for i, ta in enumerate(A.labels)
    for j, tb in enumerate(B.labels)
]
RNG = np.random.default_rng(11)
POINTS = np.column_stack([RNG.uniform(-3.0, 4.0, 60), RNG.uniform(-1.0, 11.0, 60)])
POINTS[:3] = [[-1.0, 2.5], [0.5, 5.0], [2.0, 10.0]]  # on corners of the terms

IMPLICATIONS = {
    "mini": lambda a, g: np.minimum(a, g),
    "product": lambda a, g: a * g,
    "max_min": lambda a, g: np.maximum(np.minimum(a, g), 1 - a),
    "boolean": lambda a, g: np.maximum(1 - a, g),
    "arithmetic": lambda a, g: np.minimum(1.0, 1 - a + g),
}
AGGREGATIONS = {
    "max": lambda B: B.max(axis=0),
    "min": lambda B: B.min(axis=0),
    "algebraic_sum": lambda B: 1 - np.prod(1 - B, axis=0),
    "bounded_sum": lambda B: _fold(B, lambda s, b: np.minimum(1.0, s + b)),
    "product": lambda B: np.prod(B, axis=0),
    "bounded_product": lambda B: _fold(B, lambda s, b: np.maximum(0.0, s + b - 1)),
}


def _fold(B, op):
    acc = B[0]
    for b in B[1:]:
        acc = op(acc, b)
    return acc


def mu(term, x):
    """A triangle's or trapezoid's membership from its corners (vertical sides allowed)."""
    if isinstance(term, Triangular):
        a, b, c, d = term.a, term.b, term.b, term.c
    else:
        a, b, c, d = term.a, term.b, term.c, term.d
    x = np.asarray(x, dtype=float)
    rise = np.where(x >= b, 1.0, 0.0) if b <= a else (x - a) / (b - a)
    fall = np.where(x <= c, 1.0, 0.0) if d <= c else (d - x) / (d - c)
    return np.clip(np.minimum(rise, fall), 0.0, 1.0)


def reference(inputs, output, rules, x, implication, and_method, aggregation, defuzzifier, n=201):
    """§2.3 at one point: singleton fuzzifier, rule by rule on the grid, then defuzzified.

    None where the output set is empty (no rule fires).
    """
    xs = {
        v.name: min(max(xi, v.universe[0]), v.universe[1]) for v, xi in zip(inputs, x, strict=True)
    }
    by_name = {v.name: v for v in inputs}
    y = np.linspace(*output.universe, n)
    imp = IMPLICATIONS[implication]
    fired, sets, peaks = [], [], []
    for rule in rules:
        degs = [float(mu(by_name[v].terms[t], xs[v])) for v, t in rule.premise.items()]
        a = 1.0
        for d in degs:
            a = {"min": min(a, d), "product": a * d, "bounded": max(0.0, a + d - 1)}[and_method]
        a *= rule.weight
        fired.append(a)
        sets.append(imp(a, mu(output.terms[rule.consequent], y)))
        peaks.append(output.terms[rule.consequent].peak)
    if defuzzifier == "centre_average":
        w = np.array([imp(a, 1.0) for a in fired])
        return float(w @ peaks / w.sum()) if w.sum() > 0 else None
    agg = AGGREGATIONS[aggregation](np.array(sets))
    if not agg.max() > 0:
        return None
    if defuzzifier == "maximum":
        top = agg.max()
        return float(y[np.flatnonzero(agg >= top - 1e-12 * top)[-1]])
    return float(np.trapezoid(agg * y, y) / np.trapezoid(agg, y))


CASES = [
    ("mini", "min", "max", "centroid"),  # the PID-FLC's default: the clipped sums
    ("mini", "product", "max", "centroid"),
    ("product", "min", "max", "centroid"),  # fused kernel, arrays of the fired terms
    ("mini", "min", "max", "maximum"),
    ("product", "product", "max", "maximum"),
    ("mini", "min", "algebraic_sum", "centroid"),  # array paths from here on
    ("product", "min", "bounded_sum", "centroid"),
    ("mini", "bounded", "max", "centroid"),
    ("product", "min", "max", "centre_average"),
    ("max_min", "min", "min", "centroid"),
    ("boolean", "product", "min", "maximum"),
    ("arithmetic", "min", "product", "centroid"),
    ("max_min", "min", "bounded_product", "centroid"),
]


@pytest.mark.parametrize(("implication", "and_method", "aggregation", "defuzzifier"), CASES)
@pytest.mark.parametrize("rules", ["listed", "table"])
def test_one_point_matches_the_reference(implication, and_method, aggregation, defuzzifier, rules):
    rules = RULES if rules == "listed" else TABLE
    kw = dict(implication=implication, and_method=and_method, aggregation=aggregation)
    fls = MamdaniSystem([A, B], Y, rules, defuzzifier=defuzzifier, default=0.123, **kw)
    fast = (implication, aggregation) in {("mini", "max"), ("product", "max")}
    fast = fast and and_method != "bounded" and defuzzifier != "centre_average"
    assert (fls._scalar is not None) == fast
    sums = implication == "mini" and defuzzifier == "centroid" and fast
    assert (fast and fls._scalar.sums is not None) == sums
    hits = 0
    for x in POINTS:
        got = fls.evaluate(x[None, :].copy())[0]
        want = reference([A, B], Y, rules, x, implication, and_method, aggregation, defuzzifier)
        if want is None:
            assert got == 0.123  # the default where no rule fires
            continue
        hits += 1
        assert got == pytest.approx(want, abs=1e-12), x
    assert hits > 40


@pytest.mark.parametrize(
    ("implication", "defuzzifier"),
    [("mini", "centroid"), ("product", "centroid"), ("mini", "maximum"), ("max_min", "centroid")],
)
def test_the_pid_flc_table_at_one_point(implication, defuzzifier):
    fls = macvicar_whelan(implication=implication, defuzzifier=defuzzifier)
    X = np.random.default_rng(5).uniform(-1.3, 1.3, (60, 2))
    X[:4] = [[0.0, 0.0], [1 / 3, -1 / 3], [1.0, 1.0], [-1.0, 0.5]]  # peaks and corners
    for x in X:
        agg = "min" if implication == "max_min" else "max"
        want = reference(fls.inputs, fls.output, fls.rules, x, implication, "min", agg, defuzzifier)
        assert fls.evaluate(x[None, :].copy())[0] == pytest.approx(want, abs=1e-12), x


def test_no_rule_firing_and_bad_points_at_one_point():
    rules = [Rule({"a": "mid"}, "z")]
    x = np.array([[-1.5, 3.0]])  # a = -1.5 lies outside "mid"
    for defuzzifier in ("centroid", "maximum"):
        fls = MamdaniSystem([A, B], Y, rules, defuzzifier=defuzzifier)
        assert fls._scalar is not None
        with pytest.raises(NumericalError, match="no rule fires"):
            fls.evaluate(x)
        filled = MamdaniSystem([A, B], Y, rules, defuzzifier=defuzzifier, default=-0.5)
        assert filled.evaluate(x)[0] == -0.5
    every = MamdaniSystem([A, B], Y, RULES)  # inf clipped would fire "high": no clipping
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(NonFiniteError, match="X must be finite"):
            every.evaluate(np.array([[bad, 3.0]]))
    narrow = LinguisticVariable(  # "gap" lies between the points of a 5-point grid
        "y",
        (-1.0, 1.0),
        {
            "n": Triangular(-1.0, -1.0, 0.5),
            "gap": Triangular(0.1, 0.2, 0.3),
            "p": Triangular(-0.5, 1.0, 1.0),
        },
    )
    fires = MamdaniSystem([A, B], narrow, [Rule({"a": "mid"}, "gap")], resolution=5)
    assert fires._scalar is not None
    with pytest.raises(NumericalError, match="no rule fires"):  # a rule fires, B is empty
        fires.evaluate(np.array([[0.3, 3.0]]))
    before = x.copy()
    MamdaniSystem([A, B], Y, RULES, default=0.0).evaluate(x)
    np.testing.assert_array_equal(x, before)  # the caller's row is left alone


def test_terms_out_of_order_are_all_evaluated():
    wide = LinguisticVariable(  # "in" ends before "left" does: no bisection
        "w",
        (-1.0, 1.0),
        {"left": Trapezoidal(-1.0, -1.0, -0.5, 1.2), "in": Triangular(-0.9, 0.0, 0.2)},
    )
    fls = MamdaniSystem(
        [wide, B], Y, [Rule({"w": t, "b": tb}, "z") for t in wide.labels for tb in B.labels[:2]]
    )
    assert fls._scalar.inputs[0][3] is None and fls._scalar.inputs[1][3] is not None
    for x in ([0.1, 1.0], [-0.8, 2.0], [0.5, 0.5]):
        want = reference(fls.inputs, Y, fls.rules, x, "mini", "min", "max", "centroid")
        assert fls.evaluate(np.array([x]))[0] == pytest.approx(want, abs=1e-12)


def test_vertical_sides_inside_the_universe():
    steps = LinguisticVariable(  # corners at 0 and 0.5 where another term is positive too
        "s",
        (-2.0, 2.0),
        {
            "l": Trapezoidal(-2.0, -2.0, 0.5, 0.5),
            "m": Triangular(-1.0, 0.0, 1.5),
            "r": Trapezoidal(0.0, 0.0, 2.0, 2.0),
        },
    )
    table = [
        Rule({"s": t, "b": tb}, Y.labels[(i + j) % 4])
        for i, t in enumerate(steps.labels)
        for j, tb in enumerate(B.labels)
    ]
    fls = MamdaniSystem([steps, B], Y, table)
    assert fls._scalar.pairs is not None and fls._scalar.inputs[0][3] is not None
    for x in ([0.0, 3.0], [0.5, 3.0], [-2.0, 1.0], [2.0, 7.5], [0.0, 10.0], [0.25, 0.0]):
        want = reference(fls.inputs, Y, table, x, "mini", "min", "max", "centroid")
        assert fls.evaluate(np.array([x]))[0] == pytest.approx(want, abs=1e-12), x


def test_two_clause_rules_over_three_inputs():
    c = LinguisticVariable.uniform("c", (-1.0, 1.0), 3)
    rules = (
        [  # every rule two clauses, on varying pairs of inputs
            Rule({"a": ta, "b": tb}, Y.labels[(i + j) % 4])
            for i, ta in enumerate(A.labels)
            for j, tb in enumerate(B.labels)
        ]
        + [
            Rule({"a": ta, "c": tc}, Y.labels[(i * k) % 4], weight=0.8)
            for i, ta in enumerate(A.labels)
            for k, tc in enumerate(c.labels)
        ]
        + [
            Rule({"b": tb, "c": tc}, Y.labels[j % 4])
            for j, tb in enumerate(B.labels)
            for tc in c.labels
        ]
    )
    fls = MamdaniSystem([A, B, c], Y, rules)
    assert fls._scalar.pairs is not None
    X = np.column_stack([POINTS[:25], RNG.uniform(-1.2, 1.2, 25)])
    for x in X:
        want = reference(fls.inputs, Y, rules, x, "mini", "min", "max", "centroid")
        assert fls.evaluate(x[None, :].copy())[0] == pytest.approx(want, abs=1e-12), x


def test_clipped_sums_are_the_grid_sums_of_the_max():
    rng = np.random.default_rng(2)
    G = np.clip(rng.uniform(-0.6, 1.0, (5, 40)), 0.0, 1.0)  # rows overlapping in any subset
    G[4] = 0.0  # a row of zeros: no entry
    w, wy = rng.uniform(0.1, 1.0, 40), rng.uniform(-1.0, 1.0, 40)
    plan = clipped_sums_plan(G, w, wy)
    assert 4 not in plan.singles and plan.size == 15  # every subset of the first four
    for _ in range(200):
        fired = {g: float(rng.uniform(0.01, 1.0)) for g in range(5) if rng.random() < 0.7}
        if not fired:
            continue
        d = np.zeros(5)
        d[list(fired)] = list(fired.values())
        Bmax = np.minimum(d[:, None], G).max(axis=0)
        num, den = clipped_sums(plan, fired)
        assert den == pytest.approx(Bmax @ w, rel=1e-13, abs=1e-14)
        assert num == pytest.approx(Bmax @ wy, rel=1e-12, abs=1e-13)


def test_too_many_overlapping_subsets_give_no_plan(monkeypatch):
    from nimc_toolbox.fuzzy import _clipped_sums

    monkeypatch.setattr(_clipped_sums, "MAX_SUBSETS", 7)
    ones = np.ones(3)
    assert clipped_sums_plan(np.ones((4, 3)), ones, ones) is None  # 15 subsets overlap
    assert clipped_sums_plan(np.ones((3, 3)), ones, ones).size == 7
    assert MAX_SUBSETS == 4096
