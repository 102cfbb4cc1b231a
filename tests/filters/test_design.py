import control
import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError, NonFiniteError
from nimc_toolbox.filters import (
    design_filter,
    filter_report,
    overshoot_from_zeta,
    settling_time,
    zeta_from_overshoot,
)


def coeffs(F):
    return np.ravel(F.num[0][0]), np.ravel(F.den[0][0])


def measured_settling(F, horizon):
    """Independent check: python-control's step_info on a grid of 30,000 steps."""
    t = np.linspace(0.0, horizon, 30_001)
    return control.step_info(F, T=t, SettlingTimeThreshold=0.02)["SettlingTime"]


def test_dissertation_filter_of_eq_4_3():
    num, den = coeffs(design_filter(1.5, 0.9, rule="dissertation"))
    # the dissertation prints 8.778/(s^2 + 5.33 s + 8.778); the rule gives wn^2 = 8.7791 and
    # 2 zeta wn = 5.3333, which it prints to three digits
    np.testing.assert_allclose(den[[0, 2]], [1.0, 8.778], rtol=2e-4)
    np.testing.assert_allclose(den[1], 5.33, rtol=1e-3)
    np.testing.assert_allclose(num, [8.778], rtol=2e-4)


def test_dissertation_robot_filter_of_section_4_4():
    num, den = coeffs(design_filter(4 / (0.9 * 4.5), 0.9, rule="dissertation"))
    np.testing.assert_allclose(den, [1.0, 8.1, 20.25], rtol=1e-12)
    np.testing.assert_allclose(num, [20.25], rtol=1e-12)


def test_dissertation_rule_misses_its_own_spec():
    F = design_filter(1.5, 0.9, rule="dissertation")
    ts = measured_settling(F, 4.0)
    assert ts == pytest.approx(1.586, abs=1e-3)  # 5.7 % late
    assert not filter_report(F, 1.5, 0.9).meets_spec


@pytest.mark.parametrize("zeta", [0.5, 0.7, 0.9, 1.0, 1.5])
@pytest.mark.parametrize("ts", [0.4, 1.5, 6.0])
def test_exact_rule_meets_ts_within_half_a_percent(ts, zeta):
    F = design_filter(ts, zeta)
    assert measured_settling(F, 3.0 * ts) == pytest.approx(ts, rel=5e-3)
    assert filter_report(F, ts, zeta).meets_spec


@pytest.mark.parametrize("order", [1, 3, 4])
def test_higher_and_first_order_filters_meet_ts(order):
    zeta = None if order == 1 else 0.8
    F = design_filter(2.0, zeta, order=order)
    assert len(coeffs(F)[1]) == order + 1
    assert measured_settling(F, 6.0) == pytest.approx(2.0, rel=5e-3)


def test_overshoot_spec_gives_that_overshoot():
    F = design_filter(1.0, overshoot=10.0)
    info = control.step_info(F, T=np.arange(0, 4, 1e-4))
    assert info["Overshoot"] == pytest.approx(10.0, rel=1e-3)
    assert zeta_from_overshoot(overshoot_from_zeta(0.45)) == pytest.approx(0.45, rel=1e-12)
    assert zeta_from_overshoot(0.0) == 1.0


@pytest.mark.parametrize("rule", ["dissertation", "exact"])
@pytest.mark.parametrize("order", [1, 2, 3, 5])
def test_unit_dc_gain(rule, order):
    F = design_filter(1.0, None if order == 1 else 0.9, order=order, rule=rule)
    assert float(np.real(control.dcgain(F))) == pytest.approx(1.0, rel=1e-12)


def test_the_first_releases_rule_name_is_refused():
    """rule="seed" was a deprecated alias before the first release; it is gone."""
    with pytest.raises(InvalidParameterError, match=r"rule.*dissertation"):
        design_filter(1.5, 0.9, rule="seed")


def test_settling_time_refinement_agrees_with_a_fine_grid():
    F = control.tf([4.0], [1.0, 1.2, 4.0])
    t = np.arange(0, 12, 1e-4)
    grid = control.step_info(F, T=t)["SettlingTime"]  # the first sample inside the band
    assert grid - 1e-4 <= settling_time(F) <= grid


@pytest.mark.parametrize(
    ("call", "err", "match"),
    [
        (lambda: design_filter(0.0, 0.9), InvalidParameterError, "ts must be > 0"),
        (lambda: design_filter(np.nan, 0.9), NonFiniteError, "ts must be finite"),
        (lambda: design_filter(1.0, -0.2), InvalidParameterError, "zeta must be > 0"),
        (lambda: design_filter(1.0, np.inf), NonFiniteError, "zeta must be finite"),
        (lambda: design_filter(1.0), InvalidParameterError, "exactly one of zeta"),
        (lambda: design_filter(1.0, 0.9, overshoot=5), InvalidParameterError, "exactly one"),
        (lambda: design_filter(1.0, overshoot=100), InvalidParameterError, r"\[0, 100\)"),
        (lambda: design_filter(1.0, overshoot=-1), InvalidParameterError, r"\[0, 100\)"),
        (lambda: design_filter(1.0, 0.9, order=0), InvalidParameterError, "order must be"),
        (lambda: design_filter(1.0, 0.9, rule="fast"), InvalidParameterError, "rule must be"),
        (lambda: design_filter(1.0, 0.9, order=1), InvalidParameterError, "no damping"),
    ],
)
def test_bad_specs_raise_naming_the_argument(call, err, match):
    with pytest.raises(err, match=match):
        call()


def test_report_lists_spec_and_measurements_and_plots():
    F = design_filter(1.5, 0.9)
    report = filter_report(F, 1.5, 0.9)
    text = str(report)
    assert "meets the spec" in text and "1.5 s" in text
    assert report.overshoot == pytest.approx(overshoot_from_zeta(0.9), rel=1e-3)
    assert report.to_dict()["meets_spec"] is True
    ax = report.plot()
    assert ax.get_xlabel() == "time (s)"
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata()[-1], 1.0, atol=1e-3)


@pytest.mark.parametrize("order", [1, 2, 3, 4])
@pytest.mark.parametrize("scale", [3600.0 * 1000.0, 3600.0, 1e-3, 1e-6])
def test_the_settling_time_is_the_same_filter_in_any_time_unit(order, scale):
    """A filter of 2 h written in seconds (ts = 7.2e6 s: coefficients ~1e-24 at order 4)
    failed with NumericalError (trial 11); its settling time scales with the unit."""
    zeta = None if order == 1 else 0.9
    unit = settling_time(design_filter(2.0, zeta, order=order))
    assert settling_time(design_filter(2.0 * scale, zeta, order=order)) == pytest.approx(
        unit * scale, rel=1e-9
    )
