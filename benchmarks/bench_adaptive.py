"""Speed of the adaptive fuzzy NIMC (issue: Fuzzy NIMC and the adaptive strategy).

"RLS every sample" is ``Adaptation(error_threshold=0.0)``: a large-error episode at every
sample. Its per-step cost is NIMC.step timed inside a ``simulate`` run on the Table 4.2
plant (the inverse identified on Table 4.1), and that run's verdict must be tracking
before the time is reported (``common.check_tracking``). The dissertation's recipe
(eq 3.26 features, the backward-difference plant, identified the same way) tracks with
the default forgetting 0.995; the robust formulation on the RK4 plant does not (the
covariance winds up on the poorly exciting square reference and the pendulum falls
over, MSE 2.8 rad² on Table 4.1 and 293 rad² on Table 4.2), so there RLS runs at every
sample without forgetting (``forgetting=1.0``).

Run: ``python benchmarks/bench_adaptive.py`` (Markdown table).
"""

from __future__ import annotations

import copy
import time
import warnings

from common import check_tracking, print_table

from nimc_toolbox import simulate
from nimc_toolbox.controllers import (
    NIMC,
    Adaptation,
    seed_robot_structure,
)
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant

EVERY_SAMPLE = {
    "dissertation": Adaptation(error_threshold=0.0),
    "robust": Adaptation(error_threshold=0.0, forgetting=1.0),
}


def adaptive_step_cost(
    inverse, plant, F, form: str, integrator: str, t_final: float = 5.0
) -> float:
    """Seconds per NIMC.step with RLS at every sample, inside a run that tracks."""
    c = NIMC(F, copy.deepcopy(inverse), formulation=form, adaptation=EVERY_SAMPLE[form])
    step = c.step
    spent = [0.0, 0]

    def timed_step(r, y):
        t0 = time.perf_counter()
        u = step(r, y)
        spent[0] += time.perf_counter() - t0
        spent[1] += 1
        return u

    c.step = timed_step  # simulate's loop calls the instance's step
    res = simulate(plant, c, "square", 0.01, t_final, integrator, engine="python")
    check_tracking(res, f"adaptive NIMC.step, RLS every sample ({form})")
    return spent[0] / spent[1]


def main() -> list[tuple[str, float, str, str]]:
    warnings.simplefilter("ignore")
    F = design_filter(1.5, 0.9, rule="dissertation")
    ip = seed_plant("inverted_pendulum")
    ip42 = seed_plant("inverted_pendulum", "4.2")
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
        t = adaptive_step_cost(inv, ip42, F, form, integ)
        rows.append(
            (f"adaptive NIMC.step, 125 rules, RLS every sample ({form})", t * 1e6, "µs", "≤ 50 µs")
        )
        t0 = time.perf_counter()
        res = simulate(
            ip42,
            NIMC(F, copy.deepcopy(inv), formulation=form, adaptation=Adaptation()),
            "square",
            0.01,
            20.0,
            integ,
        )
        seconds = time.perf_counter() - t0
        check_tracking(res, f"20 s adaptive run ({form})")
        rows.append(
            (f"20 s adaptive run, inverted pendulum 4.2 ({form}, {integ})", seconds, "s", "≤ 0.3 s")
        )
    Fr = design_filter(4 / (0.9 * 4.5), 0.9, rule="dissertation")
    robot = seed_plant("cylindrical_robot")
    try:
        inv = identify(robot, Fr, structure=seed_robot_structure()).inverse
    except InvalidParameterError as exc:  # e.g. the 3125-rule fit over the memory budget
        print(f"robot row not measured: {exc}")
        return rows
    t = adaptive_step_cost(inv, robot, Fr, "robust", "rk", t_final=1.0)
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
