"""The NIMC in a python-control diagram
======================================

Place an NIMC controller in a python-control block diagram: ``NIMC.to_iosys(dt)`` is a
discrete-time ``control.NonlinearIOSystem`` (inputs ``r_theta`` and ``theta``, output
``u``, state = the controller's filter, past outputs and previous command), the sampled
plant is ``make_stepper(plant, dt, "rk").to_iosys()``, ``control.interconnect`` closes
the loop by signal names and ``control.input_output_response`` runs it. The result is
the toolbox's own ``simulate`` to round-off: the inverted pendulum of Table 4.2 under
the exact inverse of Table 4.1's model.

One bookkeeping difference: the toolbox's sample k feeds the reference r_k with the
measured output y_{k-1}, so python-control's step j is given the reference of sample
j + 1 (``U = r[1:]``).

Run: ``python examples/controller_iosys.py``
"""

from __future__ import annotations

import control as ct
import numpy as np

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import make_stepper, seed_plant


def main(plot: bool = True, t_final: float = 20.0) -> dict[str, float]:
    dt = 0.01
    model = seed_plant("inverted_pendulum")  # Table 4.1: what the inverse is derived from
    plant = seed_plant("inverted_pendulum", "4.2")  # what the loop runs on
    nimc = NIMC(design_filter(1.5, 0.9), ExactInverse(model))
    ref = simulate(plant, nimc, "square", dt, t_final, "rk")

    stepper = make_stepper(plant, dt, "rk")
    stepper.reset(np.r_[ref.y[0], 0.0])  # at rest where the run starts
    sampled = stepper.to_iosys()
    controller = nimc.to_iosys(dt, ref.y[0], outputs=plant.outputs, inputs=plant.inputs)
    loop = ct.interconnect(
        [sampled, controller], inplist=["r_theta"], outlist=["theta", "u"], name="loop"
    )
    T = ref.t[:-1]
    out = ct.input_output_response(
        loop, T, ref.r[1:, 0], X0=[stepper.internal_state, controller.initial_state]
    )
    theta, u = out.outputs
    dy = float(np.max(np.abs(theta - ref.y[:-1, 0])))
    du = float(np.max(np.abs(u - ref.u[1:, 0])))
    print(f"python-control loop vs simulate: max |dtheta| = {dy:.2e}, max |du| = {du:.2e}")

    if plot:
        import matplotlib.pyplot as plt

        fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
        ax1.plot(ref.t, ref.y_d[:, 0], "k:", label="y_d = F(r)")
        ax1.plot(ref.t, ref.y[:, 0], lw=2.5, alpha=0.5, label="simulate")
        ax1.plot(T, theta, "--", label="ct.input_output_response")
        ax1.set_ylabel("theta (rad)")
        ax1.legend(loc="upper right")
        ax2.plot(ref.t[1:], ref.u[1:, 0], lw=2.5, alpha=0.5, label="simulate")
        ax2.plot(T, u, "--", label="python-control")
        ax2.set_ylabel("u (N)")
        ax2.set_xlabel("t (s)")
        fig.suptitle(f"NIMC in a python-control diagram (max |du| = {du:.1e})")
        plt.show()
    return {"max_dy": dy, "max_du": du}


if __name__ == "__main__":
    main()
