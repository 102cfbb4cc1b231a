"""A run's default time scales from the filter: dt, the square wave's period, the horizon."""

import math

import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.filters import DiscreteFilter, design_filter, nice_value, run_scales
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import (
    StandardReference,
    reference_signal,
    scaled_reference,
    standard_reference,
)

GRID = sorted(m * 10.0**k for k in range(-12, 13) for m in (1.0, 2.0, 5.0))


@pytest.mark.parametrize("x", [*np.geomspace(3e-9, 7e8, 97).tolist(), 0.00707, 0.01414, 33.3])
def test_nice_value_is_the_nearest_1_2_5_value_in_log(x):
    best = min(GRID, key=lambda v: abs(math.log10(x / v)))
    assert nice_value(x) == pytest.approx(best, rel=1e-12)


def test_nice_value_refuses_a_non_positive_number():
    with pytest.raises(InvalidParameterError, match="x"):
        nice_value(0.0)


def test_the_dissertations_filter_keeps_the_earlier_defaults_exactly():
    s = run_scales(design_filter(1.5, 0.9))
    assert (s.dt, s.period, s.t_final) == (0.01, 10.0, 20.0)
    assert s.settling_time == pytest.approx(1.5, rel=1e-9)
    # so does the README's tank (first order, 2 s) and a discretised filter
    assert run_scales(design_filter(2.0, order=1)).dt == 0.01
    block = DiscreteFilter(design_filter(1.5, 0.9), dt=0.01)
    assert run_scales(block) == s


@pytest.mark.parametrize("ts", [0.004, 0.1, 30.0, 7200.0])
def test_the_scales_follow_the_settling_time_in_any_unit(ts):
    """ts in ms, s or h: about 150 samples per settling time, 2000 samples a run."""
    s = run_scales(design_filter(ts, 0.9))
    assert 100 <= s.settling_time / s.dt <= 300
    assert 4.0 <= s.period / s.settling_time <= 10.0
    assert s.t_final == 2 * s.period
    assert 1000 <= s.t_final / s.dt <= 4000
    # scale invariance: a filter 10x slower has every scale 10x longer
    slow = run_scales(design_filter(10 * ts, 0.9))
    assert slow.dt == pytest.approx(10 * s.dt) and slow.period == pytest.approx(10 * s.period)


def test_a_multi_channel_filter_takes_the_slowest_channel():
    s = run_scales([design_filter(1.5, 0.9), design_filter(15.0, 0.9)], 2)
    assert s == run_scales(design_filter(15.0, 0.9))


def plant():
    return Plant(
        lambda d, u, p: d[1] + d[0] - u[0], order=1, outputs=["y"], inputs=["u"], parameters={},
        operating_range=[(990.0, 1010.0)],
    )  # fmt: skip


def test_a_standard_reference_with_its_own_period_is_the_named_one_time_scaled():
    t = np.linspace(0.0, 60.0, 601)
    slow = reference_signal(StandardReference("square", 20.0), plant(), t)
    assert np.array_equal(slow, standard_reference("square", plant(), t / 2.0))
    sine = reference_signal(StandardReference("sine", 5.0), plant(), t)
    assert np.allclose(sine, standard_reference("sine", plant(), 2.0 * t), rtol=0, atol=1e-9)
    assert slow.min() == 990.0 and slow.max() == 1010.0


def test_scaled_reference_changes_only_a_named_square_or_sine():
    assert scaled_reference("square", 10.0) == "square"  # the default period: as before
    assert scaled_reference("square", 50.0) == StandardReference("square", 50.0)
    assert scaled_reference("step", 50.0) == "step"
    arr = np.ones(3)
    assert scaled_reference(arr, 50.0) is arr
    with pytest.raises(InvalidParameterError, match="unknown reference 'ramp'"):
        StandardReference("ramp", 5.0)
    with pytest.raises(InvalidParameterError, match="period"):
        StandardReference("square", -1.0)
