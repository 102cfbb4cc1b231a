"""An inverse from another plant is said to be one before the run (trial 8: silently run)."""

import warnings

import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.exceptions import InverseMismatchWarning
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.simulation._inverse_match import inverse_mismatch


def first_order(name, low, high, gain=1.0):
    return Plant(
        lambda d, u, p: d[1] + d[0] - p.g * u, order=1, outputs=["y"], inputs=["u"],
        parameters={"g": gain}, operating_range=[(low, high)], name=name,
    )  # fmt: skip


def test_the_rule_in_spans():
    assert inverse_mismatch([(0, 1)], [(0.2, 1.5)]) is None  # overlapping, alike
    assert inverse_mismatch([(0, 1)], [(1.9, 2.9)]) is None  # apart by less than a span
    far = inverse_mismatch([(175, 423)], [(5e-4, 1.4e-3)], ["c"])
    assert far == "c: the inverse was learned over [175, 423], the plant works in [0.0005, 0.0014]"
    assert inverse_mismatch([(0, 1)], [(0, 101)]) is not None  # 101x the span
    assert inverse_mismatch([(0, 1)], [(0, 99)]) is None
    assert inverse_mismatch([(0, 1)], [(0, 1), (0, 1)]) is None  # other shapes: not judged


def test_a_foreign_inverse_warns_before_the_run_and_the_plants_own_does_not():
    vessel, dosing = first_order("vessel", 175.0, 423.0), first_order("dosing", 5e-4, 1.4e-3)
    F = design_filter(1.0, order=1)
    with pytest.warns(InverseMismatchWarning, match="does not look like 'dosing'"):
        simulate(dosing, NIMC(F, ExactInverse(vessel)), lambda t: 1e-3, 0.01, 0.05, "rk")
    with warnings.catch_warnings():
        warnings.simplefilter("error", InverseMismatchWarning)
        simulate(dosing, NIMC(F, ExactInverse(dosing)), lambda t: 1e-3, 0.01, 0.05, "rk")
        drifted = dosing.with_parameters(g=2.0)  # a drifted twin keeps its range
        simulate(drifted, NIMC(F, ExactInverse(dosing)), lambda t: 1e-3, 0.01, 0.05, "rk")
