"""Adaptation laws are pluggable: NIMC calls any AdaptationLaw, §3.8's or another."""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import (
    NIMC,
    AdaptationLaw,
    AdaptiveStrategy,
    ContinuousRLS,
    ExactInverse,
)
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.exceptions import InvalidParameterError, RLSWindupWarning
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant

F = design_filter(1.5, 0.9, rule="dissertation")


class HalfGain:
    """A law written outside the package: a = 0.5 from the first sample, no learning."""

    def __init__(self):
        self.calls = []

    def reset(self, context):
        self.calls.append(("reset", context.dt))

    def before_step(self, k, d, y):
        self.calls.append(("before", k))
        return 0.5

    def after_step(self, e, u, saturated):
        self.calls.append(("after",))

    def signals(self):
        return {"half": 1.0}

    @property
    def events(self):
        return []


def test_a_law_from_outside_equals_the_fixed_gain_it_sets():
    plant = seed_plant("pendulum", "4.2")
    law = HalfGain()
    assert isinstance(law, AdaptationLaw)
    with_law = simulate(
        plant,
        NIMC(F, ExactInverse(seed_plant("pendulum")), adaptation=law),
        "square",
        0.01,
        3.0,
        "rk",
    )
    fixed = simulate(
        plant,
        NIMC(F, ExactInverse(seed_plant("pendulum")), a=0.5),
        "square",
        0.01,
        3.0,
        "rk",
        engine="numpy",  # the adaptive run is on the Python path: compare like with like
    )
    np.testing.assert_array_equal(with_law.y, fixed.y)  # the same loop, bit for bit
    assert np.all(with_law.a == 0.5)
    assert with_law.signals["half"].shape == (300,)
    assert law.calls[0] == ("reset", 0.01) and law.calls[1:4] == [
        ("before", 1),
        ("after",),
        ("before", 2),
    ]


def test_continuous_rls_is_a_second_law_and_learns_the_mismatch():
    ident = identify(
        seed_plant("pendulum"),
        F,
        IdentificationRecipe.dissertation(
            formulation="dissertation", integrator="backward_difference"
        ),
    )
    plant = seed_plant("pendulum", "4.2")
    run = lambda law: simulate(  # noqa: E731
        plant,
        NIMC(F, ident.inverse, formulation="dissertation", adaptation=law),
        "square",
        0.01,
        20.0,
        "backward_difference",
    )
    fixed = run(None)
    law = ContinuousRLS(threshold=0.0)  # every sample (measured: MSE 2.6e-6 -> 2.5e-9)
    with pytest.warns(RLSWindupWarning):  # learning on flat stretches: the guard acts
        learned = run(law)
    assert law.n_updates == 1999  # 2000 samples, the first learning pair at k = 2
    assert learned.mse[0] < 0.01 * fixed.mse[0], (learned.mse, fixed.mse)
    assert np.all(learned.a == 1.0)  # this law never touches a
    assert ident.inverse.models[0].n_updates_ == 0  # the identified model is not mutated


def test_adaptation_argument_is_checked():
    inv = ExactInverse(seed_plant("pendulum"))
    with pytest.raises(InvalidParameterError, match="adaptation must be an Adaptation"):
        NIMC(F, inv, adaptation="yes")
    with pytest.raises(InvalidParameterError, match="needs an inverse with update"):
        simulate(
            seed_plant("pendulum"),
            NIMC(F, inv, adaptation=ContinuousRLS()),
            "step",
            0.01,
            0.1,
            "rk",
        )
    assert isinstance(AdaptiveStrategy(), AdaptationLaw)
    assert isinstance(ContinuousRLS(), AdaptationLaw)
