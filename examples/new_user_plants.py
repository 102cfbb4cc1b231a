"""Three plants far from the dissertation's scales, with compare's defaults
========================================================================

A first-order plant in hours whose input enters as u + 0.5 u^3, a second-order plant
whose input passes through 0.5 tanh(u) with ``|u| <= 2.5``, and an SI plant whose output
lives in [5, 15] mm sampled at 1 ms. Each has an ``operating_range`` and an
``input_range`` and nothing else: the identification takes its region, hold times,
samples and validation from them and from the filter's settling time, and the adaptive
strategy its thresholds (docs/identification.md). Prints the normalised MSE
(MSE / span^2) of the exact, fuzzy, supervised adaptive and literal adaptive NIMC on the
nominal and the drifted plant, and plots the drifted runs. About 2-4 minutes per plant
on a shared 2-core machine; with ``NIMC_EXAMPLES_QUICK=1`` (the documentation build sets
it) only the plant in hours runs.
"""

from __future__ import annotations

import os
import warnings

import casadi as ca
import numpy as np

from nimc_toolbox import compare
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square


def hours() -> dict:
    """y' = -k y + g (u + 0.5 u^3), time in hours (filter ts 0.1 h, dt 0.001 h)."""
    plant = Plant(
        lambda d, u, p: d[1] + p.k * d[0] - p.g * (u + 0.5 * u**3),
        order=1,
        outputs=["T"],
        inputs=["q"],
        parameters={"k": 20.0, "g": 10.0},
        operating_range=[(0.2, 0.8)],
        input_range=[(-3.0, 3.0)],
        name="hours",
    )
    return {
        "plant": plant,
        "filter": design_filter(0.1, order=1),
        "reference": square(0.2, 0.8, 0.4),
        "dt": 1e-3,
        "t_final": 1.6,
        "drift": {"k": 26.0, "g": 8.0},
    }


def saturating() -> dict:
    """y'' + 2 z w y' + w^2 y = w^2 b tanh(u), |u| <= 2.5 (ts 3 s, dt 0.01 s)."""
    plant = Plant(
        lambda d, u, p: d[2] + 2 * p.z * p.w * d[1] + p.w**2 * d[0] - p.w**2 * p.b * ca.tanh(u),
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={"w": 2.0, "z": 0.3, "b": 0.5},
        operating_range=[(-0.4, 0.4)],
        input_range=[(-2.5, 2.5)],
        name="saturating",
    )
    return {
        "plant": plant,
        "filter": design_filter(3.0, 0.9),
        "reference": square(-0.38, 0.38, 12.0),
        "dt": 0.01,
        "t_final": 36.0,
        "drift": {"b": 0.42, "z": 0.2},
    }


def si_small() -> dict:
    """m x'' + c x' + k x + k3 x^3 = F, x in [5, 15] mm, F in [0, 2] N (ts 0.2 s, dt 1 ms)."""
    plant = Plant(
        lambda d, u, p: p.m * d[2] + p.c * d[1] + p.k * d[0] + p.k3 * d[0] ** 3 - u,
        order=2,
        outputs=["x"],
        inputs=["F"],
        parameters={"m": 0.05, "c": 0.2, "k": 20.0, "k3": 5.0e4},
        operating_range=[(0.005, 0.015)],
        input_range=[(0.0, 2.0)],
        name="si_small",
    )
    return {
        "plant": plant,
        "filter": design_filter(0.2, 0.9),
        "reference": square(0.005, 0.015, 0.8),
        "dt": 1e-3,
        "t_final": 3.2,
        "drift": {"m": 0.065, "c": 0.15},
    }


PLANTS = {"hours": hours, "saturating": saturating, "si_small": si_small}
CONTROLLERS = ("exact", "fuzzy", "adaptive", "literal")


def run(name: str) -> dict:
    """compare(...) with its defaults on one plant; normalised MSE per (plant, controller)."""
    cfg = PLANTS[name]()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = compare(
            cfg["plant"],
            cfg["filter"],
            cfg["reference"],
            drift=cfg["drift"],
            dt=cfg["dt"],
            t_final=cfg["t_final"],
            controllers=CONTROLLERS,
            progress=False,
        )
    span = np.diff(np.asarray(cfg["plant"].operating_range), axis=1).ravel()
    nmse = {
        (r.plant, r.controller): np.inf
        if r.diverged
        else float(np.max(np.asarray(r.mse) / span**2))
        for r in result.rows
    }
    return {"nmse": nmse, "identification": result.design["identification"], "result": result}


def main(plot: bool = True, plants: tuple[str, ...] = tuple(PLANTS)) -> dict:
    """Run the plants, print one table row per plant and drift, plot the drifted runs."""
    out = {}
    print("| plant | | exact | fuzzy | adaptive (supervised) | adaptive (literal) |")
    print("| --- | --- | ---: | ---: | ---: | ---: |")
    for name in plants:
        res = out[name] = run(name)
        for p in ("nominal", "drifted"):
            cells = " | ".join(f"{res['nmse'][p, c]:.3g}" for c in CONTROLLERS)
            print(f"| {name} | {p} | {cells} |")
        if plot:
            res["result"].plot("drifted")
    return out


if __name__ == "__main__":
    if os.environ.get("NIMC_EXAMPLES_QUICK", "0") not in ("", "0"):
        main(plants=("hours",))
    else:
        main()
