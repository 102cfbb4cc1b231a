"""Robustness map of the inverted pendulum
=======================================

Robustness map of the inverted pendulum: where does each controller keep the pole up?

The controllers of ``nimc reproduce`` (the exact-inverse NIMC, the fuzzy NIMC, the
adaptive fuzzy NIMC and the tuned PID-FLC), all designed on the Table 4.1 plant
(m = 0.1 kg, M = 1 kg), run on an n x n log-spaced grid of pole mass m and cart mass M
(the realistic setting: robust formulation, zero-order hold, cvodes). The fuzzy inverse
is identified once, here, and shipped to the Dask workers with the other controllers.
A run has diverged when ``|theta|`` leaves 1.5 rad (the pole has fallen).

Run: ``python examples/sweep_inverted_pendulum.py --out sweep_ip --figure map.png``
(a 20 x 20 map: 1600 runs; interrupted, the same command resumes it). With
``NIMC_EXAMPLES_QUICK=1`` (the documentation build sets it) the default map is 4 x 4,
run serially in this process: the same code on a coarser grid.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

import numpy as np

from nimc_toolbox.experiments import KINDS, plant_spec, registered_controllers, sweep
from nimc_toolbox.experiments.sweeps._report import findings, report_markdown

M_POLE = (0.05, 5.0)
"""The pole mass range (kg), log-spaced: Table 4.1's 0.1 to beyond Table 4.3's 3."""
M_CART = (0.2, 50.0)
"""The cart mass range (kg), log-spaced: around Table 4.1's 1 to beyond Table 4.3's 10."""


def main(
    plot: bool = True,
    n: int = 20,
    *,
    t_final: float = 10.0,
    dt: float = 0.01,
    client: Any = None,
    workers: int | None = None,
    out: str | None = None,
    figure: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Map the (m, M) plane; returns the counts the text of the map is made of.

    Parameters
    ----------
    plot : bool, default True
        Draw the map (saved to ``figure`` if given, else shown).
    n : int, default 20
        Grid points per axis (n x n points, 4 controllers each).
    t_final, dt : float
        Horizon (one period of the square-wave reference) and sampling period (s).
    client : None, "serial", str or distributed.Client
        Where the runs go (:func:`~nimc_toolbox.experiments.sweep`).
    workers : int, optional
        Worker processes of the local cluster.
    out : str, optional
        Output folder (parts, results, report); the sweep resumes an interrupted one.
    figure : str, optional
        Save the map there.
    progress : bool, default True

    Returns
    -------
    dict
        ``points``, ``runs``, ``seconds`` (wall time of the runs), ``stable`` (controller
        -> stable points), ``adaptive_not_fuzzy`` / ``fuzzy_not_adaptive`` (points
        stable with one and not the other), ``fuzzy_ranges`` / ``adaptive_ranges``
        (m -> the M values with stable runs).
    """
    spec = plant_spec("inverted_pendulum")
    plant = spec.plant(spec.tables[0])
    controllers = registered_controllers("inverted_pendulum", KINDS, progress=print)
    grid = {
        "m": np.geomspace(*M_POLE, n).round(4).tolist(),
        "M": np.geomspace(*M_CART, n).round(4).tolist(),
    }
    result = sweep(
        plant,
        controllers,
        grid,
        "square",
        dt=dt,
        t_final=t_final,
        client=client,
        workers=workers,
        out=out,
        progress=progress,
        figures=plot,
    )
    f = findings(result)
    print(report_markdown(result))
    if plot:
        fig = result.plot(path=figure)
        if figure is None:
            import matplotlib.pyplot as plt

            plt.show()
        else:
            print(f"wrote {figure}")
        del fig
    stable = {r["controller"]: r["stable"] for r in f["summary"]}
    ranges = f["stable_ranges"] or {}
    return {
        "points": n * n,
        "runs": len(result.table),
        "seconds": result.seconds,
        "workers": result.workers,
        "stable": stable,
        "adaptive_not_fuzzy": f["dominance"][("adaptive", "fuzzy")],
        "fuzzy_not_adaptive": f["dominance"][("fuzzy", "adaptive")],
        "fuzzy_ranges": {m: row["fuzzy"] for m, row in ranges.items()},
        "adaptive_ranges": {m: row["adaptive"] for m, row in ranges.items()},
    }


if __name__ == "__main__":
    quick = os.environ.get("NIMC_EXAMPLES_QUICK", "0") not in ("", "0")
    # sphinx-gallery runs the script without its docstring: __doc__ is empty there
    parser = argparse.ArgumentParser(description=(__doc__ or "\n").splitlines()[0])
    parser.add_argument("--n", type=int, default=4 if quick else 20, help="grid points per axis")
    parser.add_argument("--t-final", type=float, default=10.0)
    parser.add_argument("--workers", type=int)
    parser.add_argument("--out", help="output folder (resumable)")
    parser.add_argument("--figure", help="save the map here instead of showing it")
    args = parser.parse_args()
    summary = main(
        n=args.n,
        t_final=args.t_final,
        client="serial" if quick else None,
        workers=args.workers,
        out=args.out,
        figure=args.figure,
        progress=not quick,
    )
    print({k: v for k, v in summary.items() if not k.endswith("ranges")})
