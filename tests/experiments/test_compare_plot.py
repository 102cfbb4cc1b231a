"""CompareResult.plot: on the caller's axes (ax=), the time axis in the plant's unit."""

import matplotlib
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from nimc_toolbox import compare
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.references import square

from ..own_plants import readme_tank


def _tank():
    return readme_tank(time_unit="h")


@pytest.fixture(scope="module")
def result():
    F = design_filter(2.0, order=1)
    return compare(
        _tank(), F, square(0.8, 1.6, 10.0), t_final=4.0, controllers=("exact",), progress=False
    )


def test_plot_draws_on_the_given_axes_in_the_plants_time_unit(result):
    fig, axes = plt.subplots(2, 1)
    got = result.plot(ax=axes)
    assert got is fig
    assert axes[0].get_lines() and axes[1].get_lines()  # y_d and the run; the input
    assert axes[1].get_xlabel() == "time (h)"
    assert result.plot().axes[-1].get_xlabel() == "time (h)"  # a new figure: the same
    plt.close("all")


def test_plot_refuses_the_wrong_number_of_axes(result):
    _fig, axes = plt.subplots(3, 1)
    with pytest.raises(InvalidParameterError, match="2 q = 2 axes"):
        result.plot(ax=axes)
    plt.close("all")


def test_table_and_report_give_times_in_the_plants_time_unit(result, tmp_path):
    assert result.settings["time_unit"] == "h"
    assert "| settling (h) |" in result.table()
    assert "settling (s)" not in result.table()
    text = result._markdown({})
    assert "dt = 0.01 h, horizon 4.0 h" in text


def test_findings_rank_no_row_whose_input_left_the_plants_input_range(result):
    # the tank's inflow is q >= 0; stepping the level down (at 5 h) faster than it drains
    # takes q < 0, which the exact inverse commands without a u_limit
    tank = result.runs[("nominal", "exact")]  # only for its plant's settings
    assert tank.meta["time_unit"] == "h"
    down = compare(
        _tank(), design_filter(0.5, order=1), square(0.8, 1.6, 10.0), t_final=8.0,
        controllers=("exact",), progress=False,
    )  # fmt: skip
    row = down.row("nominal", "exact")
    assert row.violation_fraction > 0 and row.bounded
    text = " ".join(down.findings())
    assert row.violation_fraction > 0 and row.bounded
    assert "lowest worst-channel MSE" not in text
    assert "every one with its input outside the limits in force" in text
