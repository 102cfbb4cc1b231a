"""The fuzzy NIMC of chapter 4 with the adaptive strategy, measured in both settings.

Seed setting: the seed's formulation on the seed's discretisation. Realistic setting:
the robust formulation under cvodes. The identification recipe is the package
default (IdentificationRecipe.dissertation()), the adaptation settings the package default
(Adaptation()); both are documented in their modules.
"""

import copy

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, ExactInverse
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.experiments import seed_units
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant

F = design_filter(1.5, 0.9, rule="dissertation")
SISO = ["inverted_pendulum", "pendulum", "van_der_pol"]
SETTINGS = {
    "dissertation": ("dissertation", "backward_difference"),
    "realistic": ("robust", "cvodes"),
}


@pytest.fixture(scope="module")
def inverses():
    out = {}
    for setting, (form, integ) in SETTINGS.items():
        for name in SISO:
            recipe = IdentificationRecipe.dissertation(formulation=form, integrator=integ)
            out[setting, name] = identify(seed_plant(name), F, recipe).inverse
    return out


def run(name, table, inverse, setting, adaptation=None, bound=1e6):
    form, integ = SETTINGS[setting]
    c = NIMC(F, copy.deepcopy(inverse), formulation=form, adaptation=seed_units(adaptation))
    return simulate(seed_plant(name, table), c, "square", 0.01, 20.0, integ, bound=bound)


@pytest.mark.parametrize("name", SISO)
def test_table_4_1_fuzzy_inverse_tracks_like_the_exact_one(inverses, name):
    fuzzy = run(name, "4.1", inverses["realistic", name], "realistic")
    plant = seed_plant(name)
    exact = simulate(plant, NIMC(F, ExactInverse(plant)), "square", 0.01, 20.0)
    assert fuzzy.mse[0] <= 10 * exact.mse[0], (fuzzy.mse, exact.mse)
    # in the seed setting the exact inverse is exact to round-off (MSE ~1e-26), so the
    # fuzzy loop is held to an absolute bound, far below the seed's printed 1e-3
    seed = run(name, "4.1", inverses["dissertation", name], "dissertation")
    assert seed.mse[0] < 1e-8


@pytest.mark.parametrize("setting", list(SETTINGS))
@pytest.mark.parametrize("name", SISO)
def test_table_4_2_adaptive_beats_non_adaptive(inverses, name, setting):
    fixed = run(name, "4.2", inverses[setting, name], setting)
    adaptive = run(name, "4.2", inverses[setting, name], setting, Adaptation())
    assert not adaptive.diverged
    assert adaptive.mse[0] < fixed.mse[0], (fixed.mse, adaptive.mse)
    assert abs(adaptive.y[-1, 0] - adaptive.r[-1, 0]) < 1e-3  # no steady-state error


@pytest.mark.parametrize(
    ("setting", "name"),
    [
        ("realistic", "inverted_pendulum"),
        ("dissertation", "pendulum"),
        ("realistic", "van_der_pol"),
    ],
)
def test_table_4_3_instability_and_what_saves_the_run(inverses, setting, name):
    """Without adaptation the Table 4.3 loop leaves |y| <= 1.5; with it, it stays bounded.

    The same divergence bound holds for every run (no clamp or saturation in any). The
    run is saved by the on-line RLS, started by the large-error criterion, while eq 3.33
    never fails. Reducing a alone does not save it: with K = 5 eq 3.33 fails (event
    code 1) before the loop leaves the bound, eq 3.34 lowers a, and the loop leaves the
    bound all the same.
    """
    inv = inverses[setting, name]
    fixed = run(name, "4.3", inv, setting, bound=1.5)
    assert fixed.diverged and fixed.t_diverged < 6.0
    adaptive = run(name, "4.3", inv, setting, Adaptation(), bound=1.5)
    assert not adaptive.diverged
    assert np.abs(adaptive.y).max() < 1.0 and adaptive.mse[0] < 1e-3  # seed: 0.0009 (pendulum)
    kinds = adaptive.signals["event_kind"]
    assert (kinds == 2).sum() >= 1  # large-error episodes happened ...
    assert (kinds == 1).sum() == 0  # ... and eq 3.33 never failed
    assert adaptive.signals["adapting"].any()
    a_only = run(name, "4.3", inv, setting, Adaptation(learn=False, K=5.0), bound=1.5)
    fired = a_only.signals["event_time"][a_only.signals["event_kind"] == 1]
    assert fired.size >= 1 and fired[0] < a_only.t_diverged  # eq 3.33 acted in time ...
    assert a_only.a.min() < 1.0  # ... eq 3.34 lowered a (to 1/(pcf K), just below 1) ...
    assert a_only.diverged  # ... and a alone does not hold the loop


def test_the_adaptive_result_records_a_pcf_and_events(inverses):
    res = run("pendulum", "4.3", inverses["realistic", "pendulum"], "realistic", Adaptation())
    assert res.a.shape == res.t.shape
    assert res.signals["pcf"].shape == (len(res.t) - 1,)
    assert np.all(np.diff(res.signals["event_time"]) >= 0)
    fig = res.plot(show_a=True)
    assert len(fig.axes) == 6


def test_rls_windup_guard_acts_in_a_long_run_without_excitation(inverses):
    """Adapting at every sample (threshold 0) on a constant reference: no excitation."""
    from nimc_toolbox.exceptions import RLSWindupWarning

    inv = copy.deepcopy(inverses["dissertation", "pendulum"])
    c = NIMC(
        F,
        inv,
        formulation="dissertation",
        adaptation=Adaptation(error_threshold=0.0, forgetting=0.95),
    )
    with pytest.warns(RLSWindupWarning):
        res = simulate(seed_plant("pendulum"), c, lambda t: 0.2, 0.01, 30.0, "backward_difference")
    assert not res.diverged
    model = c.adapted_inverse.models[0]
    assert inv.models[0].n_updates_ == 0  # the given model is never adapted
    assert model.n_windup_ > 100
    assert np.trace(model.Q_) <= model._max_trace * (1 + 1e-9)
    assert np.abs(model.Q_ - model.Q_.T).max() <= 1e-12 * np.abs(model.Q_).max()  # round-off only


F_ROBOT = design_filter(4 / (0.9 * 4.5), 0.9, rule="dissertation")


def robot_run(structure, table="4.1", adaptation=None):
    from nimc_toolbox.controllers import inverse_structure, seed_robot_structure

    robot = seed_plant("cylindrical_robot")
    st = inverse_structure(robot) if structure == "detected" else seed_robot_structure()
    ident = identify(robot, F_ROBOT, IdentificationRecipe.dissertation(), structure=st)
    c = NIMC(F_ROBOT, ident.inverse, adaptation=seed_units(adaptation))
    return ident, simulate(seed_plant("cylindrical_robot", table), c, "square", 0.01, 20.0)


def test_mimo_robot_with_two_fbf_inverses_tracks_both_references():
    ident, res = robot_run("detected")
    assert ident.inverse.n_rules == [625, 125]  # tau1(r, r', theta', theta''), tau2(r, r'', theta')
    assert not res.diverged
    assert np.all(res.mse < 1e-5), res.mse


@pytest.mark.slow
def test_mimo_robot_with_the_eq_4_12_structure_and_adaptation():
    ident, res = robot_run("seed")
    assert ident.inverse.n_rules == [3125, 125]
    assert np.all(res.mse < 1e-5), res.mse
    _, fixed = robot_run("seed", "4.2")
    _, adaptive = robot_run("seed", "4.2", Adaptation())
    assert np.all(adaptive.mse < fixed.mse), (fixed.mse, adaptive.mse)
