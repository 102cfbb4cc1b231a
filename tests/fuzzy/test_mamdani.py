import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError, NumericalError
from nimc_toolbox.fuzzy import (
    Defuzzifier,
    Implication,
    LinguisticVariable,
    MamdaniSystem,
    Rule,
    Trapezoidal,
    Triangular,
)

E = LinguisticVariable.uniform("e", (-1, 1), 7)
DE = LinguisticVariable.uniform("de", (-1, 1), 7)
U = LinguisticVariable.uniform("u", (-1, 1), 7)
LAB = E.labels
DIAGONAL = [
    f"IF e is {LAB[i]} and de is {LAB[j]} THEN u is {LAB[min(6, max(0, i + j - 3))]}"
    for i in range(7)
    for j in range(7)
]


def brute_force(x, implication, defuzzifier, and_method="min", aggregation=None, resolution=201):
    """Eq 2.12-2.14 and 2.19-2.21 written out point by point, independent of the package."""
    lo, hi = U.universe
    ys = [lo + (hi - lo) * k / (resolution - 1) for k in range(resolution)]

    def imp(a, b):
        return {
            "mini": min(a, b),
            "product": a * b,
            "max_min": max(min(a, b), 1 - a),
            "boolean": max(b, 1 - a),
            "arithmetic": min(1.0, 1 - a + b),
        }[implication]

    conj = implication in ("mini", "product")
    agg = aggregation or ("max" if conj else "min")
    rules = [Rule.parse(r) for r in DIAGONAL]
    xs = [min(max(v, -1.0), 1.0) for v in x]
    fired, peaks = [], []
    for rule in rules:
        mus = [float(E.terms[rule.premise["e"]](xs[0])), float(DE.terms[rule.premise["de"]](xs[1]))]
        a = min(mus) if and_method == "min" else mus[0] * mus[1]
        fired.append((a, U.terms[rule.consequent]))
        peaks.append(U.terms[rule.consequent].peak)
    if defuzzifier == "centre_average":
        w = [imp(a, 1.0) for a, _ in fired]
        return sum(p * wi for p, wi in zip(peaks, w, strict=True)) / sum(w)
    B = []
    for y in ys:
        vals = [imp(a, float(mf(y))) for a, mf in fired]
        if agg == "max":
            B.append(max(vals))
        elif agg == "min":
            B.append(min(vals))
        elif agg == "algebraic_sum":
            acc = 0.0
            for v in vals:
                acc = acc + v - acc * v
            B.append(acc)
    if defuzzifier == "maximum":
        top = max(B)
        return max(y for y, b in zip(ys, B, strict=True) if b >= top - 1e-12)
    h = ys[1] - ys[0]
    num = sum(h * (B[k] * ys[k] + B[k + 1] * ys[k + 1]) / 2 for k in range(resolution - 1))
    den = sum(h * (B[k] + B[k + 1]) / 2 for k in range(resolution - 1))
    return num / den


POINTS = [(0.3, -0.1), (-0.77, 0.52), (0.95, 0.95), (-1.3, 0.05), (0.0, 0.0)]


@pytest.mark.parametrize("defuzzifier", [d.value for d in Defuzzifier])
@pytest.mark.parametrize("imp", [i.value for i in Implication])
def test_7x7_system_matches_a_brute_force_evaluation(imp, defuzzifier):
    fls = MamdaniSystem([E, DE], U, DIAGONAL, implication=imp, defuzzifier=defuzzifier)
    got = fls.evaluate(np.array(POINTS))
    want = [brute_force(x, imp, defuzzifier) for x in POINTS]
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize(
    ("and_method", "aggregation"), [("product", "algebraic_sum"), ("min", "max")]
)
def test_other_premise_and_aggregation_choices_match_brute_force(and_method, aggregation):
    fls = MamdaniSystem(
        [E, DE], U, DIAGONAL, implication="product", and_method=and_method, aggregation=aggregation
    )
    got = fls.evaluate(np.array(POINTS))
    want = [brute_force(x, "product", "centroid", and_method, aggregation) for x in POINTS]
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-15)


