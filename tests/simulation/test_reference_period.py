"""A named reference whose default period is too short for the filter (trial 11)."""

import warnings

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.exceptions import ReferencePeriodWarning
from nimc_toolbox.filters import design_filter
from nimc_toolbox.references import StandardReference, run_defaults


def test_a_square_that_flips_before_the_filter_settles_is_named(readme_tank):
    tank = readme_tank(time_unit="ms")
    slow = design_filter(8.0, order=1)  # settles in 8 ms; "square" flips every 5 ms
    c = NIMC(slow, ExactInverse(tank))
    with pytest.warns(
        ReferencePeriodWarning,
        match=r"default period 10 ms, but the filter "
        r"settles in 8 ms: .*\(50 ms\).*StandardReference\('square', 50\)",
    ):
        simulate(tank, c, "square", 0.05, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReferencePeriodWarning)
        simulate(tank, NIMC(design_filter(2.0, order=1), ExactInverse(tank)), "square", 0.05, 1.0)
        simulate(tank, c, StandardReference("square", 50.0), 0.05, 1.0)  # a period given
        simulate(tank, c, run_defaults(slow, 1).reference, 0.05, 1.0)
        simulate(tank, c, "step", 0.05, 1.0)  # no period
        simulate(tank, c, np.full(21, 1.2), 0.05, 1.0)  # an array sets its own times
        simulate(tank, c, lambda t: 1.2, 0.05, 1.0)
