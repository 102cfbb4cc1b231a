"""The run figures' fixed layout: margins in inches, the same look, nothing measured."""

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.experiments.reproduction._figure_layout import (
    RUN_FIGURE_MARGINS,
    Margins,
    fixed_layout,
)


@pytest.mark.parametrize("rows", [3, 5])  # one output (3 rows) and the robot's two (5)
def test_the_grid_sits_at_the_margins_in_inches_whatever_the_rows(rows):
    fig, axes = plt.subplots(rows, 2, figsize=(11, 2.6 * rows))
    m = Margins(left=1.0, right=0.2, bottom=0.5, top=0.8, wgap=1.2, hgap=0.7)
    fixed_layout(fig, m)
    w, h = fig.get_size_inches()
    boxes = np.array([[ax.get_position().bounds for ax in row] for row in axes])  # x0 y0 w h
    assert boxes[0, 0, 0] * w == pytest.approx(m.left)
    assert (1 - boxes[0, 1, 0] - boxes[0, 1, 2]) * w == pytest.approx(m.right)
    assert boxes[-1, 0, 1] * h == pytest.approx(m.bottom)
    assert (1 - boxes[0, 0, 1] - boxes[0, 0, 3]) * h == pytest.approx(m.top)
    gap_w = (boxes[0, 1, 0] - boxes[0, 0, 0] - boxes[0, 0, 2]) * w
    gap_h = (boxes[0, 0, 1] - boxes[1, 0, 1] - boxes[1, 0, 3]) * h
    assert gap_w == pytest.approx(m.wgap) and gap_h == pytest.approx(m.hgap)
    plt.close(fig)


def test_the_run_figure_margins_hold_its_labels_and_draw_no_layout(monkeypatch):
    """The report's run figure shape: every tick label and y label inside the figure and
    clear of the neighbouring axes; tight_layout is never called."""

    def refuse(*args, **kwargs):
        raise AssertionError("tight_layout measured the figure")

    monkeypatch.setattr(matplotlib.figure.Figure, "tight_layout", refuse)
    t = np.linspace(0, 20, 2001)
    fig, axes = plt.subplots(3, 2, figsize=(11, 7.8))
    for ax in axes.ravel()[:-1]:
        ax.plot(t, -0.0075 + 0.0005 * np.sin(t))  # the widest tick labels: "-0.0075"
        ax.set_ylabel("d of theta (rad)")
        ax.set_title("theta: r, $y_d$, y (MSE 5.03e-07)")
    axes[2, 1].plot(t, np.exp(-t))  # the pcf panel: log scale, "10^-9" labels
    axes[2, 1].set_yscale("log")
    for ax in axes.ravel()[-1:]:
        ax.set_ylabel("pcf (-)")
        ax.set_title("pseudo gain (eq 3.35): max 0.0151")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle("realistic setting, Table 4.2, pendulum", fontsize="medium")
    fixed_layout(fig, RUN_FIGURE_MARGINS)
    fig.savefig(io.BytesIO(), format="png")  # draws
    renderer = fig.canvas.get_renderer()
    fw, fh = fig.bbox.width, fig.bbox.height
    for row in axes:
        left, right = row
        for ax in row:
            box = ax.get_tightbbox(renderer)  # labels and ticks included
            assert box.x0 >= 0 and box.y0 >= 0 and box.y1 <= fh and box.x1 <= fw + 1
        # the right axes' y labels clear the left axes' frame
        assert right.yaxis.get_tightbbox(renderer).x0 > left.get_window_extent().x1
    for upper, lower in zip(axes[:-1, 0], axes[1:, 0], strict=True):  # titles clear the row above
        assert lower.title.get_window_extent(renderer).y1 < upper.get_window_extent().y0
    plt.close(fig)


def test_bad_margins_and_a_figure_too_small_are_refused():
    with pytest.raises(InvalidParameterError, match=r"Margins\.left"):
        Margins(left=-1.0)
    fig, _ = plt.subplots(3, 2, figsize=(2, 2))
    with pytest.raises(InvalidParameterError, match="too small"):
        fixed_layout(fig)
    plt.close(fig)
    with pytest.raises(InvalidParameterError, match="grid of axes"):
        fixed_layout(plt.figure())
