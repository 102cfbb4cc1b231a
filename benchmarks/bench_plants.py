"""Speed of plant steppers and inverses on the inverted pendulum (issue: Plants).

Run: ``python benchmarks/bench_plants.py`` (Markdown table; best of 5 repeats).
"""

from __future__ import annotations

import numpy as np
from common import best, print_table

from nimc_toolbox.plants import Integrator, inverted_pendulum, make_stepper


def main() -> list[tuple[str, float, str, str]]:
    plant = inverted_pendulum()
    rows = []
    for dt in (0.01, 0.001):
        for kind in Integrator:
            st = make_stepper(plant, dt, kind)
            st.reset([0.05, 0.0])
            u = np.array([0.0])
            fast = kind in (Integrator.RK, Integrator.SYMPLECTIC)
            t = best(lambda st=st, u=u: st.step(u), 5000 if fast else 300)
            goal = "≤ 40 µs" if kind is Integrator.RK else ""
            rows.append((f"step, {kind.value}, dt = {dt}", t * 1e6, "µs", goal))
    N = 2000
    U = 0.1 * np.sin(np.linspace(0, 6, N))[:, None]
    for kind in (Integrator.RK, Integrator.SYMPLECTIC, Integrator.CVODES, Integrator.SEED):
        st = make_stepper(plant, 0.01, kind)
        st.run(U, [0.05, 0.0])  # builds the mapaccum once
        t = best(lambda st=st: st.run(U, [0.05, 0.0]), 3) / N
        goal = "≤ 2 µs/step" if kind is Integrator.RK else ""
        rows.append((f"run (whole horizon, {N} steps), {kind.value}", t * 1e6, "µs/step", goal))
    inv = plant.inverse()
    D = np.array([[0.1, 0.2, 0.3]])
    rows.append(("inverse, 1 point (fast path)", best(lambda: inv(D), 20_000) * 1e6, "µs", ""))
    Db = np.random.default_rng(0).uniform(-1, 1, (10_000, 1, 3))
    rows.append(("inverse, 10,000 points", best(lambda: inv(Db), 10) / 1e4 * 1e6, "µs/point", ""))
    rows.append(
        (
            "CasADi Function call, 1 point",
            best(lambda: inv.function(D.T, plant.p), 5000) * 1e6,
            "µs",
            "",
        )
    )
    return rows


if __name__ == "__main__":
    print_table(main())
