"""compare's filter text: the settling time filter_report gives, without its step response."""

import control
import pytest

from nimc_toolbox.experiments.comparison._text import filter_text
from nimc_toolbox.filters import design_filter, filter_report


@pytest.mark.parametrize(
    ("spec", "unit"),
    [((2.0, None, 1), "s"), ((6.0, None, 1), "h"), ((0.05, 0.9, 2), "ms"), ((3.0, 0.6, 2), "h")],
)
def test_the_filter_text_is_the_reports_settling_time(spec, unit):
    ts, zeta, order = spec
    F = design_filter(ts, order=1) if order == 1 else design_filter(ts, zeta)
    rep = filter_report(F, time_unit=unit)
    text = filter_text(F, unit)
    assert text.endswith(f" (settles in {rep.settling_time:.3g} {rep.time_unit})")
    assert text.startswith("[")


def test_a_filter_the_report_refuses_keeps_its_coefficients():
    unstable = control.tf([1.0], [1.0, -1.0])
    assert filter_text(unstable) == "[1.0]/[1.0, -1.0]"
    assert filter_text(design_filter(2.0, order=1), " \n") == "[1.956012]/[1.0, 1.956012]"
    assert filter_text("F") == "'F'"
