"""Every controller on your own plant: compare()
=============================================

Your own plant, first-class: a tank and a third-order plant from Plant(...) to compare().

For each plant: design the filter from a settling-time spec, then run the exact-inverse,
fuzzy and adaptive fuzzy NIMC, a tuned PID-FLC and PID and the NMPC (the nominal plant as
its model) on the nominal plant and on a drifted one (tank outflow 0.5 -> 0.9;
third-order input gain x 0.6), and print the table (MSE beside what the actuator sees).
The same from the command line: ``nimc compare examples/compare_own_plants.py:tank
--ts 2 --reference square:0.8:1.6:10 --drift k=0.9 --out tank_report``.

With ``NIMC_EXAMPLES_QUICK=1`` (the documentation build sets it) the runs are 10 s and
only the three NIMC controllers run: tuning the PID-FLC and PID takes minutes.
"""

import os
from pathlib import Path

import casadi as ca
import numpy as np

from nimc_toolbox import compare
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import StandardReference, square


def tank() -> Plant:
    """The tank, outflow coefficient k = 0.5 (nominal)."""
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


def third_order() -> Plant:
    """The third-order plant, input gain b = 1 (nominal)."""
    return Plant(
        lambda d, u, p: (
            d[3] + 2 * d[2] + 2 * d[1] + ca.sin(d[0]) - p.b * (1 + 0.5 * ca.cos(d[0])) * u
        ),
        order=3,
        outputs=["y"],
        inputs=["u"],
        parameters={"b": 1.0},
        name="third_order",
    )


def main(plot: bool = True, t_final: float = 20.0, controllers=None, out=None) -> dict:
    """Compare every controller on both plants; returns ``{plant: Comparison}``."""
    cases = {
        "tank": (tank(), design_filter(2.0, order=1), square(0.8, 1.6, 10.0), {"k": 0.9}),
        # the named square wave at period 10 s: the run docs/own_plant.md measured (by
        # default compare scales it, and dt, to the filter's 3 s: 20 s and 0.02 s)
        "third_order": (
            third_order(),
            design_filter(3.0, 0.9, order=3),
            StandardReference("square", 10.0),
            {"b": 0.6},
        ),
    }
    results = {}
    for name, (plant, F, reference, drift) in cases.items():
        kwargs = {} if controllers is None else {"controllers": controllers}
        target = None if out is None else Path(out) / name
        res = compare(
            plant, F, reference, drift=drift, dt=0.01, t_final=t_final, out=target, **kwargs
        )
        print(f"\n{name}: {len(res.rows)} runs in {res.seconds:.1f} s")
        print(res.table())
        for line in res.findings():
            print(f"- {line}")
        results[name] = res
        if plot:
            res.plot("drifted")
    if plot:
        import matplotlib.pyplot as plt

        plt.show()
    return results


if __name__ == "__main__":
    if os.environ.get("NIMC_EXAMPLES_QUICK", "0") not in ("", "0"):
        main(t_final=10.0, controllers=("exact", "fuzzy", "adaptive"))
    else:
        main()
