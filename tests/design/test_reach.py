"""How far the NIMC asks a learned inverse: the filter's reach, and the domain it sets."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from nimc_toolbox.design import identify_from_data
from nimc_toolbox.design._reach import REACH, filter_reach, loop_filter
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.filters import design_filter, settling_time

from .test_closed_loop_data import closed_loop_log


def test_reach_of_a_first_order_filter_is_its_pole_times_the_step():
    F = design_filter(6.0, order=1)  # a / (s + a)
    a = float(np.squeeze(F.den[0][0])[1])
    np.testing.assert_allclose(filter_reach(F, 1, 1.5), [1.5, 1.5 * a], rtol=1e-4)


def test_reach_of_a_second_order_filter_against_its_closed_form():
    zeta, wn = 0.6, 3.0
    F = design_filter(4 / (zeta * wn), zeta)
    wn = float(np.sqrt(np.squeeze(F.den[0][0])[2]))
    zeta = float(np.squeeze(F.den[0][0])[1]) / (2 * wn)
    wd = wn * np.sqrt(1 - zeta**2)
    overshoot = np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2))
    t1 = np.arctan2(np.sqrt(1 - zeta**2), zeta) / wd  # peak of the impulse response
    v1 = wn / np.sqrt(1 - zeta**2) * np.exp(-zeta * wn * t1) * np.sin(wd * t1)
    S = 0.02
    got = filter_reach(F, 2, S)
    np.testing.assert_allclose(got, S * np.array([1 + overshoot, v1, wn**2]), rtol=1e-4)


def test_loop_filter_keeps_the_plant_order_and_the_settling_time():
    F4 = design_filter(4.0, 0.9, order=4)
    (F3,) = loop_filter(F4, 3)
    assert len(np.squeeze(F3.den[0][0])) == 4
    assert settling_time(F3) == pytest.approx(settling_time(F4), rel=1e-3)
    F2 = design_filter(2.0, 0.9)
    assert loop_filter(F2, 2)[0] is F2


def test_filter_reach_refuses_what_it_cannot_bound():
    F = design_filter(2.0, 0.9)
    with pytest.raises(InvalidParameterError, match="relative degree is 2, below order 3"):
        filter_reach(F, 3, 1.0)
    with pytest.raises(InvalidParameterError, match="span must be"):
        filter_reach(F, 2, -1.0)


def _exact_u(y: float, dy: float) -> float:
    """The order-1 plant of closed_loop_log: y' = -y - 0.3 sin y + u (1 + 0.2 tanh u)."""
    return brentq(lambda v: v * (1 + 0.2 * np.tanh(v)) - (dy + y + 0.3 * np.sin(y)), -50, 50)


def test_the_inverse_follows_the_trend_where_the_filter_asks_beyond_the_log():
    data = closed_loop_log(1)
    F = design_filter(2.0, order=1)
    res = identify_from_data(data, F, order=1, n_mf=3, closed_loop=True)
    top = float(np.abs(res.features[:, 0, 1]).max())
    peak = REACH * filter_reach(F, 1, float(np.ptp(res.features[: res.n_train, 0, 0])))[1]
    rng = res.inverse.models[0].input_range_
    assert rng[1, 0] <= -peak * (1 - 1e-9) and rng[1, 1] >= peak * (1 - 1e-9)
    assert peak > 3 * top  # the log's derivatives are well inside what the filter asks
    for y, dy in ((0.0, 2 * top), (0.5, -2 * top), (0.0, 4 * top), (1.0, 4 * top)):
        u = float(res.inverse(np.array([[y, dy]]))[0])
        # the data's range alone gave 1.46 for 2.52 and -1.86 for -2.96 (flat); the
        # wide domain without the ridge 1.34 for 5.0 at (0, 4 top) (rules left empty)
        assert u == pytest.approx(_exact_u(y, dy), abs=0.3 * abs(dy))
    old = identify_from_data(data, F, order=1, n_mf=3, closed_loop=True, reach=None, ridge=None)
    far = float(old.inverse(np.array([[0.0, 2 * top]]))[0])
    assert abs(far - _exact_u(0.0, 2 * top)) > 0.3 * 2 * top  # the old domain, as measured


def test_reach_is_checked():
    data = closed_loop_log(1, n=600)
    with pytest.raises(InvalidParameterError, match="reach must be a number > 0 or None"):
        identify_from_data(data, design_filter(2.0, order=1), order=1, reach=-1.0)
