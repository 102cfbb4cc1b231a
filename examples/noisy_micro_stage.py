"""The adaptive NIMC on a noisy millisecond-scale stage: ``noise_sd``
===================================================================

A micro-stage in milliseconds, x'' + c x' + k (x - 0.01) = g tanh(u), living at
x in [5, 15] mm with the input within [-2, 2]. Its fuzzy inverse is identified on the
nominal plant; the loops then run on a plant whose damping and gain have drifted (c 0.8 -> 1.2,
g 0.01 -> 0.008), measured by a sensor with white noise of 0.1 mm (1 % of the span).

With the noise-free defaults the finite differences of the measured position drive
the input: the fixed NIMC is inaccurate and the adaptive one learns the noise and is
lost (here it sticks far from y_d; with the default identification it leaves its
region). ``NIMC(..., noise_sd=1e-4)`` sets the noisy-sensor defaults
together (docs/sensors.md): a Kalman differentiator, learning pairs wide enough for
their second derivative to be 5 % noise at most, the supervised strategy with dead
zones; with a dead zone this wide (6 σ = 6 % of the span) the adaptive NIMC runs the
fixed NIMC's whole loop (its lowered inner loop and command smoother), and tracks as
well as the fixed one.

Run: ``python examples/noisy_micro_stage.py``
"""

from __future__ import annotations

import copy

import casadi as ca

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square

SD = 1e-4
"""The sensor's noise sd (m): 1 % of the operating span."""


def stage() -> Plant:
    """The micro-stage (time in ms, position in m)."""
    return Plant(
        lambda d, u, p: d[2] + p.c * d[1] + p.k * (d[0] - 0.01) - p.g * ca.tanh(u),
        order=2,
        outputs=["x"],
        inputs=["u"],
        parameters={"c": 0.8, "k": 0.5, "g": 0.01},
        operating_range=[(0.005, 0.015)],
        input_range=[(-2.0, 2.0)],
        name="stage",
    )


def main(plot: bool = True) -> dict[str, float]:
    plant = stage()
    F = design_filter(10.0, 0.9)  # 10 ms settling
    # 400 identification samples keep the example quick (the default is 1000)
    inverse = identify(plant, F, IdentificationRecipe(n_samples=400, integrator="rk")).inverse
    drifted = plant.with_parameters(c=1.2, g=0.008)
    ref = square(6e-3, 1.4e-2, 40.0)
    out: dict[str, float] = {}
    runs = {}
    for noise_sd in (None, SD):
        for adaptation in (None, Adaptation()):
            loop = NIMC(F, copy.deepcopy(inverse), adaptation=adaptation, noise_sd=noise_sd)
            res = simulate(drifted, loop, ref, 0.1, 80.0, "rk", measurement_noise=SD, seed=1)
            name = f"{'adaptive' if adaptation else 'fixed'}, noise_sd={noise_sd}"
            m = res.metrics()["x"]
            print(
                f"{name:28s} MSE {res.mse[0]:.3g} m²  u peak {m['u_peak']:.3g}  "
                f"chatter {m['chatter']:.2f}  {res.verdict.kind.value}"
            )
            out[f"mse {name}"] = float(res.mse[0])
            runs[name] = res
    if plot:
        import matplotlib.pyplot as plt

        _fig, ax = plt.subplots(figsize=(9, 4))
        for name in ("fixed, noise_sd=0.0001", "adaptive, noise_sd=0.0001"):
            res = runs[name]
            ax.plot(res.t, 1e3 * res.y[:, 0], label=f"true x, {name}")
        ax.plot(res.t, 1e3 * res.y_d[:, 0], "k--", label="$y_d$")
        ax.set_xlabel("time (ms)")
        ax.set_ylabel("x (mm)")
        ax.legend(fontsize=8)
        plt.show()
    return out


if __name__ == "__main__":
    main()
