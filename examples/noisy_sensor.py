"""A noisy, quantised sensor and a state estimator
================================================

Every controller so far saw the plant's output exactly. Here the pendulum of Table 4.1
is measured by an encoder-like sensor: white noise of 1e-3 rad plus a 1e-3 rad
quantiser (``simulate(..., measurement_noise=, quantization=, seed=)``). The controller
sees the measurement; MSE and the plots judge the true angle.

The robust NIMC builds its state from finite differences of the measured angle, which
amplify the noise by about 1/Δt per derivative, so the input is mostly noise. A
:class:`~nimc_toolbox.estimation.KalmanDifferentiator` (a stationary Kalman filter on
a chain of integrators, model-free) gives a smoother state, but it lags: its bandwidth
must stay well above the inner loop's (``inner_bandwidth``) or the loop destabilises,
so both are chosen together here. :func:`~nimc_toolbox.estimation.estimate_noise_sd`
reads the noise level back from the measured signal.

Run: ``python examples/noisy_sensor.py``
"""

from __future__ import annotations

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.estimation import KalmanDifferentiator, estimate_noise_sd
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.references import square

SD = 1e-3
"""Noise standard deviation (rad): an ordinary encoder's resolution."""


def main(plot: bool = True) -> dict[str, float]:
    plant = seed_plant("pendulum", "4.1")
    F = design_filter(1.5, 0.9)
    ref = square(-0.2, 0.2, 10.0)
    sensor = {"measurement_noise": SD, "quantization": SD, "seed": 1}
    runs = {
        "finite differences (default)": NIMC(F, ExactInverse(plant)),
        "Kalman differentiator, slower inner loop": NIMC(
            F,
            ExactInverse(plant),
            inner_bandwidth=0.08,
            estimator=KalmanDifferentiator(2, bandwidth_samples=0.3),
        ),
    }
    out: dict[str, float] = {}
    results = {}
    for name, controller in runs.items():
        res = simulate(plant, controller, ref, 0.01, 10.0, "rk", **sensor)
        m = res.metrics()["theta"]
        print(
            f"{name:42s} MSE {res.mse[0]:.3g}  u peak {m['u_peak']:.3g}  "
            f"u TV {m['u_tv']:.3g}  chatter {m['chatter']:.2f}"
        )
        results[name] = res
    fd, kd = results.values()
    seen = estimate_noise_sd(kd.signals["y_measured"])[0]  # the smooth run: plant motion is slow
    print(f"noise sd read back from the measurement: {seen:.2e} rad (true {SD:g} + quantiser)")
    out = {
        "mse_fd": float(fd.mse[0]),
        "mse_kalman": float(kd.mse[0]),
        "u_tv_fd": fd.metrics()["theta"]["u_tv"],
        "u_tv_kalman": kd.metrics()["theta"]["u_tv"],
        "noise_estimate": float(seen),
    }
    if plot:
        import matplotlib.pyplot as plt

        _fig, (ax_y, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(9, 6))
        ax_y.plot(
            fd.t[1:], fd.signals["y_measured"][:, 0], ".", ms=2, color="0.6", label="measured"
        )
        for name, res in results.items():
            ax_y.plot(res.t, res.y[:, 0], label=f"true angle, {name}")
            ax_u.step(res.t[1:], res.u[1:, 0], where="pre", label=name, lw=0.8)
        ax_y.plot(fd.t, fd.y_d[:, 0], "k--", label="$y_d$")
        ax_y.set_ylabel("theta (rad)")
        ax_u.set_ylabel("u")
        ax_u.set_xlabel("time (s)")
        ax_y.legend(fontsize=8)
        ax_u.legend(fontsize=8)
        plt.show()
    return out


if __name__ == "__main__":
    main()
