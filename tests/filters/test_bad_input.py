"""Filters on bad input: typed errors that name the argument, its value and the limit."""

import control
import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError, NonFiniteError, NumericalError
from nimc_toolbox.filters import (
    DiscreteFilter,
    FilterSpec,
    design_filter,
    filter_report,
    overshoot_from_zeta,
    settling_time,
    transfer_functions,
)
from nimc_toolbox.filters import _design as design_module

F = control.tf([8.778], [1, 5.33, 8.778])
BAD = InvalidParameterError
NF = NonFiniteError


@pytest.mark.parametrize("rule", ["dissertation", "exact"])
@pytest.mark.parametrize(
    ("ts", "order", "match"),
    [
        (1e-200, 2, r"ts = 1e-200 s is too short: .* overflow .* ts >= [0-9.e+-]+ s"),
        (1e-100, 3, r"ts = 1e-100 s is too short"),
        (1e200, 2, r"ts = 1e\+200 s is too long: .* underflow .* ts <= [0-9.e+-]+ s"),
        (1e-160, 1, r"ts = 1e-160 s is too short"),
        (1e160, 1, r"ts = 1e\+160 s is too long"),
    ],
)
def test_specs_whose_coefficients_over_or_underflow_are_refused(ts, order, match, rule):
    zeta = None if order == 1 else 0.9
    with pytest.raises(BAD, match=match):
        design_filter(ts, zeta, order=order, rule=rule)


@pytest.mark.parametrize("rule", ["dissertation", "exact"])
def test_the_stated_ts_limits_are_the_real_ones(rule):
    with pytest.raises(BAD) as err:
        design_filter(1e-200, 0.9, rule=rule)
    ts_min = float(str(err.value).split("ts >= ")[1].split(" s")[0])
    F_edge = design_filter(ts_min * 1.01, 0.9, rule=rule)
    coefficients = np.concatenate([np.ravel(F_edge.num[0][0]), np.ravel(F_edge.den[0][0])])
    assert np.isfinite(coefficients).all() and coefficients.max() <= 1e150
    with pytest.raises(BAD, match="too short"):
        design_filter(ts_min * 0.99, 0.9, rule=rule)


def test_extreme_damping_is_refused_naming_zeta():
    with pytest.raises(BAD, match=r"zeta = 1e\+200 gives the filter coefficients beyond"):
        design_filter(1.0, 1e200)
    with pytest.raises(BAD, match=r"zeta = 1e-200 gives the filter coefficients beyond"):
        design_filter(1.0, 1e-200, rule="dissertation")
    F3 = design_filter(1.0, 1e6, order=3, rule="dissertation")  # large but representable
    assert np.isfinite(np.ravel(F3.den[0][0])).all()


def test_overshoot_from_zeta_refuses_what_is_not_a_damping_ratio():
    assert overshoot_from_zeta(0.0) == pytest.approx(100.0)
    assert overshoot_from_zeta(2.0) == 0.0
    with pytest.raises(BAD, match=r"zeta must be >= 0, got -1.0"):
        overshoot_from_zeta(-1)
    with pytest.raises(NF, match="zeta must be finite"):
        overshoot_from_zeta(np.nan)
    with pytest.raises(BAD, match=r"zeta must be a real number, got True \(a bool\)"):
        overshoot_from_zeta(True)
    with pytest.raises(BAD, match=r"zeta must be a real number, got '0.5' \(str\)"):
        overshoot_from_zeta("0.5")


@pytest.mark.parametrize(
    ("kwargs", "err", "match"),
    [
        ({"ts": True}, BAD, r"ts must be a real number, got True \(a bool\)"),
        ({"ts": "1.5"}, BAD, r"ts must be a real number, got '1.5' \(str\)"),
        ({"ts": np.inf}, NF, "ts must be finite"),
        ({"ts": -1.0}, BAD, "ts must be > 0, got -1.0"),
        ({"zeta": True}, BAD, "zeta must be a real number"),
        ({"zeta": "0.9"}, BAD, "zeta must be a real number"),
        ({"zeta": np.nan}, NF, "zeta must be finite"),
        ({"zeta": -0.5}, BAD, "zeta must be > 0"),
        ({"zeta": None, "overshoot": True}, BAD, "overshoot must be a real number"),
        ({"zeta": None, "overshoot": "5"}, BAD, "overshoot must be a real number"),
        ({"zeta": None, "overshoot": np.nan}, NF, "overshoot must be finite"),
        ({"order": True}, BAD, "order must be an integer"),
        ({"order": 2.0}, BAD, "order must be an integer"),
        ({"order": "2"}, BAD, "order must be an integer"),
        ({"rule": True}, BAD, "rule must be one of"),
        ({"rule": 4}, BAD, r"rule must be one of \['exact', 'dissertation'\]"),
    ],
)
def test_design_filter_names_the_bad_argument(kwargs, err, match):
    args = {"ts": 1.5, "zeta": 0.9, **kwargs}
    with pytest.raises(err, match=match):
        design_filter(**args)


