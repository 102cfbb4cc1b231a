"""Your own plant: residual, inverse, steppers
===========================================

Bring your own plant: a Duffing oscillator and an actuator whose input enters nonlinearly.

A plant is its residual f(y, y', y'', u; p) = 0 written with CasADi (eq 3.1). From
it the toolbox derives the ODE, the exact inverse u = phi(y, y', y'') (eq 3.8; a
closed form when f is affine in u, a Newton root-finder otherwise), simulators and a
python-control system.

Run: ``python examples/user_plant.py``
"""

from __future__ import annotations

import numpy as np

from nimc_toolbox.plants import Parameter, Plant, make_stepper


def duffing() -> Plant:
    """m x'' + c x' + k x + alpha x^3 = F (a hardening spring)."""
    return Plant(
        lambda d, u, p: p.m * d[2] + p.c * d[1] + p.k * d[0] + p.alpha * d[0] ** 3 - u,
        order=2,
        outputs=["x"],
        inputs=["F"],
        parameters={
            "m": Parameter(1.0, "kg", "mass"),
            "c": Parameter(0.3, "N s/m", "damping", "nonnegative"),
            "k": Parameter(1.0, "N/m", "linear stiffness"),
            "alpha": Parameter(0.5, "N/m^3", "cubic stiffness", "real"),
        },
        name="duffing",
    )


def cubic_actuator() -> Plant:
    """y'' + 2 y' + y = u + beta u^3: the input enters nonlinearly (root-finder inverse)."""
    return Plant(
        lambda d, u, p: d[2] + 2.0 * d[1] + d[0] - (u + p.beta * u**3),
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={"beta": Parameter(0.2, "", "cubic input gain")},
        name="cubic_actuator",
    )


def main(plot: bool = True) -> dict[str, float]:
    results = {}
    for plant in (duffing(), cubic_actuator()):
        inv = plant.inverse()
        # a desired trajectory y = 0.8 sin(t) and the input that produces it, evaluated
        # at the middle of each hold interval (second-order accurate under ZOH)
        dt = 0.01
        t = np.arange(0, 10, dt)
        tm = t[:-1] + dt / 2
        D = np.stack([0.8 * np.sin(tm), 0.8 * np.cos(tm), -0.8 * np.sin(tm)], axis=1)[:, None, :]
        U = inv(D)  # (samples, 1)
        y, _ = make_stepper(plant, dt, "cvodes").run(U, [0.0, 0.8])
        err = float(np.abs(y[:, 0] - 0.8 * np.sin(t)).max())
        kind = "closed form" if inv.affine else "Newton root-finder"
        print(f"{plant.name}: inverse by {kind}; open-loop replay error {err:.2e}")
        results[plant.name] = err
        if plot:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots()
            ax.plot(t, 0.8 * np.sin(t), "--", label="desired")
            ax.plot(t, y[:, 0], label="plant driven by phi(desired)")
            ax.set_title(plant.name)
            ax.legend()
    if plot:
        import matplotlib.pyplot as plt

        plt.show()
    return results


if __name__ == "__main__":
    main()
