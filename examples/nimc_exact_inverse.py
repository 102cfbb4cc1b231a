"""NIMC with the exact inverse: eq 3.26 and the robust formulation
===============================================================

The NIMC loop with the exact inverse: the seed's formulation and the ZOH-robust one.

Under the dissertation's discretisation (``integrator="backward_difference"``) eq 3.26
is an exact inverse and y = v to round-off (Property 2). Under a zero-order hold with an accurate
integrator (cvodes) the same controller excites the sampling zero: on the inverted
pendulum the input rings at about 4000 (on the damped pendulum the run diverges, and
the result records when); the default robust formulation tracks y_d.

Run: ``python examples/nimc_exact_inverse.py``
"""

from __future__ import annotations

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant


def main(plot: bool = True) -> dict[str, float]:
    plant = seed_plant("inverted_pendulum")
    F = design_filter(1.5, 0.9, rule="dissertation")  # eq 4.3
    runs = {
        "seed formulation, seed discretisation": simulate(
            plant,
            NIMC(F, ExactInverse(plant), formulation="dissertation"),
            "square",
            0.01,
            20.0,
            "backward_difference",
        ),
        "seed formulation, cvodes (ZOH)": simulate(
            plant,
            NIMC(F, ExactInverse(plant), formulation="dissertation"),
            "square",
            0.01,
            20.0,
            "cvodes",
        ),
        "robust formulation, cvodes (ZOH)": simulate(
            plant, NIMC(F, ExactInverse(plant)), "square", 0.01, 20.0, "cvodes"
        ),
    }
    out = {}
    for name, res in runs.items():
        peak = abs(res.u).max()
        status = f"diverged at {res.t_diverged:.2f} s" if res.diverged else "stable"
        print(f"{name:40s} MSE {res.mse_until[0]:.3g}  max|u| {peak:9.3g}  {status}")
        out[name] = float(res.mse_until[0])
        out[name + " max|u|"] = float(peak)
    if plot:
        import matplotlib.pyplot as plt

        for res in runs.values():
            res.plot()
        plt.show()
    return out


if __name__ == "__main__":
    main()