def test_linear_rule_table_gives_an_exactly_linear_surface():
    """Product inference, centre-average, complementary triangles: u = (e + de) / 2."""
    rules = [
        f"IF e is {LAB[i]} and de is {LAB[j]} THEN u is T{i + j + 1}"
        for i in range(7)
        for j in range(7)
    ]
    out = LinguisticVariable.uniform("u", (-1, 1), 13, labels=[f"T{k + 1}" for k in range(13)])
    fls = MamdaniSystem(
        [E, DE],
        out,
        rules,
        implication="product",
        and_method="product",
        aggregation="algebraic_sum",
        defuzzifier="centre_average",
    )
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, size=(500, 2))
    np.testing.assert_allclose(fls.evaluate(X), X.sum(axis=1) / 2, atol=1e-12)


def test_rules_read_and_print_as_text():
    rule = Rule.parse("if e is NB and de is ZE then u is NM", weight=0.5)
    assert rule.premise == {"e": "NB", "de": "ZE"} and rule.consequent == "NM"
    assert rule.text("u") == "IF e is NB and de is ZE THEN u is NM (weight 0.5)"
    fls = MamdaniSystem([E, DE], U, DIAGONAL)
    assert fls.rules_text()[0] == "IF e is NB and de is NB THEN u is NB"
    assert "49 rules" in repr(fls)


def test_rule_weights_and_dont_care_clauses():
    fls = MamdaniSystem(
        [E, DE],
        U,
        ["IF e is PB THEN u is PB", Rule({"de": "NB"}, "NB", 0.5)],
        defuzzifier="centre_average",
    )
    a = fls.firing(np.array([[1.0, -1.0]]))
    np.testing.assert_allclose(a, [[1.0, 0.5]])
    assert fls.evaluate(np.array([[1.0, -1.0]]))[0] == pytest.approx((1.0 - 0.5) / 1.5)


def test_no_firing_rule_raises_or_uses_the_default():
    fls = MamdaniSystem([E, DE], U, ["IF e is PB and de is PB THEN u is PB"])
    with pytest.raises(NumericalError, match="no rule fires"):
        fls.evaluate(np.array([[0.0, 0.0]]))
    fls = MamdaniSystem([E, DE], U, ["IF e is PB and de is PB THEN u is PB"], default=0.0)
    assert fls.evaluate(np.array([[0.0, 0.0]]))[0] == 0.0


def test_bad_definitions_raise_clear_errors():
    with pytest.raises(InvalidParameterError, match="no term 'XX'"):
        MamdaniSystem([E, DE], U, ["IF e is XX THEN u is ZE"])
    with pytest.raises(InvalidParameterError, match="unknown input 'speed'"):
        MamdaniSystem([E, DE], U, ["IF speed is ZE THEN u is ZE"])
    with pytest.raises(InvalidParameterError, match="output u has no term 'HUGE'"):
        MamdaniSystem([E, DE], U, ["IF e is ZE THEN u is HUGE"])
    with pytest.raises(InvalidParameterError, match="rule base is empty"):
        MamdaniSystem([E, DE], U, [])
    with pytest.raises(InvalidParameterError, match="does not cover term 'far'"):
        LinguisticVariable("x", (-1, 1), {"near": Triangular(-1, 0, 1), "far": Triangular(1, 2, 3)})
    with pytest.raises(InvalidParameterError, match="gap in the universe"):
        LinguisticVariable(
            "x", (-1, 1), {"a": Triangular(-1, -0.8, -0.5), "b": Triangular(0.5, 0.8, 1)}
        )
    with pytest.raises(InvalidParameterError, match="cannot read rule"):
        Rule.parse("e is NB so u is PB")
    with pytest.raises(InvalidParameterError, match="implication must be one of"):
        MamdaniSystem([E], U, ["IF e is ZE THEN u is ZE"], implication="goedel")


def test_memberships_fast_path_equals_the_term_classes():
    var = LinguisticVariable(
        "x",
        (-2, 2),
        {"L": Trapezoidal(-2, -2, -1, 0), "M": Triangular(-1, 0, 1), "R": Trapezoidal(0, 1, 2, 2)},
    )
    x = np.linspace(-3, 3, 121)
    want = np.stack([mf(np.clip(x, -2, 2)) for mf in var.terms.values()], axis=-1)
    np.testing.assert_allclose(var.memberships(x), want, atol=1e-15)
    assert all(np.isclose(var.memberships(x).sum(axis=1), 1.0))


