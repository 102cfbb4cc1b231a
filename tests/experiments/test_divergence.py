"""Divergence per channel, relative to each output's operating range."""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.experiments import build_controller, scenario
from nimc_toolbox.experiments.reproduction._divergence import (
    BAND_SPANS,
    absolute_bound,
    apply_band,
    band,
)
from nimc_toolbox.experiments.reproduction._reproduction import run_scenario


def test_bands_follow_the_operating_ranges():
    ip = band(scenario("4.3/inverted_pendulum").plant)
    assert ip.middle.tolist() == [0.0] and ip.half_width == pytest.approx([BAND_SPANS * 0.4])
    robot = scenario("4.3/cylindrical_robot").plant
    b = band(robot)
    assert b.middle == pytest.approx([0.0, 1.0])
    assert b.half_width == pytest.approx([1.5, 0.9])  # r in [0.1, 1.9] m, not |r| <= 1.5
    assert absolute_bound(robot) == pytest.approx(1.9)
    assert b.describe() == ["theta in [-1.5, 1.5]", "r in [0.1, 1.9]"]


def run(name, bound):
    sc = scenario(name, t_final=6.0)
    c = build_controller("pid", sc, "realistic")
    return sc, simulate(sc.plant, c, sc.reference, sc.dt, sc.t_final, bound=bound)


def test_the_cut_run_is_the_run_simulate_stops_at_that_bound():
    """For a ±0.5 plant the band is |y| <= 1.5: cutting equals simulate(bound=1.5)."""
    sc, wide = run("4.3/pendulum", 50.0)
    _, ref = run("4.3/pendulum", 1.5)
    cut = apply_band(wide, sc.plant)
    assert ref.diverged and cut.diverged and cut.t_diverged == ref.t_diverged
    for name in ("t", "r", "y_d", "v", "y", "u", "d", "a", "mse_until"):
        np.testing.assert_array_equal(getattr(cut, name), getattr(ref, name), err_msg=name)
    assert np.all(np.isinf(cut.mse))
    assert set(cut.signals) == set(ref.signals)
    for name, arr in ref.signals.items():
        np.testing.assert_array_equal(cut.signals[name], arr, err_msg=name)
    assert "left its band [-1.5, 1.5]" in cut.cause


def test_the_inverted_pendulum_is_unstable_when_it_leans_beyond_its_band():
    sc, absolute = run("4.3/inverted_pendulum", 1.5)
    rel = run_scenario(sc.plant, build_controller("pid", sc, "realistic"), sc, "cvodes")
    assert rel.diverged and rel.t_diverged < absolute.t_diverged
    assert np.all(np.abs(rel.y[:-1]) <= 0.6) and abs(rel.y[-1, 0]) > 0.6
    again = apply_band(rel, sc.plant)  # idempotent
    assert again.t_diverged == rel.t_diverged and again.cause == rel.cause
    np.testing.assert_array_equal(again.y, rel.y)
