"""A sweep of a plant in its own scales: near 500 m, in hours, through a one-sided pump."""

import dataclasses

import matplotlib.pyplot as plt
import pytest

from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.experiments import plant_controllers, plot_sweep, sweep
from nimc_toolbox.experiments.sweeps._report import controller_summary, report_markdown
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square


def reservoir(k: float = 0.5) -> Plant:
    """h' = -k (h - h0) / 10 + u: a level near 500 m, time in hours, inflow u >= 0."""
    return Plant(
        lambda d, u, p: d[1] + p.k * (d[0] - p.h0) / 10.0 - u,
        order=1,
        outputs=["h"],
        inputs=["q"],
        parameters={"k": k, "h0": 450.0},
        operating_range=[(490.0, 510.0)],
        input_range=[(0.0, 20.0)],
        time_unit="h",
    )


def test_a_sweep_far_from_the_origin_runs_in_the_plants_scales(tmp_path):
    P, F = reservoir(), design_filter(5.0, order=1)
    factories = plant_controllers(P, F, ("exact",), u_limit="0:8")
    res = sweep(
        P, factories, {"k": [0.4, 0.6], "h0": [450.0]}, square(495.0, 505.0, 20.0), dt=0.1,
        t_final=20.0, client="serial", progress=False,
    )  # fmt: skip
    t = res.table
    # the old default |y| <= 1.5 stopped every run at the first sample (y = 492.5)
    assert not t["diverged"].any() and res.settings.bound is None
    assert t["verdict"].isin(["tracking", "saturated"]).all()
    # the one-sided limit reached every run's controller: q never above 8
    assert 0 < t["u_peak_q"].max() <= 8.0 + 1e-12
    text = report_markdown(res)
    assert "dt = 0.1 h over 20 h" in text and "spans of its operating range" in text
    assert res.time_unit == "h"
    # the map counts what the report counts: a run that left its region is not stable
    gone = res.table.copy()
    gone.loc[0, "verdict"] = "left_region"
    shown = dataclasses.replace(res, table=gone)
    (summary,) = controller_summary(shown)
    fig = plot_sweep(shown)
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    plt.close(fig)
    assert summary["stable"] == 1 and titles == ["exact: stable 1/2"]
    assert "0.1 h" in fig._suptitle.get_text()


def test_plant_controllers_refuses_a_bad_u_limit():
    with pytest.raises(InvalidParameterError, match="u_limit '8:0': write LOW:HIGH"):
        plant_controllers(reservoir(), design_filter(5.0, order=1), ("exact",), u_limit="8:0")


def test_a_sweep_says_where_an_input_left_the_plants_input_range():
    """Without a u_limit the exact inverse commands a negative inflow on the way down."""
    P, F = reservoir(), design_filter(5.0, order=1)
    ref = square(495.0, 505.0, 20.0)
    kw = {"dt": 0.1, "t_final": 20.0, "client": "serial", "progress": False}
    free = sweep(P, plant_controllers(P, F, ("exact",)), {"k": [0.4]}, ref, **kw)
    (row,) = free.table.to_dict("records")
    # measured: q below 0 at 9 % of the samples, by up to 7.25 (m/h)
    assert 0.05 < row["outside_range_q"] < 0.2 and 5.0 < row["outside_excess_q"] < 10.0
    assert row["verdict"] == "tracking"  # the output alone would not say it
    (summary,) = controller_summary(free)
    assert summary["outside_input"] == 1 and summary["tracking"] == 1
    assert "| exact | 1/1 | 1 | 0 |" in report_markdown(free)
    assert summary["outside_share_max"] == pytest.approx(row["outside_range_q"])
    text = report_markdown(free)
    assert (
        f"exact: 1 of its 1 stable runs commanded an input outside the plant's input_range "
        f"(at up to {row['outside_range_q']:.1%} of the samples)" in text
    )
    held = sweep(P, plant_controllers(P, F, ("exact",), u_limit="0:20"), {"k": [0.4]}, ref, **kw)
    assert held.table["outside_range_q"].tolist() == [0.0]
    assert "input_range" not in report_markdown(held)
