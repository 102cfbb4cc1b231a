"""Speed of one closed-loop NIMC step (exact inverse, inverted pendulum, rk; issue: NIMC loop).

Run: ``python benchmarks/bench_loop.py`` (Markdown table; best of 5 repeats).
"""

from __future__ import annotations

import time

import numpy as np
from common import best, check_tracking, print_table

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import inverted_pendulum, make_stepper


def main() -> list[tuple[str, float, str, str]]:
    plant = inverted_pendulum()
    F = design_filter(1.5, 0.9, rule="dissertation")
    dt = 0.01
    c = NIMC(F, ExactInverse(plant))
    c.reset(dt, np.zeros(1))
    stepper = make_stepper(plant, dt, "rk")
    stepper.reset([0.0, 0.0])
    filt = c.discrete_filter
    V = filt.step([0.1])
    fmap, past, w = c._features, c._past, c._w
    D = fmap(V, past, w)
    inv = c.inverse
    e = np.array([0.1])
    rows = [
        ("plant step (rk)", best(lambda: stepper.step([0.0]), 5000) * 1e6, "µs", ""),
        ("filter step (hot path)", best(lambda: filt.step_unchecked(e), 5000) * 1e6, "µs", ""),
        ("features (robust, linear map)", best(lambda: fmap(V, past, w), 5000) * 1e6, "µs", ""),
        ("inverse (exact, fast path)", best(lambda: inv(D), 5000) * 1e6, "µs", ""),
        ("NIMC.step all-in", best(lambda: c.step([0.1], [0.0]), 5000) * 1e6, "µs", ""),
    ]
    n = 2000
    t0 = time.perf_counter()
    for _ in range(3):
        res = simulate(
            plant, NIMC(F, ExactInverse(plant)), "square", dt, n * dt, "rk", engine="python"
        )
    per = (time.perf_counter() - t0) / 3 / n
    check_tracking(res, "simulate, rk")
    rows.append(("simulate, per closed-loop step (rk)", per * 1e6, "µs", "≤ 60 µs"))
    t0 = time.perf_counter()
    res = simulate(plant, NIMC(F, ExactInverse(plant)), "square", dt, n * dt, "cvodes")
    check_tracking(res, "simulate, cvodes")
    rows.append(
        ("simulate, per closed-loop step (cvodes)", (time.perf_counter() - t0) / n * 1e6, "µs", "")
    )
    return rows


if __name__ == "__main__":
    print_table(main())
