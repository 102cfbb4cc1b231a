"""Adaptation settings in units of the operating span, and the noise dead zone (issue 25)."""

import dataclasses
import warnings

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, ExactInverse
from nimc_toolbox.controllers._adaptation import output_scale
from nimc_toolbox.exceptions import InvalidParameterError, UnitScaleWarning
from nimc_toolbox.experiments import seed_units
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square


def spring(k=20.0, scale=1.0):
    """m x'' + c x' + k x = u with x in a range of width 0.01 * scale."""
    return Plant(
        lambda d, u, p: 0.05 * d[2] + 0.2 * d[1] + p.k * d[0] - u,
        order=2,
        outputs=["x"],
        inputs=["F"],
        parameters={"k": k},
        operating_range=[(0.005 * scale, 0.015 * scale)],
    )


def large_error_events(settings, scale=1.0):
    """The monitor's events on a plant 30 % stiffer than the exact inverse's model."""
    model, plant = spring(scale=scale), spring(k=26.0, scale=scale)
    c = NIMC(design_filter(0.2, 0.9), ExactInverse(model), adaptation=settings)
    ref = square(0.006 * scale, 0.014 * scale, 0.8)
    res = simulate(plant, c, ref, 1e-3, 1.6, "rk")
    return [kind for _, kind in res.events()], res


def test_the_default_thresholds_follow_the_operating_span():
    rel, _ = large_error_events(Adaptation())
    absolute, _ = large_error_events(Adaptation(scale=1.0))  # 1e-3 m: never reached
    assert "large_error" in rel and absolute == []
    scaled, _ = large_error_events(Adaptation(), scale=1e3)  # the same plant in mm
    assert scaled == rel


def test_the_dead_zone_suppresses_learning_within_it():
    _, res = large_error_events(Adaptation())
    _, quiet = large_error_events(Adaptation(dead_zone=1.0))  # a whole span: never learn
    assert res.signals["adapting"].any() and not quiet.signals["adapting"].any()
    _, off = large_error_events(Adaptation(dead_zone=None))
    np.testing.assert_array_equal(off.u, res.u)  # off by default: the same run


def test_output_scale_and_seed_units():
    a = Adaptation()
    np.testing.assert_array_equal(output_scale(a, np.array([0.4]), 1), [0.4])
    np.testing.assert_array_equal(output_scale(a, None, 2), [1.0, 1.0])
    np.testing.assert_array_equal(output_scale(Adaptation(scale=(1, 2)), None, 2), [1.0, 2.0])
    assert seed_units(a) == dataclasses.replace(a, scale=1.0)
    assert seed_units(Adaptation(scale=0.3)).scale == 0.3
    with pytest.raises(InvalidParameterError, match="scale must be a positive"):
        Adaptation(scale=0.0)
    with pytest.raises(InvalidParameterError, match="dead_zone"):
        Adaptation(dead_zone=-1.0)


class _Unranged(ExactInverse):
    """An inverse that states no operating range (a hand-made or foreign model)."""

    @property
    def operating_range(self):
        return None


def test_thresholds_in_output_units_without_a_span_are_said():
    c = NIMC(design_filter(0.2, 0.9), _Unranged(spring()), adaptation=Adaptation())
    with pytest.warns(UnitScaleWarning, match="Adaptation\\(scale="):
        simulate(spring(k=26.0), c, square(0.006, 0.014, 0.8), 1e-3, 0.1, "rk")
    given = NIMC(design_filter(0.2, 0.9), _Unranged(spring()), adaptation=Adaptation(scale=0.01))
    ranged = NIMC(design_filter(0.2, 0.9), ExactInverse(spring()), adaptation=Adaptation())
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitScaleWarning)
        for ctl in (given, ranged):  # a scale given, or a span stated: nothing to say
            simulate(spring(k=26.0), ctl, square(0.006, 0.014, 0.8), 1e-3, 0.1, "rk")