@pytest.mark.parametrize(
    ("kwargs", "err", "match"),
    [
        ({"ts": True}, BAD, "ts must be a real number"),
        ({"ts": -1.0}, BAD, "ts must be > 0"),
        ({"ts": np.nan}, NF, "ts must be finite"),
        ({"zeta": "0.9"}, BAD, "zeta must be a real number"),
        ({"zeta": -0.1}, BAD, "zeta must be > 0"),
        ({"overshoot": 120.0}, BAD, r"overshoot must lie in \[0, 100\)"),
        ({"overshoot": False}, BAD, "overshoot must be a real number"),
        ({"n_grid": True}, BAD, "n_grid must be an integer"),
        ({"n_grid": 5}, BAD, "n_grid must be an integer >= 101"),
    ],
)
def test_filter_report_names_the_bad_argument(kwargs, err, match):
    with pytest.raises(err, match=match):
        filter_report(F, **kwargs)


def test_filter_report_and_settling_time_need_a_stable_siso_system():
    with pytest.raises(BAD, match=r"system must be a control\.TransferFunction"):
        filter_report([8.778, 5.33])
    with pytest.raises(BAD, match="continuous-time SISO"):
        filter_report(control.c2d(F, 0.01))
    with pytest.raises(BAD, match=r"sys must be a control\.TransferFunction or StateSpace"):
        settling_time("F")
    with pytest.raises(BAD, match="band must lie in"):
        settling_time(F, band=1.5)
    with pytest.raises(BAD, match="non-zero DC gain"):
        settling_time(control.tf([1, 0], [1, 2, 1]))


def test_a_response_that_never_settles_on_the_grid_is_a_numerical_error(monkeypatch):
    real = control.step_response

    def drifting(sys, T):
        resp = real(sys, T=T)
        return type("R", (), {"outputs": np.asarray(resp.outputs) + 0.5})()

    monkeypatch.setattr(design_module.control, "step_response", drifting)
    with pytest.raises(NumericalError, match="does not settle within the simulated"):
        settling_time(F)


@pytest.mark.parametrize(
    ("dt", "err", "match"),
    [
        (True, BAD, r"dt must be a real number, got True \(a bool\)"),
        ("0.01", BAD, r"dt must be a real number, got '0.01' \(str\)"),
        (np.nan, NF, "dt must be finite"),
        (np.inf, NF, "dt must be finite"),
        (-0.01, BAD, "dt must be > 0"),
    ],
)
def test_discrete_filter_names_a_bad_dt(dt, err, match):
    with pytest.raises(err, match=match):
        DiscreteFilter(F, dt)


def test_discrete_filter_flags_and_inputs():
    f = DiscreteFilter(F, 0.01)
    with pytest.raises(BAD, match="from_rest must be True or False, got 1"):
        f.run(np.ones(5), from_rest=1)
    with pytest.raises(BAD, match="e must hold real numbers"):
        f.step(np.array([True]))
    with pytest.raises(BAD, match="method must be one of"):
        DiscreteFilter(F, 0.01, method=True)


def test_transfer_functions_gives_one_per_channel():
    G = control.tf([4.0], [1.0, 4.0])
    assert transfer_functions(F, 3) == [F, F, F]
    assert transfer_functions([F, G], 2) == [F, G]
    assert transfer_functions((G,), 1) == [G]
    with pytest.raises(BAD, match="filter has 1 channels for 2 plant outputs"):
        transfer_functions([F], 2)
    with pytest.raises(BAD, match=r"filter must be a control\.TransferFunction, one per output"):
        transfer_functions("F", 1)
    with pytest.raises(BAD, match="got DiscreteFilter"):
        transfer_functions(DiscreteFilter(F, 0.01), 1)
    with pytest.raises(BAD, match="n_channels must be an integer >= 1"):
        transfer_functions(F, True)


def test_filter_spec_names_the_three_accepted_forms():
    text = str(FilterSpec)
    assert "TransferFunction" in text and "Sequence" in text and "DiscreteFilter" in text
