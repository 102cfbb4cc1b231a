"""Figures of a closed-loop run (Fig. 4.10 style, with what the actuator sees)."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import InvalidParameterError

if TYPE_CHECKING:
    from ._result import SimResult

__all__ = ["one_of_ax", "plot_run", "time_label"]


def one_of_ax(ax: Any, axes: Any) -> Any:
    """``ax``, or ``axes`` (the first release's name); refuses both at once."""
    if ax is not None and axes is not None:
        raise InvalidParameterError("give ax or axes (the same argument), not both")
    return axes if ax is None else ax


def time_label(unit: str | None) -> str:
    """The time axis' label in the plant's time unit (seconds when it has none)."""
    return f"time ({unit or 's'})"


def plot_run(
    res: SimResult,
    *,
    ax: Any = None,
    axes: Any = None,
    show_a: bool | None = None,
    path: str | os.PathLike[str] | None = None,
    dpi: int = 110,
    layout: bool = True,
) -> Any:
    """Per output channel: (a) r, y_d and y, (b) v and y; per input: u and d; then a(t).

    Parameters
    ----------
    res : SimResult
    ax : array of matplotlib Axes, optional
        Shape (rows, 2), rows = 2 q (+ 1 with ``show_a``); default a new figure.
    axes : array of matplotlib Axes, optional
        The first release's name of ``ax`` (give one of the two).
    show_a : bool, optional
        Add a row with a(t) and the pseudo gain (default: when ``a`` varies).
    path : path-like, optional
        Also write the figure there (PNG, PDF, ... by the suffix).
    dpi : int, default 110
        Resolution of the written file.
    layout : bool, default True
        Fit the figure's layout (``tight_layout``); False leaves it to a caller that
        adds to the figure and lays it out once itself (each layout pass measures
        every text of the figure, about as long as drawing it).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    axes = one_of_ax(ax, axes)
    q = res.y.shape[1]
    if show_a is None:
        show_a = bool(np.ptp(res.a) > 0)
    rows = 2 * q + int(show_a)
    if axes is None:
        fig, axes = plt.subplots(rows, 2, figsize=(11, 2.6 * rows), squeeze=False)
    else:
        axes = np.atleast_2d(axes)
        fig = axes[0, 0].figure
    inputs = res.inputs
    for j, name in enumerate(res.outputs):
        ax1, ax2 = axes[2 * j]
        ax1.plot(res.t, res.r[:, j], "-.", color="0.4", label="r")
        ax1.plot(res.t, res.y_d[:, j], "--", color="C1", label="$y_d$")
        ax1.plot(res.t, res.y[:, j], "-", color="C0", label=name)
        ax2.plot(res.t, res.v[:, j], "--", color="C2", label="v")
        ax2.plot(res.t, res.y[:, j], "-", color="C0", label=name)
        ax1.set_title(f"{name}: r, $y_d$, y (MSE {res.mse[j]:.3g})")
        ax2.set_title(f"{name}: filter output v and y")
        ax1.set_ylabel(name)
        ax2.set_ylabel(name)
        ax3, ax4 = axes[2 * j + 1]
        ax3.step(res.t[1:], res.u[1:, j], where="pre", color="C3", label=inputs[j])
        eff = res.metrics()[name]
        ax3.set_title(
            f"input {inputs[j]}: peak {eff['u_peak']:.3g}, rms {eff['u_rms']:.3g}, "
            f"chatter {eff['chatter']:.2f}"
        )
        ax3.set_ylabel(inputs[j])
        ax4.plot(res.t, res.d[:, j], color="C4", label="d")
        ax4.set_title(f"{name}: feedback signal d")
        ax4.set_ylabel(f"d ({name})")
    for panel in axes[: 2 * q].ravel():
        panel.grid(True, alpha=0.3)
        panel.legend(loc="best", fontsize=9)
        if res.diverged and res.t_diverged is not None:
            panel.axvline(res.t_diverged, color="red", ls=":")
    if show_a:
        ax_a, ax_b = axes[2 * q]
        ax_a.plot(res.t, res.a, color="C3")
        ax_a.set_title("feedback gain a(t)")
        ax_a.set_ylabel("a")
        ax_a.grid(True, alpha=0.3)
        if "pcf" in res.signals:
            ax_b.plot(res.t[1:], res.signals["pcf"], color="C4")
            ax_b.set_title("pseudo gain pcf(t) (eq 3.35)")
            ax_b.set_ylabel("pcf")
            ax_b.grid(True, alpha=0.3)
        else:
            ax_b.axis("off")
    for bottom in axes[-1]:
        bottom.set_xlabel(time_label(res.meta.get("time_unit")))
    if layout:
        fig.tight_layout()
    if res.diverged:
        fig.suptitle(
            f"diverged at t = {res.t_diverged:.3g} {res.meta.get('time_unit') or 's'}: "
            f"{res.cause[:90]}",
            color="red",
            fontsize="medium",
        )
        if layout:
            fig.tight_layout(rect=(0, 0, 1, 0.96))
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig
