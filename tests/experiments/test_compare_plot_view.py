"""A comparison's output panel shows y_d over the whole horizon, whoever stopped first.

A user trial: the exact NIMC's run diverged at 0.72 min, it was the first row, so y_d was
drawn only up to there and the y-axis fitted to that short stretch: every other trace ran
off the plot.
"""

import dataclasses

import matplotlib.pyplot as plt
import numpy as np

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.experiments import Comparison
from nimc_toolbox.filters import design_filter
from nimc_toolbox.references import square

from ..own_plants import readme_tank


def test_the_panel_follows_the_longest_run_not_the_first():
    P, F = readme_tank(), design_filter(2.0, order=1)
    full = simulate(P, NIMC(F, ExactInverse(P)), square(0.8, 1.6, 10.0), 0.01, 10.0)
    cut = 50  # stopped at 0.5 s, before y_d had moved much
    short = dataclasses.replace(
        full, t=full.t[:cut], y=full.y[:cut], y_d=full.y_d[:cut], r=full.r[:cut], u=full.u[:cut]
    )
    runs = {("nominal", "exact"): short, ("nominal", "fuzzy"): full}
    comp = Comparison(rows=(), runs=runs, plant_name="tank", drift={}, settings={}, design={},
                      seconds=0.0)  # fmt: skip
    fig = comp.plot("nominal")
    ax_y = fig.axes[0]
    lo, hi = ax_y.get_ylim()
    dashed = ax_y.lines[0]  # y_d
    plt.close(fig)
    assert len(dashed.get_xdata()) == len(full.t)  # y_d over the whole horizon
    assert lo <= full.y_d[:, 0].min() and hi >= full.y_d[:, 0].max()
    assert lo <= np.nanmin(full.y[:, 0]) and hi >= np.nanmax(full.y[:, 0])
