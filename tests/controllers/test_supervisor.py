"""The supervised adaptive strategy against §3.8's literal one (issue 25, item 4)."""

import copy

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import (
    NIMC,
    Adaptation,
    FuzzyInverse,
    SupervisedStrategy,
    Supervision,
)
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.exceptions import InvalidParameterError, NotCompilableError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant

pytestmark = pytest.mark.filterwarnings("ignore:RLS wind-up")  # fast forgetting winds Q up

F = design_filter(1.5, 0.9, rule="dissertation")
FAST_FORGETTING = Adaptation(forgetting=0.9, error_threshold=0.0)
"""RLS at every sample with lambda = 0.9: the literal strategy loses Table 4.2's pendulum."""


@pytest.fixture(scope="module")
def inverse():
    """A small (27-rule) pendulum model: its fixed loop tracks Table 4.2's plant poorly."""
    recipe = IdentificationRecipe.dissertation(n_mf=3, n_samples=400, integrator="rk")
    return identify(seed_plant("pendulum"), F, recipe).inverse


def run(inverse, law, table="4.2"):
    c = NIMC(F, copy.deepcopy(inverse), adaptation=law)
    return simulate(seed_plant("pendulum", table), c, "square", 0.01, 20.0, "rk"), c


def test_the_supervisor_catches_a_run_the_literal_strategy_loses(inverse):
    fixed, _ = run(inverse, None)
    literal, _ = run(inverse, FAST_FORGETTING)
    law = SupervisedStrategy(FAST_FORGETTING)
    supervised, c = run(inverse, law)
    assert not fixed.diverged and literal.diverged  # the literal strategy blows up
    assert not supervised.diverged
    assert supervised.mse[0] <= fixed.mse[0]  # and stays no worse than the fixed model
    kinds = {i.kind for i in law.interventions}
    assert kinds & {"fallback", "health"}  # it acted, and says when
    assert all(np.isfinite(m.theta_).all() for m in c.adapted_inverse.models)
    assert supervised.meta["engine"] == "python"  # the supervised step is Python only


def test_where_the_literal_strategy_needs_no_help_the_supervisor_keeps_its_numbers(inverse):
    literal, _ = run(inverse, Adaptation())
    law = SupervisedStrategy(Adaptation())
    supervised, _ = run(inverse, law)
    assert law.interventions == [] and law.n_skipped == {"region": 0, "lost": 0, "cooldown": 0}
    # the literal loop runs compiled, the supervised one in Python: the same to 1e-9
    np.testing.assert_allclose(supervised.u, literal.u, rtol=0, atol=1e-9)
    assert supervised.events() == literal.events()


def test_projection_bounds_the_parameters(inverse):
    law = SupervisedStrategy(FAST_FORGETTING, Supervision(radius=0.5))
    _, c = run(inverse, law)
    theta0 = inverse.models[0].theta_
    box = 0.5 * np.abs(theta0).max()
    assert np.all(np.abs(c.adapted_inverse.models[0].theta_ - theta0) <= box + 1e-12)
    assert "projection" in {i.kind for i in law.interventions}


def test_supervised_settings_are_checked():
    with pytest.raises(InvalidParameterError, match="radius"):
        Supervision(radius=0.0)
    with pytest.raises(InvalidParameterError, match="trace_limit"):
        Supervision(trace_limit=1.0)
    with pytest.raises(InvalidParameterError, match="adaptation must be an Adaptation"):
        SupervisedStrategy(adaptation="literal")


def test_the_supervised_loop_does_not_compile(inverse):
    c = NIMC(F, copy.deepcopy(inverse), adaptation=SupervisedStrategy())
    c.reset(0.01, np.zeros(1))
    with pytest.raises(NotCompilableError, match="SupervisedStrategy"):
        c.casadi_step()


class BlowingInverse(FuzzyInverse):
    """A fuzzy inverse whose every RLS step leaves a parameter infinite."""

    def update(self, D, u, lam=None):
        acted = super().update(D, u, lam)
        self.models[0].theta_[0] = np.inf
        return acted


def test_an_rls_step_that_breaks_the_model_is_undone(inverse):
    blowing = BlowingInverse(copy.deepcopy(inverse.models), 1, 2, inverse.structure)
    plant = seed_plant("pendulum", "4.2")
    settings = Adaptation(error_threshold=0.0)
    lit = NIMC(F, blowing, adaptation=settings)  # the Python path runs the overridden update
    literal = simulate(plant, lit, "square", 0.01, 2.0, "rk", engine="python")
    law = SupervisedStrategy(settings)
    c = NIMC(F, blowing, adaptation=law)
    supervised = simulate(plant, c, "square", 0.01, 2.0, "rk")
    assert literal.diverged and not supervised.diverged
    assert "health" in {i.kind for i in law.interventions}
    np.testing.assert_array_equal(c.adapted_inverse.models[0].theta_, inverse.models[0].theta_)


@pytest.mark.parametrize("cooldown", [10, 0])
def test_after_a_fallback_the_identified_inverse_runs_for_the_cooldown(inverse, cooldown):
    law = SupervisedStrategy(FAST_FORGETTING, Supervision(cooldown=cooldown))
    result, _ = run(inverse, law)
    learned = np.asarray(result.signals["rls_update"], dtype=bool)
    falls = [i.k for i in law.interventions if i.kind == "fallback"]
    assert falls  # this run falls back (every pair adapts: error_threshold=0)
    for k in falls:  # rows k - 1 ... : the samples from the fallback on
        after = learned[k - 1 : k - 1 + max(cooldown, 1)]
        assert not after.any() if cooldown else after.all()
    assert law.n_skipped["cooldown"] == (
        0 if cooldown == 0 else pytest.approx(10 * len(falls), abs=10)
    )
    assert not result.diverged and result.mse[0] < 1e-3  # fixed model: 0.080
