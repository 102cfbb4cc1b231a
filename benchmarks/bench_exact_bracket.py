"""The single-input exact inverse: bracketed search against the multi-start Newton search.

Two plants of a user trial whose input saturates (``tests/own_plants.py``): a piezo stage
behind tanh(v) in ms (x near 1e-5, v in [-3, 3]) and a second-order heater through
sqrt(max(P, 0)) in hours (T near 350 K, P in [0, 100]). "before" is main's path (the
multi-start Newton search: the inverse's ``bracket`` set to None, which is what main
runs), "after" the bracketed search (:func:`nimc_toolbox.plants.bracket_inverse`).

* per call: one :class:`~nimc_toolbox.plants.PlantInverse` call at a point inside the
  input's reach (warm: the previous call's root at the same point) and one beyond it
  (the search fails from every start, the bracket decides by its sign scan);
* per sample: the exact-inverse NIMC run on the drifted plant (the demand beyond reach
  on part of the run: verdict ``saturated``), on the Python path (``engine="numpy"``)
  and with ``engine="auto"`` (main fell back to Python; now compiled), all-in (set-up
  included).

Every run's verdict is checked against the one expected (``saturated``: the input
saturates where the demand is beyond its reach, the output tracks) before its time is
printed, and the before/after inputs are compared (largest difference printed).
Prints Markdown tables and the load average.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import NotTrackingError, best
from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.exceptions import NotInvertibleError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import PlantInverse
from tests.own_plants import piezo_stage, sqrt_heater

EXPECTED = "saturated"


def _case(name):
    if name == "piezo (tanh)":
        design = piezo_stage()
        return (
            design,
            design.with_parameters(w=2.6),
            design_filter(5.0, 0.9),
            0.05,
            30.0,
            (
                np.array([[1.0e-5, 0.0, 1.0e-5]]),
                np.array([[1.0e-5, 0.0, 2.0e-4]]),
            ),
        )
    design = sqrt_heater()
    return (
        design,
        design.with_parameters(g=8.0),
        design_filter(3.0, 0.9, order=2),
        0.02,
        20.0,
        (
            np.array([[350.0, 1.0, 2.0]]),
            np.array([[350.0, -20.0, -60.0]]),
        ),
    )


def _inverse(plant, bracket: bool) -> PlantInverse:
    inv = PlantInverse(plant)
    if not bracket:
        inv.bracket = None
    return inv


def _call(inv, D):
    try:
        return inv(D)
    except NotInvertibleError:
        return None


def _run(design, plant, F, dt, t_final, bracket, engine):
    inverse = ExactInverse(design)
    if not bracket:
        inverse._phi.bracket = None  # main's path
    t0 = time.perf_counter()
    res = simulate(plant, NIMC(F, inverse), "square", dt, t_final, engine=engine)
    seconds = time.perf_counter() - t0
    if res.verdict.kind.value != EXPECTED:
        raise NotTrackingError(
            f"{plant.name}: the run's verdict is {res.verdict.kind.value!r} "
            f"({res.verdict.reason}), expected {EXPECTED!r}: no time is reported"
        )
    return res, seconds / (len(res.t) - 1)


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.2f} (1 min)\n")
    print("| plant | what | before (multi-start) | after (bracket) | unit |")
    print("| --- | --- | ---: | ---: | --- |")
    for name in ("piezo (tanh)", "heater (sqrt)"):
        design, plant, F, dt, t_final, (inside, beyond) = _case(name)
        for label, D, number in (("call inside reach (warm)", inside, 200),
                                 ("call beyond reach", beyond, 5)):  # fmt: skip
            times = []
            for bracket in (False, True):
                inv = _inverse(design, bracket)
                _call(inv, D)  # built, warm
                times.append(best(lambda inv=inv, D=D: _call(inv, D), number, repeat=3) * 1e6)
            print(f"| {name} | {label} | {times[0]:.1f} | {times[1]:.1f} | µs |")
        rows, runs = [], {}
        for engine in ("numpy", "auto"):
            per = []
            for bracket in (False, True):
                res, seconds = _run(design, plant, F, dt, t_final, bracket, engine)
                runs[engine, bracket] = res
                per.append(seconds * 1e3)
            engines = f"{runs[engine, False].meta['engine'][:6]} → {res.meta['engine'][:6]}"
            rows.append(
                f"| {name} | NIMC run, engine={engine} ({engines}) | {per[0]:.3f} | "
                f"{per[1]:.3f} | ms/sample |"
            )
        print("\n".join(rows))
        du = max(
            float(np.max(np.abs(runs[e, True].u - runs[e, False].u))) for e in ("numpy", "auto")
        )
        sat = [float(np.mean(runs["numpy", b].signals["saturated"])) for b in (False, True)]
        mse = [float(runs["numpy", b].mse[0]) for b in (False, True)]
        print(f"| {name} | share of samples saturated | {sat[0]:.3f} | {sat[1]:.3f} | |")
        print(f"| {name} | MSE | {mse[0]:.3g} | {mse[1]:.3g} | {design.outputs[0]}² |")
        print(f"| {name} | max abs u after − before | | {du:.2g} | {design.inputs[0]} |")


if __name__ == "__main__":
    main()