def test_plots_draw_firing_and_surface():
    fls = MamdaniSystem([E, DE], U, DIAGONAL)
    fig = fls.plot_firing([0.3, -0.1])
    assert len(fig.axes) == 3
    assert "centroid" in fig.axes[-1].get_legend().get_texts()[-1].get_text()
    ax = fls.plot_surface(n=11)
    assert ax.get_zlabel() == "u"
    assert fls.grid[0] == -1.0 and fls.grid[-1] == 1.0


def test_plot_firing_draws_into_given_axes():
    import matplotlib.pyplot as plt

    fls = MamdaniSystem([E, DE], U, DIAGONAL)
    fig, axes = plt.subplots(1, 3)
    assert fls.plot_firing([0.3, -0.1], ax=axes) is fig
    assert axes[0].get_xlabel() == "e" and axes[2].get_xlabel() == "u"
    with pytest.raises(InvalidParameterError, match="ax must hold 3 Axes"):
        fls.plot_firing([0.3, -0.1], ax=axes[:2])
    plt.close(fig)


def test_a_variable_twice_in_one_premise_is_refused_naming_rule_and_variable():
    text = "IF e is NB and de is ZE and e is PB THEN u is ZE"
    with pytest.raises(InvalidParameterError, match=r"rule 'IF e is NB .*' names e twice"):
        Rule.parse(text)
    with pytest.raises(InvalidParameterError, match="names e twice"):
        MamdaniSystem([E, DE], U, [text])
    with pytest.raises(InvalidParameterError, match="names e twice"):
        Rule.parse("IF e is NB and e is NB THEN u is ZE")  # even with the same term


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Rule({"e": "NB"}, "ZE", weight=True), r"weight must be a real number"),
        (lambda: Rule({"e": "NB"}, "ZE", weight="0.5"), r"weight must be a real number"),
        (lambda: Rule({"e": 3}, "ZE"), "premise must map variable names to term names"),
        (lambda: Rule({"e": "NB"}, 2), "consequent must be a non-empty str"),
        (lambda: Rule.parse(42), "rule text must be a str"),
        (lambda: LinguisticVariable.uniform("e", (-1, 1), 3, shape="bell"), "shape must be one of"),
        (lambda: LinguisticVariable.uniform("e", (False, 1), 3), r"universe\[0\] must be a real"),
        (lambda: LinguisticVariable("e", (0.0, "1"), {"a": Triangular(0, 0, 1)}), "universe"),
        (lambda: LinguisticVariable(3, (0.0, 1.0), {"a": Triangular(0, 0, 1)}), "name must be"),
        (lambda: MamdaniSystem([E], U, ["IF e is ZE THEN u is ZE"], default=True), "default"),
        (lambda: MamdaniSystem([E], U, ["IF e is ZE THEN u is ZE"], resolution=True), "resolution"),
        (lambda: MamdaniSystem([E], U, ["IF e is ZE THEN u is ZE"], aggregation="sum"), "one of"),
        (lambda: MamdaniSystem([E], U, ["IF e is ZE THEN u is ZE"], and_method=1), "and_method"),
    ],
)
def test_wrong_types_and_choices_are_refused(make, match):
    with pytest.raises(InvalidParameterError, match=match):
        make()


def test_aggregation_names_and_members_both_work():
    from nimc_toolbox.fuzzy import TConorm, TNorm

    base = ["IF e is NB THEN u is PB", "IF e is ZE THEN u is ZE", "IF e is PB THEN u is NB"]
    by_name = MamdaniSystem([E], U, base, aggregation="algebraic_sum")
    by_member = MamdaniSystem([E], U, base, aggregation=TConorm.ALGEBRAIC_SUM)
    assert by_name.aggregation is by_member.aggregation is TConorm.ALGEBRAIC_SUM
    assert MamdaniSystem([E], U, base, aggregation="bounded_product").aggregation is TNorm.BOUNDED


def test_bool_inputs_are_refused():
    fls = MamdaniSystem([E], U, ["IF e is ZE THEN u is ZE"], default=0.0)
    with pytest.raises(InvalidParameterError, match="X must hold real numbers"):
        fls.evaluate(np.array([[True]]))
