"""What the adaptive strategy did in a run, and why not when it did nothing (adaptation_record)."""

import copy

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import (
    NIMC,
    Adaptation,
    ExactInverse,
    SupervisedStrategy,
    adaptation_reason,
)
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.experiments.comparison._adapted import adaptation_findings
from nimc_toolbox.experiments.comparison._row import ComparisonRow
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant

pytestmark = pytest.mark.filterwarnings("ignore:RLS wind-up")

F = design_filter(1.5, 0.9, rule="dissertation")


@pytest.fixture(scope="module")
def inverse():
    recipe = IdentificationRecipe.dissertation(n_mf=3, n_samples=400, integrator="rk")
    return identify(seed_plant("pendulum"), F, recipe).inverse


def run(inv, law, t_final=10.0):
    c = NIMC(F, copy.deepcopy(inv), adaptation=law)
    return simulate(seed_plant("pendulum", "4.2"), c, "square", 0.01, t_final, "rk")


def test_a_supervised_run_counts_its_rls_steps_and_adapting_samples(inverse):
    res = run(inverse, SupervisedStrategy(Adaptation()))
    rec = res.meta["adaptation"]
    assert rec["law"] == "SupervisedStrategy" and rec["can_learn"] is True
    assert rec["rls_updates"] == int(np.count_nonzero(res.signals["rls_update"])) > 0
    # the monitor's decision is recorded under the supervisor too (it read 0 before)
    assert rec["adapting_samples"] >= rec["rls_updates"]
    assert rec["large_error_events"] == sum(k == "large_error" for _, k in res.events()) >= 1
    assert rec["reason"] is None
    row = ComparisonRow.from_result("drifted", "adaptive", res, 1.0)
    assert f"; adaptation: {rec['rls_updates']} RLS steps, 0 stability and" in row.status
    assert row.adaptation == rec
    (text,) = adaptation_findings("drifted", [row], {"adaptive": "adaptive fuzzy NIMC"})
    assert text.startswith(f"adaptive fuzzy NIMC on the drifted plant: {rec['rls_updates']} RLS")


def test_a_dead_zone_wider_than_the_error_is_named_with_both_numbers(inverse):
    res = run(inverse, SupervisedStrategy(Adaptation(dead_zone=1.0)), t_final=3.0)
    rec = res.meta["adaptation"]
    assert rec["rls_updates"] == 0 and rec["adapting_samples"] == 0
    assert rec["large_error_events"] == 1  # it fired; the dead zone kept it from learning
    assert rec["reason"] == (
        f"1 large-error and 0 stability events fired, but the largest |d| / span, "
        f"{rec['max_error']:.3g}, stayed within the dead zone 1: no sample was learned from"
    )
    assert rec["max_error"] <= 1.0


def test_an_inverse_without_update_is_named():
    res = simulate(
        seed_plant("pendulum", "4.2"),
        NIMC(F, ExactInverse(seed_plant("pendulum")), adaptation=Adaptation()),
        "square",
        0.01,
        2.0,
        "rk",
        engine="python",
    )
    rec = res.meta["adaptation"]
    assert rec["reason"] == "ExactInverse has no update(): AdaptiveStrategy cannot adapt it, " + (
        "the inverse stays the one it was given"
    )


def test_reasons_are_formatted_from_the_numbers():
    base = {
        "law": "SupervisedStrategy",
        "inverse": "StateFuzzyInverse",
        "can_learn": True,
        "has_update": True,
        "stability_events": 0,
        "large_error_events": 1,
        "adapting_samples": 40,
        "rls_updates": 0,
        "inverse_updates": 0,
        "skipped": {"region": 30, "lost": 10},
        "max_error": 0.28,
        "error_threshold": 0.001,
        "dead_zone": None,
    }
    assert adaptation_reason(base) == (
        "all 40 adapting samples were skipped by the supervisor (30 region, 10 lost)"
    )
    assert "cannot guard StateFuzzyInverse" in adaptation_reason({**base, "can_learn": False})
    assert adaptation_reason({**base, "rls_updates": 5, "inverse_updates": 5}) is None
    assert adaptation_reason({**base, "rls_updates": None}) is None
    none = {**base, "adapting_samples": 0, "skipped": {}, "max_error": 2e-4}
    assert adaptation_reason(none) == (
        "no criterion fired: the largest |d| / span, 0.0002, stayed below the large-error "
        "threshold 0.001; 0 stability events"
    )


def test_criteria_that_fired_inside_the_dead_zone_are_not_called_silent():
    """Trial 11 read "0 RLS steps, 0 stability and 197 large-error events (no criterion
    fired: ... within the dead zone)": the events are counted and said to have fired."""
    rec = {
        "law": "SupervisedStrategy",
        "inverse": "FuzzyInverse",
        "can_learn": True,
        "has_update": True,
        "stability_events": 0,
        "large_error_events": 197,
        "adapting_samples": 0,
        "rls_updates": 0,
        "inverse_updates": 0,
        "skipped": {},
        "max_error": 0.00766,
        "error_threshold": 0.001,
        "dead_zone": 0.0535,
    }
    assert adaptation_reason(rec) == (
        "197 large-error and 0 stability events fired, but the largest |d| / span, "
        "0.00766, stayed within the dead zone 0.0535: no sample was learned from"
    )
    quiet = {**rec, "large_error_events": 0}
    assert adaptation_reason(quiet).startswith("no criterion fired: the largest |d| / span")
