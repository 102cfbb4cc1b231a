"""Verdicts on two plants that look nothing like the dissertation's (issue 25, items 3 and 5).

* ``reservoir``: a first-order level in metres with time in **hours**, whose pump acts
  through a square (h' = -c sqrt(h) + b u^2, 0 <= u <= 5), h in [2, 6] m, filter ts
  0.5 h, dt 0.001 h, run 4 h: the step down asks for more than the outflow gives.
* ``tanh_stage``: a second-order stage whose output lives near 1e-2 (metres) and whose
  input enters through a saturating function (y'' = -3 y' - 16 y + 0.2 tanh(u)),
  y in [0, 0.01], filter ts 1 s, dt 0.01 s, run 20 s; with and without |u| <= 2.5;
  the drifted stage (g 0.2 -> 0.15) cannot reach the top of the range at all.

Each controller (exact-inverse, fuzzy and adaptive fuzzy NIMC with the default
identification) runs nominal and drifted; the script prints one line per run: MSE, the
run's summary and, where the toolbox has it, its verdict.

Run: ``PYTHONPATH=$PWD python benchmarks/verdict_plants.py``.
"""

from __future__ import annotations

import copy
import time
import warnings

import casadi as ca
import numpy as np

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, ExactInverse
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square


def reservoir() -> Plant:
    return Plant(
        lambda d, u, p: d[1] + p.c * ca.sqrt(ca.fmax(d[0], 0.0)) - p.b * u[0] ** 2,
        order=1,
        outputs=["h"],
        inputs=["u"],
        parameters={"c": 6.0, "b": 2.0},
        operating_range=[(2.0, 6.0)],
        input_range=[(0.0, 5.0)],
        name="reservoir",
    )


def tanh_stage() -> Plant:
    return Plant(
        lambda d, u, p: d[2] + 3.0 * d[1] + 16.0 * d[0] - p.g * ca.tanh(u[0]),
        order=2,
        outputs=["x"],
        inputs=["u"],
        parameters={"g": 0.2},
        operating_range=[(0.0, 0.01)],
        input_range=[(-2.5, 2.5)],
        name="tanh_stage",
    )


RES_RECIPE = IdentificationRecipe(dt=0.001, hold=(0.1, 0.4), region=((2.0, 6.0),), n_samples=4000)
STAGE_RECIPE = IdentificationRecipe(dt=0.01, region=((0.0, 0.01),), n_samples=2000)
SLOW = {
    "reservoir": lambda: design_filter(1.5, order=1),
    "tanh_stage": lambda: design_filter(3.0, 0.9),
}
CASES = [
    # name, plant, filter, reference, dt, t_final, drift, u_limit, recipe
    (
        "reservoir",
        reservoir,
        lambda: design_filter(0.5, order=1),
        square(2.0, 6.0, 2.0),
        0.001,
        4.0,
        {"c": 7.0},
        None,
        RES_RECIPE,
    ),
    (
        "reservoir 0<=u<=5",
        reservoir,
        lambda: design_filter(0.5, order=1),
        square(2.0, 6.0, 2.0),
        0.001,
        4.0,
        {"c": 7.0},
        [(0.0, 5.0)],
        RES_RECIPE,
    ),
    (
        "tanh_stage",
        tanh_stage,
        lambda: design_filter(1.0, 0.9),
        square(0.0, 0.01, 10.0),
        0.01,
        20.0,
        {"g": 0.15},
        None,
        STAGE_RECIPE,
    ),
    (
        "tanh_stage ts=2",
        tanh_stage,
        lambda: design_filter(2.0, 0.9),
        square(0.0, 0.01, 10.0),
        0.01,
        20.0,
        {"g": 0.15},
        None,
        STAGE_RECIPE,
    ),
    (
        "tanh_stage |u|<=2.5",
        tanh_stage,
        lambda: design_filter(1.0, 0.9),
        square(0.0, 0.01, 10.0),
        0.01,
        20.0,
        {"g": 0.15},
        2.5,
        STAGE_RECIPE,
    ),
]


def main() -> None:
    warnings.simplefilter("ignore")
    for name, make, make_f, ref, dt, tf, drift, ulim, recipe in CASES:
        plant = make()
        F = make_f()
        t0 = time.perf_counter()
        try:
            # identified under a filter three times slower: the demanding filter asks
            # more than the input gives during the identification's random steps
            ident = identify(plant, SLOW[name.split()[0]](), recipe)
        except Exception as exc:  # a measurement: say what failed and go on
            ident = None
            print(f"{name}: identification failed: {type(exc).__name__}: {exc}")
        built = {
            "exact": lambda F=F, plant=plant, ulim=ulim: NIMC(F, ExactInverse(plant), u_limit=ulim)
        }
        if ident is not None:
            inv = ident.inverse
            built["fuzzy"] = lambda F=F, inv=inv, ulim=ulim: NIMC(
                F, copy.deepcopy(inv), u_limit=ulim
            )
            built["adaptive"] = lambda F=F, inv=inv, ulim=ulim: NIMC(
                F, copy.deepcopy(inv), adaptation=Adaptation(), u_limit=ulim
            )
        for pname, p in (("nominal", plant), ("drifted", plant.with_parameters(**drift))):
            for c, build in built.items():
                try:
                    res = simulate(p, build(), ref, dt, tf)
                except Exception as exc:  # a measurement: say what failed and go on
                    print(f"{name:20s} {pname:8s} {c:9s} raised {type(exc).__name__}: {exc}")
                    continue
                verdict = getattr(res, "verdict", None)
                events = res.meta.get("domain_events", [])
                sat = res.metrics()[res.outputs[0]]["saturated"]
                print(
                    f"{name:20s} {pname:8s} {c:9s} mse_until {res.mse_until[0]:.3g} "
                    f"sat {sat:.2f} u_peak {np.nanmax(np.abs(res.u)):.3g} | {res.summary()}"
                    + (f" | kind {verdict.kind.value}" if verdict is not None else "")
                    + (f" | {len(events)} events" if events else "")
                )
        print(f"  ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
