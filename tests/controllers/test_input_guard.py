"""The adaptive strategy does not learn from inputs outside the plant's input range.

The trial finding: on a heater through sqrt(fmax(u, 0)) and a dose through tanh(u), the
fixed fuzzy NIMC tracked while ``NIMC(F, inverse, adaptation=Adaptation())`` (the
README's defaults) left the region or blew its input up to 4e155 (verdict left_region):
the fixed loop's learned inverse commands inputs the plant cannot take (u < 0 where the
heater gives 0), RLS learned "at these outputs the plant took u = -18" and the inverse
ran away. Here on :func:`~tests.own_plants.sqrt_furnace` (hours, T in [500, 800] K,
u in [0, 4]) with a quick identification.
"""

import copy

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, FuzzyInverse, SupervisedStrategy
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.filters import design_filter
from nimc_toolbox.references import run_defaults
from nimc_toolbox.simulation import VerdictKind

from ..own_plants import sqrt_furnace

F = design_filter(4.0, order=1)  # 4 h: the furnace cools at most (T - 300) / 2 K/h
RUN = run_defaults(F, 1, None, None, "square")  # the plant's own scales: dt 0.02 h, 40 h
QUICK = IdentificationRecipe(n_samples=300, grow=False, validate=False, refine=0)


@pytest.fixture(scope="module")
def furnace():
    plant = sqrt_furnace()
    return plant, identify(plant, F, QUICK).inverse


def run(plant, inverse, adaptation, t_final=RUN.t_final, **kw):
    loop = NIMC(F, copy.deepcopy(inverse), adaptation=adaptation)
    return simulate(plant, loop, "square", RUN.dt, t_final, **kw)


def test_identify_states_the_plants_input_range(furnace):
    plant, inverse = furnace
    assert inverse.input_range == ((0.0, 4.0),) == tuple(plant.input_range)


def test_the_default_adaptive_loop_is_no_worse_than_the_fixed_one(furnace):
    plant, inverse = furnace
    fixed = run(plant, inverse, None)
    # the fixed loop tracks, with inputs below 0 the heater cannot give (it gives 0)
    assert fixed.verdict.kind is VerdictKind.TRACKING
    assert np.min(fixed.u) < -1.0
    adaptive = run(plant, inverse, Adaptation())
    assert adaptive.meta["engine"].startswith("casadi")  # the compiled strategy's guard
    assert adaptive.verdict.kind is VerdictKind.TRACKING
    assert adaptive.mse[0] <= 1.5 * fixed.mse[0]
    assert np.max(np.abs(adaptive.u)) <= 2.0 * np.max(np.abs(fixed.u))
    assert np.sum(adaptive.signals["rls_update"]) > 0  # it still learns where it may
    # the strategy as printed learns those inputs and loses the plant
    literal = run(plant, inverse, Adaptation(input_guard=False))
    assert literal.verdict.kind is not VerdictKind.TRACKING
    assert literal.mse[0] > 100 * fixed.mse[0]


def test_the_python_and_compiled_guards_agree(furnace):
    plant, inverse = furnace
    settings = Adaptation()
    compiled = run(plant, inverse, settings)
    python = run(plant, inverse, settings, engine="numpy")
    assert python.meta["engine"] == "python"  # the numpy step, AdaptiveStrategy itself
    np.testing.assert_allclose(python.u, compiled.u, rtol=1e-8, atol=1e-9)
    np.testing.assert_array_equal(python.signals["rls_update"], compiled.signals["rls_update"])
    # the supervised strategy runs the same guard (its pairs are the strategy's)
    supervised = run(plant, inverse, SupervisedStrategy(settings))
    assert supervised.verdict.kind is VerdictKind.TRACKING


def test_no_pair_is_learned_from_an_input_outside_the_range(furnace, monkeypatch):
    plant, inverse = furnace
    targets = {True: [], False: []}
    update = FuzzyInverse.update

    for guard in (True, False):

        def spy(self, D, u, lam, guard=guard):
            targets[guard].append(float(np.ravel(u)[0]))
            return update(self, D, u, lam)

        monkeypatch.setattr(FuzzyInverse, "update", spy)
        run(plant, inverse, Adaptation(input_guard=guard), engine="numpy", t_final=10.0)
    learned, literal = np.array(targets[True]), np.array(targets[False])
    assert learned.size and np.all((learned >= 0.0) & (learned <= 4.0))
    assert np.any(literal < 0.0)  # without the guard it learns the inputs below 0


def test_the_input_range_survives_save_and_load(furnace, tmp_path):
    _, inverse = furnace
    back = FuzzyInverse.load(inverse.save(tmp_path / "inv.npz"))
    assert back.input_range == inverse.input_range
    inverse2 = copy.deepcopy(inverse)
    inverse2.input_range = ((-np.inf, 5.0),)
    assert FuzzyInverse.load(inverse2.save(tmp_path / "open.npz")).input_range == ((-np.inf, 5.0),)
