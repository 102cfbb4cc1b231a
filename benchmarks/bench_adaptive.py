"""Speed of the adaptive fuzzy NIMC (issue: Fuzzy NIMC and the adaptive strategy).

Run: ``python benchmarks/bench_adaptive.py`` (Markdown table).
"""

from __future__ import annotations

import copy
import time
import warnings

import numpy as np
from common import print_table

from nimc_toolbox import simulate
from nimc_toolbox.controllers import (
    NIMC,
    Adaptation,
    seed_robot_structure,
)
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant


def adaptive_step_cost(inverse, plant, F, form: str, reference) -> float:
    """Seconds per NIMC.step in a closed loop (rk plant) with RLS at every sample."""
    from nimc_toolbox.plants import make_stepper
    from nimc_toolbox.references import initial_state

    c = NIMC(
        F, copy.deepcopy(inverse), formulation=form, adaptation=Adaptation(error_threshold=0.0)
    )
    stepper = make_stepper(plant, 0.01, "backward_difference" if form == "dissertation" else "rk")
    y = stepper.reset(initial_state(plant))
    c.reset(0.01, y)
    r = reference
    total, n = 0.0, 500
    for _ in range(n):
        t0 = time.perf_counter()
        u = c.step(r, y)
        total += time.perf_counter() - t0
        y = stepper.step(u)
    return total / n


def main() -> list[tuple[str, float, str, str]]:
    warnings.simplefilter("ignore")
    F = design_filter(1.5, 0.9, rule="dissertation")
    ip = seed_plant("inverted_pendulum")
    rows = []
    for form, integ in (("dissertation", "backward_difference"), ("robust", "rk")):
        inv = identify(
            ip,
            F,
            IdentificationRecipe(
                formulation=form,
                integrator="backward_difference" if form == "dissertation" else "cvodes",
            ),
        ).inverse
        t = adaptive_step_cost(inv, ip, F, form, np.array([0.2]))
        rows.append(
            (f"adaptive NIMC.step, 125 rules, RLS every sample ({form})", t * 1e6, "µs", "≤ 50 µs")
        )
        t0 = time.perf_counter()
        simulate(
            seed_plant("inverted_pendulum", "4.2"),
            NIMC(F, copy.deepcopy(inv), formulation=form, adaptation=Adaptation()),
            "square",
            0.01,
            20.0,
            integ,
        )
        rows.append(
            (
                f"20 s adaptive run, inverted pendulum 4.2 ({form}, {integ})",
                time.perf_counter() - t0,
                "s",
                "≤ 0.3 s",
            )
        )
    Fr = design_filter(4 / (0.9 * 4.5), 0.9, rule="dissertation")
    robot = seed_plant("cylindrical_robot")
    inv = identify(robot, Fr, structure=seed_robot_structure()).inverse
    t = adaptive_step_cost(inv, robot, Fr, "robust", np.array([0.5, 1.3]))
    rows.append(
        (
            "adaptive NIMC.step, robot (3125 + 125 rules), RLS every sample",
            t * 1e3,
            "ms",
            "reported",
        )
    )
    return rows


if __name__ == "__main__":
    print_table(main())
