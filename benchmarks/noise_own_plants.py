"""compare on two plants of our own through a noisy and a quantised sensor.

* the tank of the README (order 1, level h in m over [0.8, 1.6], inflow >= 0);
* a small stiffening oscillator whose output lives near 1e-2 (order 2, x in m over
  [0, 0.02], time in ms scale: ω ≈ 60 rad/s).

Noise sd and quantiser step are each 1 % of the operating span. Every controller of
:func:`~nimc_toolbox.compare` except the tuned baselines, with the default finite
differences and with each named estimator.

Run: ``PYTHONPATH=. python benchmarks/noise_own_plants.py`` (prints markdown).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from nimc_toolbox import compare
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square


def tank() -> Plant:
    return Plant(
        lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u,
        order=1,
        outputs=["h"],
        inputs=["q"],
        parameters={"k": 0.5},
        operating_range=[(0.8, 1.6)],
        input_range=[(0.0, np.inf)],
        name="tank",
    )


def oscillator() -> Plant:
    w = 60.0
    return Plant(
        lambda d, u, p: d[2] + 0.6 * w * d[1] + w**2 * (d[0] + p.c * 1e4 * d[0] ** 3) - w**2 * u,
        order=2,
        outputs=["x"],
        inputs=["f"],
        parameters={"c": 1.0},
        operating_range=[(0.0, 0.02)],
        name="stiff_oscillator",
    )


CASES = [
    ("tank", tank, design_filter(2.0, order=1), square(0.8, 1.6, 10.0), 0.01, 20.0),
    ("oscillator", oscillator, design_filter(0.15, 0.9), square(0.0, 0.02, 0.6), 0.001, 1.2),
]


def main(estimators=(None, "kalman")) -> None:
    print("| plant | estimator | sensor | controller | MSE clean → sensor | u peak | chatter |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, make, F, ref, dt, tf in CASES:
        plant = make()
        lo, hi = plant.operating_range[0]
        span = hi - lo
        for est in estimators:
            for sensor, kw in (
                ("noise 1 %", {"measurement_noise": 0.01 * span}),
                ("quantiser 1 %", {"quantization": 0.01 * span}),
            ):
                res = compare(
                    plant,
                    F,
                    ref,
                    dt=dt,
                    t_final=tf,
                    controllers=("exact", "fuzzy", "adaptive", "nmpc"),
                    progress=False,
                    estimator=est,
                    seed=1,
                    integrator="rk",
                    drift={"k": 0.7} if name == "tank" else {"c": 2.0},
                    **kw,
                )
                for r in res.rows:
                    if not r.plant.endswith(" + sensor"):
                        continue
                    c = res.row(r.plant.replace(" + sensor", ""), r.controller)
                    est_name = est or "finite-difference"
                    print(
                        f"| {name} ({r.plant}) | {est_name} | {sensor} | {r.controller} | "
                        f"{c.mse[0]:.3g} → {r.mse[0]:.3g} | "
                        f"{c.u_peak[0]:.3g} → {r.u_peak[0]:.3g} | "
                        f"{c.chatter[0]:.3f} → {r.chatter[0]:.3f} |",
                        flush=True,
                    )


if __name__ == "__main__":
    import sys

    main(tuple(None if a == "fd" else a for a in sys.argv[1:]) or (None, "kalman"))
