"""Every time a command prints or plots is in the plant's unit (a tank in hours says h)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest

from nimc_toolbox.cli import main
from nimc_toolbox.design import IdentificationData, identify_from_data
from nimc_toolbox.exceptions import DataQualityError, InvalidParameterError
from nimc_toolbox.filters import design_filter, filter_report


def test_filter_report_in_the_given_unit():
    rep = filter_report(design_filter(2.0, 0.9), 2.0, 0.9, time_unit="h")
    text = str(rep)
    assert "2 h" in text and " s\n" not in text and not text.rstrip().endswith(" s")
    ax = rep.plot() if hasattr(rep, "plot") else None
    if ax is not None:
        axis = ax if hasattr(ax, "get_xlabel") else ax.axes[0]
        assert axis.get_xlabel() == "time (h)"
    plt.close("all")
    assert "2 s" in str(filter_report(design_filter(2.0, 0.9), 2.0, 0.9))  # default s
    with pytest.raises(InvalidParameterError, match="time_unit"):
        filter_report(design_filter(2.0, 0.9), 2.0, 0.9, time_unit="")


def test_nimc_filter_and_identify_take_a_time_unit(tmp_path, capsys):
    assert main(["filter", "--ts", "2", "--time-unit", "h", "--dt", "0.01"]) == 0
    out = capsys.readouterr().out
    assert "2 % settling time            2 h" in out and "dt = 0.01 h" in out
    t = np.arange(400) * 0.5  # hours
    u = np.sign(np.sin(t / 7.0))
    y = np.zeros_like(t)
    for k in range(1, len(t)):
        y[k] = y[k - 1] + (1 - np.exp(-0.5 / 5.0)) * (u[k] - y[k - 1])
    np.savetxt(tmp_path / "log.csv", np.column_stack([t, u, y]), delimiter=",",
               header="t,u,y", comments="")  # fmt: skip
    rc = main(["identify", str(tmp_path / "log.csv"), "--time-unit", "h", "--filter-ts", "20",
               "--order", "1", "--out", str(tmp_path / "i.npz")])  # fmt: skip
    captured = capsys.readouterr()
    assert "dt=0.5 h, span 199.5 h" in captured.out + captured.err
    assert rc in (0, 2)  # a flat output is refused or fitted: the unit is what is tested


def test_an_open_loop_refusal_names_the_closed_loop_option():
    # a log whose input moves at every sample (a controller seeing a noisy sensor)
    rng = np.random.default_rng(0)
    n, dt = 600, 0.05
    u = 0.5 + 0.2 * rng.standard_normal(n)
    y = np.zeros(n)
    for k in range(1, n):
        y[k] = y[k - 1] + dt * (-y[k - 1] + u[k])
    data = IdentificationData(np.arange(n) * dt, u[:, None], y[:, None])
    with pytest.raises(DataQualityError, match="closed_loop=True"):
        identify_from_data(data, design_filter(2.0, 0.9), order=1)
