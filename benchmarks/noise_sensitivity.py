"""Sensor noise on the Table 4.2 pendulum: each controller with each state estimator.

The pendulum of Table 4.2, controllers designed on Table 4.1 (the exact inverse of the
Table 4.1 model, the fuzzy inverse identified on it as the reproduction does, §3.8's
adaptive strategy on that fuzzy inverse, the NMPC on the Table 4.1 model),
``design_filter(1.5, 0.9)``, Δt = 0.01 s, a ±0.2 rad square wave of period 10 s over
20 s, plant integrator ``rk``; white noise of standard deviation
0, 1e-4 and 1e-3 rad on the measured angle (seed 1), and a 1e-3 rad quantiser without
noise. MSE is against the true angle.

Run: ``PYTHONPATH=. python benchmarks/noise_sensitivity.py`` (about 10 minutes on one
core); prints a markdown table.
"""

from __future__ import annotations

import copy
import sys

import nimc_toolbox as nt
from nimc_toolbox.controllers import NIMC, NMPC, Adaptation, ExactInverse
from nimc_toolbox.estimation import ExtendedKalman, KalmanDifferentiator, SavitzkyGolay
from nimc_toolbox.experiments.reproduction._builders import NMPC_SOLVER, identify_for
from nimc_toolbox.experiments.reproduction._specs import plant_spec
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.references import square

SENSORS = [
    ("sd 0", 0.0, None),
    ("sd 1e-4", 1e-4, None),
    ("sd 1e-3", 1e-3, None),
    ("Q 1e-3", 0.0, 1e-3),
]


def estimators(model, sd, kind):
    """(name, estimator, learning_smoothing) of the runs of one controller kind."""
    out = [
        ("fd", None, 0),
        ("savgol30", SavitzkyGolay(2, 30), 5),
        ("kalman0.3", KalmanDifferentiator(2, bandwidth_samples=0.3), 5),
        ("ekf", ExtendedKalman(model, max(sd, 1e-4)), 5),
    ]
    if kind == "adaptive":  # the raw state, only the learning pairs smoothed
        out += [("fd, pairs savgol e=5", None, 5), ("fd, pairs savgol e=10", None, 10)]
    return out


def main(kinds=("exact", "fuzzy", "adaptive", "nmpc")) -> None:
    F = design_filter(1.5, 0.9)
    design, plant = seed_plant("pendulum", "4.1"), seed_plant("pendulum", "4.2")
    inverse = identify_for(plant_spec("pendulum"), "realistic").inverse
    print("| controller | estimator | sensor | MSE | u_peak | u_tv | chatter | engine |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for kind in kinds:
        for label, sd, quant in SENSORS:
            for ename, est, smooth in estimators(design, sd, kind):
                if kind == "exact":
                    c = NIMC(F, ExactInverse(design), estimator=est)
                elif kind == "fuzzy":
                    c = NIMC(F, copy.deepcopy(inverse), estimator=est)
                elif kind == "adaptive":
                    c = NIMC(
                        F,
                        copy.deepcopy(inverse),
                        adaptation=Adaptation(),
                        estimator=est,
                        learning_smoothing=smooth,
                    )
                else:
                    c = NMPC(F, design, solver=NMPC_SOLVER, estimator=est)
                res = nt.simulate(
                    plant,
                    c,
                    square(-0.2, 0.2, 10.0),
                    0.01,
                    20.0,
                    "rk",
                    measurement_noise=sd or None,
                    quantization=quant,
                    seed=1,
                )
                m = res.metrics()["theta"]
                print(
                    f"| {kind} | {ename} | {label} | {res.mse[0]:.3g} | {m['u_peak']:.3g} | "
                    f"{m['u_tv']:.3g} | {m['chatter']:.3f} | {res.meta['engine']} |",
                    flush=True,
                )


if __name__ == "__main__":
    main(tuple(sys.argv[1:]) or ("exact", "fuzzy", "adaptive", "nmpc"))
