"""The supervised strategy (compare's "adaptive") stays near the fixed loop on a chattering fan.

:func:`~tests.own_plants.squared_fan`: rpm near 1e3 over milliseconds, thrust k u^2 with
u in [0, 10], ``design_filter(70 ms, 0.9)``. Its fixed fuzzy NIMC tracks with an input
that reverses at 70 % of the samples; the learning pairs of such a loop are poor, and
§3.8's strategy as printed diverges on them. The first supervisor fell back to the
identified model at every pair and learned again at once, from theta_0 with the reset
covariance (MSE 22 times the fixed loop's); with a cooldown after each fallback the loop
runs the identified inverse between its attempts.
"""

import copy

import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, SupervisedStrategy, Supervision
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.filters import design_filter
from nimc_toolbox.references import run_defaults
from nimc_toolbox.simulation import VerdictKind

from ..own_plants import squared_fan

pytestmark = pytest.mark.filterwarnings("ignore:RLS wind-up")

F = design_filter(70.0, 0.9, order=2)  # ms
RUN = run_defaults(F, 1, None, None, "square")  # dt 0.5 ms, 1.4 s
QUICK = IdentificationRecipe(n_samples=300, grow=False, validate=False, refine=0)


@pytest.fixture(scope="module")
def fan():
    plant = squared_fan()
    return plant, identify(plant, F, QUICK).inverse


def run(fan, adaptation):
    plant, inverse = fan
    loop = NIMC(F, copy.deepcopy(inverse), adaptation=adaptation)
    return simulate(plant, loop, "square", RUN.dt, RUN.t_final)


def test_the_supervised_loop_stays_near_the_fixed_one(fan):
    fixed = run(fan, None)
    assert fixed.verdict.kind is VerdictKind.TRACKING
    supervised = run(fan, SupervisedStrategy())
    assert supervised.verdict.kind is VerdictKind.TRACKING
    assert supervised.mse[0] <= 2.0 * fixed.mse[0]
    # without the cooldown (the first release's supervisor) it is many times worse
    eager = run(fan, SupervisedStrategy(supervision=Supervision(cooldown=0)))
    assert eager.mse[0] > 5.0 * fixed.mse[0]
