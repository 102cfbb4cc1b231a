"""Fuzzy NIMC with and without the adaptive strategy (Tables 4.1-4.3)
==================================================================

The fuzzy NIMC with and without the adaptive strategy on Tables 4.1-4.3 (chapter 4).

Identifies a fuzzy inverse on each Table 4.1 plant (the package's default recipe), then
runs it non-adaptive and adaptive (the default ``Adaptation()``) on the Table 4.2 and
4.3 plants, in the dissertation setting (eq 3.26 on its backward-difference
discretisation) and the realistic one (robust formulation under cvodes). A run
"diverges" when ``|y|`` leaves 1.5.
This regenerates the table in the README (about 3 minutes for all plants). The figure
shows the Table 4.3 runs of each plant against y_d, without and with adaptation.

Run: ``python examples/adaptive_tables.py``. With ``NIMC_EXAMPLES_QUICK=1`` (the
documentation build sets it) it runs the pendulum only.
"""

from __future__ import annotations

import copy
import os
import warnings

from nimc_toolbox import simulate
from nimc_toolbox.controllers import (
    NIMC,
    Adaptation,
    seed_robot_structure,
)
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.exceptions import RLSWindupWarning
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant

SETTINGS = {
    "dissertation": ("dissertation", "backward_difference"),
    "realistic": ("robust", "cvodes"),
}
PLANTS = ["inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot"]


def _fmt(res) -> str:
    return f"diverged at {res.t_diverged:.2f} s" if res.diverged else f"{res.mse.max():.2g}"


def main(plot: bool = False, plants: list[str] | None = None) -> dict[str, str]:
    runs: dict = {}  # (setting, plant) -> the Table 4.3 runs, fixed and adaptive
    with warnings.catch_warnings():  # the RLS wind-up guard may warn in adaptive runs
        warnings.simplefilter("ignore", RLSWindupWarning)
        out = _tables(plants, runs)
    if plot:
        _plot(runs)
    return out


def _plot(runs: dict) -> None:
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(name for _, name in runs))
    fig, axes = plt.subplots(
        len(SETTINGS), len(names), figsize=(4.5 * len(names), 5.5), squeeze=False
    )
    for i, setting in enumerate(SETTINGS):
        for j, name in enumerate(names):
            ax = axes[i, j]
            fixed, adaptive = runs[setting, name]
            ax.plot(adaptive.t, adaptive.y_d[:, 0], "k--", lw=1, label="y_d")
            ax.plot(fixed.t, fixed.y[:, 0], ":", label="fixed: " + _fmt(fixed))
            ax.plot(adaptive.t, adaptive.y[:, 0], label="adaptive: " + _fmt(adaptive))
            ax.set_title(f"{name}, Table 4.3, {setting}", fontsize=9)
            ax.set_xlabel("t (s)")
            ax.set_ylabel(adaptive.outputs[0])
            ax.set_ylim(-1.6, 1.6)
            ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    plt.show()


def _tables(plants: list[str] | None, runs: dict) -> dict[str, str]:
    out = {}
    for setting, (form, integ) in SETTINGS.items():
        for name in plants or PLANTS:
            robot = name == "cylindrical_robot"
            F = design_filter(4 / (0.9 * 4.5) if robot else 1.5, 0.9, rule="dissertation")
            ident = identify(
                seed_plant(name),
                F,
                IdentificationRecipe(formulation=form, integrator=integ),
                structure=seed_robot_structure() if robot else None,
            )
            for table in ("4.1", "4.2", "4.3"):
                row = []
                for adaptation in (None, Adaptation()):
                    c = NIMC(
                        F, copy.deepcopy(ident.inverse), formulation=form, adaptation=adaptation
                    )
                    res = simulate(
                        seed_plant(name, table), c, "square", 0.01, 20.0, integ, bound=1.5
                    )
                    row.append(_fmt(res))
                    if table == "4.3":
                        runs.setdefault((setting, name), []).append(res)
                out[f"{setting} {name} {table}"] = " -> ".join(row)
                print(f"{setting:9s} {name:18s} Table {table}: fixed {row[0]:>22s}", end="")
                print(f"   adaptive {row[1]}")
    return out


if __name__ == "__main__":
    quick = os.environ.get("NIMC_EXAMPLES_QUICK", "0") not in ("", "0")
    main(plot=True, plants=["pendulum"] if quick else None)
