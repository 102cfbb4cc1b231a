"""Walkthrough on your own plant
=============================

Walkthrough on your own plant: filter from a spec, learned inverse, comparison.

A Duffing oscillator m x'' + c x' + k x + alpha x^3 = F stands for "your plant":

1. design the reference filter from a settling-time / damping spec and check it;
2. identify a fuzzy (FBF) inverse from closed-loop data of the model;
3. run NIMC with the exact and with the fuzzy inverse, and a PID-like fuzzy
   controller (hand-set gains: the shipped tuned gains exist only for the seed's plants,
   :func:`nimc_toolbox.design.tune_baseline` tunes them for any plant);
4. change the plant (a stiffer spring) and let the adaptive strategy repair the model.

Run: ``python examples/walkthrough_own_plant.py``
"""

from __future__ import annotations

import copy

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, PIDFLC, Adaptation, ExactInverse
from nimc_toolbox.design import identify
from nimc_toolbox.filters import design_filter, filter_report
from nimc_toolbox.plants import Parameter, Plant


def duffing(**values: float) -> Plant:
    return Plant(
        lambda d, u, p: p.m * d[2] + p.c * d[1] + p.k * d[0] + p.alpha * d[0] ** 3 - u,
        order=2,
        outputs=["x"],
        inputs=["F"],
        parameters={
            "m": Parameter(1.0, "kg", "mass"),
            "c": Parameter(0.3, "N s/m", "damping", "nonnegative"),
            "k": Parameter(1.0, "N/m", "stiffness"),
            "alpha": Parameter(2.0, "N/m^3", "cubic stiffness", "real"),
        },
        name="duffing",
        values=values,
    )


def main(plot: bool = True) -> dict[str, float]:
    plant = duffing()
    F = design_filter(2.0, 0.9)  # 2 s settling, zeta = 0.9, measured ts = 2 s
    print(filter_report(F, 2.0, 0.9))
    ident = identify(plant, F)
    print(
        f"\nFBF inverse: {ident.inverse.n_rules} rules, fit error "
        f"{ident.relative_fit_rms[0]:.2%}, cond(P^T P) = {ident.cond[0]:.3g}"
    )
    runs = {
        "exact-inverse NIMC": NIMC(F, ExactInverse(plant)),
        "fuzzy NIMC": NIMC(F, copy.deepcopy(ident.inverse)),
        "PID-FLC": PIDFLC(F, kind="pid", ke=2.0, kd=0.5, ku=20.0, ki=20.0),
    }
    out = {}
    for name, controller in runs.items():
        res = simulate(plant, controller, "square", 0.01, 20.0)
        m = res.metrics()["x"]
        print(
            f"{name:22s} MSE {res.mse[0]:.3g}  settling {m['settling_time']:.3g} s  "
            f"overshoot {m['overshoot']:.3g} %"
        )
        out[name] = float(res.mse[0])
        if plot:
            res.plot()
    stiff = duffing(k=3.0, alpha=6.0)
    for label, adaptation in (("fixed", None), ("adaptive", Adaptation())):
        c = NIMC(F, copy.deepcopy(ident.inverse), adaptation=adaptation)
        res = simulate(stiff, c, "square", 0.01, 20.0)
        print(f"stiffer plant, {label:8s} fuzzy NIMC: MSE {res.mse[0]:.3g}")
        out[f"stiff {label}"] = float(res.mse[0])
    if plot:
        import matplotlib.pyplot as plt

        plt.show()
    return out


if __name__ == "__main__":
    main()
