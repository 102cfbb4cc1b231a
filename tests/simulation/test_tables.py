"""A run in python-control's conventions: TimeResponseData, combine, plot, pandas."""

import control
import matplotlib
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.simulation._tables import held_inputs

matplotlib.use("Agg")

TAU, GAIN, DT = 40.0, 3.0, 0.5  # a slow first-order lag, y' = (K u - y) / tau


@pytest.fixture(scope="module")
def runs():
    lag = Plant(
        lambda d, u, p: p.tau * d[1] + d[0] - p.K * u,
        order=1,
        outputs=["T"],
        inputs=["P"],
        parameters={"tau": TAU, "K": GAIN},
        operating_range=[(10.0, 30.0)],
        name="lag",
        time_unit="min",
    )
    out = []
    for ts in (150.0, 300.0):
        nimc = NIMC(design_filter(ts, order=1), ExactInverse(lag))
        out.append(simulate(lag, nimc, "square", DT, 600.0, "cvodes"))
    return out


def test_inputs_follow_python_controls_hold_convention(runs):
    res = runs[0]
    tr = res.to_timeresponse()
    assert tr.inputs.shape == tr.outputs.shape == (len(res.t),)  # SISO traces squeeze
    np.testing.assert_array_equal(tr.inputs[:-1], res.u[1:, 0])
    # python-control's zero-order hold of these inputs gives the recorded outputs back
    sampled = control.c2d(control.tf([GAIN], [TAU, 1.0]), DT, "zoh")
    x0 = res.y[0, 0]
    back = control.forced_response(sampled, T=tr.time, U=tr.inputs - x0 / GAIN).outputs + x0
    np.testing.assert_allclose(back, res.y[:, 0], atol=1e-6 * np.ptp(res.y))


def test_combine_plot_and_pandas_work_on_runs(runs):
    combined = control.combine_time_responses([r.to_timeresponse() for r in runs])
    assert combined.ntraces == 2
    assert combined.y.shape == (1, 2, len(runs[0].t))  # (outputs, traces, samples)
    np.testing.assert_array_equal(combined.y[0, 1], runs[1].y[:, 0])
    np.testing.assert_array_equal(combined.u[0, 1, :-1], runs[1].u[1:, 0])
    lines = control.time_response_plot(combined)
    assert lines.lines.size > 0
    table = runs[0].to_timeresponse().to_pandas()
    assert list(table.columns) == ["time", "P", "T"]
    ours = runs[0].to_pandas()
    assert list(ours.columns) == ["time", "P", "T", "T.r", "T.y_d", "T.v", "T.d", "a"]
    np.testing.assert_array_equal(ours[["time", "P", "T"]].to_numpy(), table.to_numpy())
    np.testing.assert_array_equal(ours["T.y_d"], runs[0].y_d[:, 0])


def test_held_inputs_does_not_touch_its_argument():
    u = np.array([[0.0], [1.0], [2.0]])
    np.testing.assert_array_equal(held_inputs(u), [[1.0], [2.0], [2.0]])
    np.testing.assert_array_equal(u, [[0.0], [1.0], [2.0]])


def test_plot_takes_ax_and_labels_time_in_the_plants_unit(runs):
    import matplotlib.pyplot as plt

    from nimc_toolbox.exceptions import InvalidParameterError

    fig, axes = plt.subplots(2, 2)
    assert runs[0].plot(ax=axes, show_a=False) is fig
    assert axes[1, 0].get_xlabel() == "time (min)"
    np.testing.assert_array_equal(axes[0, 0].get_lines()[2].get_ydata(), runs[0].y[:, 0])
    with pytest.raises(InvalidParameterError, match="ax or axes"):
        runs[0].plot(ax=axes, axes=axes)
    plt.close(fig)


def test_plot_layout_false_leaves_the_layout_to_the_caller(runs):
    import matplotlib.pyplot as plt

    fresh = plt.subplots(2, 2)[0]
    default = [ax.get_position().bounds for ax in fresh.axes]
    plt.close(fresh)
    left = runs[0].plot(show_a=False, layout=False)
    assert [ax.get_position().bounds for ax in left.axes] == default  # untouched
    laid = runs[0].plot(show_a=False)
    assert [ax.get_position().bounds for ax in laid.axes] != default  # tight_layout ran
    left.tight_layout()  # the caller's one pass gives what the default gives
    assert [ax.get_position().bounds for ax in left.axes] == [
        ax.get_position().bounds for ax in laid.axes
    ]
    plt.close(left)
    plt.close(laid)
