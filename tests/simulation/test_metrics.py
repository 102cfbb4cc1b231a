"""Effort and step metrics against signals whose values are known by construction."""

import math

import numpy as np
import pytest

from nimc_toolbox.simulation import effort_metrics, step_metrics


def test_chatter_of_an_alternating_input_is_one_and_of_a_smooth_one_zero():
    k = np.arange(200)
    flip = np.where(k % 2 == 0, 1.0, -1.0)  # every difference changes sign
    assert effort_metrics(flip)["chatter"] == 1.0
    # the rate of a sampled sine changes sign twice, but by |du| ~ 5e-4 < 1e-3 max|u|
    smooth = np.sin(2 * np.pi * k / 200)
    assert effort_metrics(smooth)["chatter"] == 0.0
    coarse = np.sin(2 * np.pi * k / 20)  # at 20 samples a period the flips are 0.05 large
    assert effort_metrics(coarse)["chatter"] == pytest.approx(20 / 198)
    step = np.r_[np.zeros(50), np.ones(150)]
    assert effort_metrics(step)["chatter"] == 0.0


def test_round_off_sized_flips_are_not_chatter():
    k = np.arange(100)
    u = 5.0 + 1e-6 * np.where(k % 2 == 0, 1.0, -1.0)  # 2e-6 flips on a level of 5
    assert effort_metrics(u)["chatter"] == 0.0
    u_big = 5.0 + 0.1 * np.where(k % 2 == 0, 1.0, -1.0)
    assert effort_metrics(u_big)["chatter"] == 1.0


def test_peak_rms_and_total_variation_by_hand():
    u = np.array([0.0, 3.0, -4.0, 0.0])
    m = effort_metrics(u)
    assert m["u_peak"] == 4.0
    assert m["u_rms"] == pytest.approx(math.sqrt(25.0 / 4))
    assert m["u_tv"] == pytest.approx(3.0 + 7.0 + 4.0)
    assert m["chatter"] == pytest.approx(2 / 2)  # (+3, -7) and (-7, +4) both flip
    assert math.isnan(effort_metrics(np.array([]))["u_peak"])


def test_settling_time_says_no_step_apart_from_did_not_settle():
    t = np.arange(501) * 0.01
    r = np.ones_like(t)
    y_first_order = 1 - np.exp(-t / 0.5)
    m = step_metrics(t, y_first_order, r)
    assert m["step"] == "ok"
    assert m["settling_time"] == pytest.approx(4 * 0.5 * math.log(50) / 4, abs=0.02)
    flat = step_metrics(t, np.zeros_like(t), np.zeros_like(t))
    assert flat["step"] == "none" and math.isnan(flat["settling_time"])
    slow = step_metrics(t, 1 - np.exp(-t / 50.0), r)  # reaches 10 % only
    assert slow["step"] == "unsettled" and slow["settling_time"] == math.inf
