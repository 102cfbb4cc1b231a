"""A fixed layout for the report's grid figures: margins and gaps in inches, no measuring.

``Figure.tight_layout`` measures every text of the figure (tick labels, titles, the
legend's entries), which costs about as much as drawing it; the run figures of
``nimc reproduce`` are drawn once and laid out the same way each time (the same
labels, titles and legends in the same places), so their margins can be fixed.
:func:`fixed_layout` places a grid of axes from margins and gaps given in inches,
whatever the number of rows: the values of :data:`RUN_FIGURE_MARGINS` are what
``tight_layout(rect=(0, 0, 1, 0.97))`` chose on the report's run figures (measured:
left 0.88 in, right 0.15 in, bottom 0.59 in, top 0.89 in, gaps 0.60 in between rows
and 0.79-1.06 in between columns), widened a little where the tick labels of a plant
of other scales could be wider.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ...exceptions import InvalidParameterError

__all__ = ["RUN_FIGURE_MARGINS", "Margins", "fixed_layout"]


@dataclass(frozen=True)
class Margins:
    """Margins of a figure and gaps between its axes, in inches (all >= 0).

    Attributes
    ----------
    left, right, bottom, top : float
        From the figure's edges to the grid of axes (``top`` holds the titles).
    wgap, hgap : float
        Between two columns / two rows of axes (their tick labels, titles, x labels).
    """

    left: float = 0.95
    right: float = 0.15
    bottom: float = 0.6
    top: float = 0.9
    wgap: float = 1.1
    hgap: float = 0.6

    def __post_init__(self) -> None:
        for name in ("left", "right", "bottom", "top", "wgap", "hgap"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v >= 0):
                raise InvalidParameterError(f"Margins.{name} must be a number >= 0, got {v!r}")


RUN_FIGURE_MARGINS = Margins()
"""The run figures' margins (module docstring)."""


def fixed_layout(fig: Any, margins: Margins = RUN_FIGURE_MARGINS) -> dict[str, float]:
    """Place ``fig``'s grid of axes by ``margins`` (``subplots_adjust``); nothing is measured.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        Its axes on one grid (``plt.subplots(rows, cols)``).
    margins : Margins, default :data:`RUN_FIGURE_MARGINS`

    Returns
    -------
    dict of str to float
        The ``subplots_adjust`` arguments applied (fractions of the figure).

    Raises
    ------
    InvalidParameterError
        If the figure has no gridded axes, or is too small for the margins.
    """
    spec = next((ax.get_subplotspec() for ax in fig.axes if ax.get_subplotspec()), None)
    if spec is None:
        raise InvalidParameterError("fig must hold a grid of axes (plt.subplots), got none")
    rows, cols = spec.get_gridspec().get_geometry()
    w, h = fig.get_size_inches()
    m = margins
    ax_w = (w - m.left - m.right - (cols - 1) * m.wgap) / cols
    ax_h = (h - m.bottom - m.top - (rows - 1) * m.hgap) / rows
    if ax_w <= 0 or ax_h <= 0:
        raise InvalidParameterError(
            f"fig of {w:g} x {h:g} in is too small for {rows} x {cols} axes with margins "
            f"{m}, got axes of {ax_w:.3g} x {ax_h:.3g} in"
        )
    params = {
        "left": m.left / w,
        "right": 1.0 - m.right / w,
        "bottom": m.bottom / h,
        "top": 1.0 - m.top / h,
        "wspace": m.wgap / ax_w,
        "hspace": m.hgap / ax_h,
    }
    fig.subplots_adjust(**params)
    return params
