"""MamdaniSystem.casadi_function against MamdaniSystem.evaluate, point by point."""

import itertools

import numpy as np
import pytest

from nimc_toolbox.controllers import macvicar_whelan
from nimc_toolbox.exceptions import NotCompilableError
from nimc_toolbox.fuzzy import (
    Gaussian,
    GeneralizedBell,
    LinguisticVariable,
    MamdaniSystem,
    Rule,
    Sigmoid,
    Trapezoidal,
)

RNG = np.random.default_rng(7)
X = RNG.uniform(-1.3, 1.3, (200, 2))  # beyond the universes too: inputs are clipped
X[:4] = [[0.0, 0.0], [1 / 3, -1 / 3], [-1.0, 1.0], [1.3, -1.3]]  # peaks, ends, outside


def symbolic(system, X):
    X = np.atleast_2d(np.asarray(X, dtype=float))
    y, fault = system.casadi_function().map(X.shape[0])(X.T)
    return np.asarray(y).ravel(), np.asarray(fault).ravel()


IMPLICATIONS = ["mini", "product", "max_min", "boolean", "arithmetic"]
AGGREGATIONS = [None, "max", "algebraic_sum", "bounded_sum", "min", "product", "bounded_product"]


def small_table(**kwargs):
    """A 3 x 3 diagonal rule table (the cross product below builds 105 systems of it)."""
    e = LinguisticVariable.uniform("e", (-1.0, 1.0), 3)
    de = LinguisticVariable.uniform("de", (-1.0, 1.0), 3)
    u = LinguisticVariable.uniform("u", (-1.0, 1.0), 5)
    rules = [
        f"IF e is {a} and de is {b} THEN u is {u.labels[i + j]}"
        for i, a in enumerate(e.labels)
        for j, b in enumerate(de.labels)
    ]
    return MamdaniSystem([e, de], u, rules, resolution=41, **kwargs)


@pytest.mark.parametrize("defuzzifier", ["centroid", "centre_average", "maximum"])
def test_every_implication_aggregation_and_premise_rule_agrees(defuzzifier):
    worst = 0.0
    for imp, agg, and_method in itertools.product(
        IMPLICATIONS, AGGREGATIONS, ["min", "product", "bounded"]
    ):
        s = small_table(
            implication=imp,
            aggregation=agg,
            and_method=and_method,
            defuzzifier=defuzzifier,
            default=0.25,  # implicative rules aggregated by a t-conorm can leave B empty
        )
        y, fault = symbolic(s, X)
        expected = s.evaluate(X)
        np.testing.assert_allclose(y, expected, rtol=0, atol=1e-12, err_msg=f"{imp} {agg}")
        assert not fault.any()
        worst = max(worst, float(np.abs(y - expected).max()))
    if defuzzifier == "maximum":  # only comparisons and exact min/max: bit for bit
        assert worst == 0.0


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"implication": "product", "aggregation": "algebraic_sum"}, {"defuzzifier": "maximum"}],
)
def test_the_pid_flc_table_agrees(kwargs):
    s = macvicar_whelan(**kwargs)
    y, _ = symbolic(s, X)
    np.testing.assert_allclose(y, s.evaluate(X), rtol=0, atol=1e-12)


def test_mixed_term_shapes_and_dont_care_clauses_agree():
    e = LinguisticVariable(
        "e",
        (-1.0, 1.0),
        {
            "N": Sigmoid(-8.0, -0.3),
            "Z": GeneralizedBell(0.4, 2.0, 0.0),
            "P": Trapezoidal(0.1, 0.5, 1.0, 1.0),
            "G": Gaussian(0.2, 0.3),
        },
    )
    de = LinguisticVariable.uniform("de", (-1.0, 1.0), 3, shape="gaussian")
    u = LinguisticVariable.uniform("u", (-2.0, 2.0), 5)
    rules = [
        "IF e is N THEN u is NB",
        "IF e is Z and de is N THEN u is NS",
        "IF e is P and de is ZE THEN u is PS",
        "IF de is P THEN u is PB",
        "IF e is G THEN u is ZE",
    ]
    for defuzzifier, and_method in itertools.product(
        ["centroid", "centre_average", "maximum"], ["min", "product", "bounded"]
    ):
        s = MamdaniSystem(
            [e, de], u, rules, defuzzifier=defuzzifier, and_method=and_method, default=0.5
        )
        y, _ = symbolic(s, X)
        np.testing.assert_allclose(y, s.evaluate(X), rtol=0, atol=1e-12)


def test_weights_enter_the_firing_degrees():
    e = LinguisticVariable.uniform("e", (-1.0, 1.0), 3)
    u = LinguisticVariable.uniform("u", (-1.0, 1.0), 3)
    rules = [Rule({"e": "N"}, "P", 0.3), Rule({"e": "ZE"}, "ZE"), Rule({"e": "P"}, "N", 0.8)]
    for and_method in ("min", "bounded"):
        s = MamdaniSystem([e], u, rules, and_method=and_method)
        y, _ = symbolic(s, X[:, :1])
        np.testing.assert_allclose(y, s.evaluate(X[:, :1]), rtol=0, atol=1e-12)


def test_no_rule_firing_is_a_fault_or_the_default():
    e = LinguisticVariable.uniform("e", (-1.0, 1.0), 3)
    u = LinguisticVariable.uniform("u", (-1.0, 1.0), 3)
    for defuzzifier in ("centroid", "centre_average", "maximum"):
        strict = MamdaniSystem([e], u, ["IF e is P THEN u is P"], defuzzifier=defuzzifier)
        y, fault = symbolic(strict, [[-0.5], [0.5]])
        assert fault.tolist() == [1.0, 0.0]
        assert y[1] == pytest.approx(strict.evaluate([[0.5]])[0], abs=1e-12)
        lenient = MamdaniSystem(
            [e], u, ["IF e is P THEN u is P"], defuzzifier=defuzzifier, default=-0.25
        )
        y, fault = symbolic(lenient, [[-0.5]])
        assert fault.tolist() == [0.0] and y[0] == -0.25 == lenient.evaluate([[-0.5]])[0]


def test_a_membership_function_without_a_symbolic_form_is_named():
    class Hat:
        peak = 0.0

        def __call__(self, x):
            return np.clip(1.0 - np.abs(np.asarray(x, dtype=float)), 0.0, 1.0)

    e = LinguisticVariable("e", (-1.0, 1.0), {"Z": Hat(), "P": Gaussian(1.0, 0.5)})
    u = LinguisticVariable.uniform("u", (-1.0, 1.0), 3)
    s = MamdaniSystem([e], u, ["IF e is Z THEN u is ZE", "IF e is P THEN u is P"])
    with pytest.raises(NotCompilableError, match="Hat has no symbolic form"):
        s.casadi_function()
