"""Issue 26's goals, measured: each NIMC × sensor, with today's defaults and with ``noise_sd``.

Cases (the plant the loop runs on, the inverse's design):

* **4.2, 4.3**: the pendulum of Tables 4.2 and 4.3, controllers designed on Table 4.1
  (the exact inverse of the 4.1 model; the fuzzy inverse identified as the reproduction
  does), ``design_filter(1.5, 0.9)``, Δt = 0.01 s, ±0.2 rad square of period 10 s over
  20 s; sensors: none, white noise 1e-4 and 1e-3 rad, a 1e-3 rad quantiser.
* **tank** (order 1, level in m over [0.8, 1.6], ``benchmarks/noise_own_plants.py``) and
  **si_small** (order 2, x in [5, 15] mm, Δt = 1 ms, ``examples/new_user_plants.py``),
  each run on its drifted plant with inverses identified on the nominal one as
  :func:`~nimc_toolbox.compare` does; **stage** (order 2, a micro-stage in ms,
  ``examples/noisy_micro_stage.py``, Δt 0.1 ms, drifted c 0.8 -> 1.2, g 0.01 -> 0.008);
  **valve** (order 2, x in [0.5, 1.5] mm in ms, force through u|u|, u in [0, 2], drifted
  c 0.9 -> 1.2, g 3e-4 -> 2.5e-4) and **furnace** (order 1, T in [1150, 1250] K in
  hours through a duty in [0, 1], drifted h 1 -> 1.3), both with ``u_limit`` at their
  input ranges; sensors: none, noise at 1 % of the operating span,
  a quantiser of 1 % of the span.

Controllers: exact NIMC, fuzzy NIMC, adaptive fuzzy NIMC (``Adaptation()``, the literal
§3.8 strategy, as ``nimc reproduce`` runs it), each with the defaults
("default": finite differences) and with ``NIMC(..., noise_sd=σ)`` ("noise_sd"; σ the
noise sd, Δ/sqrt(12) for a quantiser; on the clean sensor the largest noise level, so
that row is the same settings without noise). MSE is against the true output (divided by the
span² on the own plants); u_tv the input's total variation; chatter the fraction of
samples where the input's rate flips sign (``effort_metrics``).

Run: ``PYTHONPATH=. python benchmarks/noise_goals.py [case ...]`` (about 4 minutes on one
core); prints a markdown table.
"""

from __future__ import annotations

import copy
import math
import sys
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

import nimc_toolbox as nt
from nimc_toolbox.controllers import NIMC, Adaptation, ExactInverse
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.experiments.reproduction._builders import identify_for
from nimc_toolbox.experiments.reproduction._specs import plant_spec
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant, seed_plant
from nimc_toolbox.references import square

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from new_user_plants import si_small
from noisy_micro_stage import stage

KINDS = ("exact", "fuzzy", "adaptive")


def tank() -> Plant:
    """The README's tank (as ``benchmarks/noise_own_plants.py``)."""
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


def valve() -> Plant:
    """A valve in ms: x'' + c x' + k x = g u|u|, x in [0.5, 1.5] mm, u in [0, 2]."""
    return Plant(
        lambda d, u, p: d[2] + p.c * d[1] + p.k * d[0] - p.g * u[0] * ca.fabs(u[0]),
        order=2,
        outputs=["x"],
        inputs=["u"],
        parameters={"c": 0.9, "k": 0.3, "g": 3e-4},
        operating_range=[(0.5e-3, 1.5e-3)],
        input_range=[(0.0, 2.0)],
        time_unit="ms",
        name="valve",
    )


def furnace() -> Plant:
    """A furnace in hours: T' = P u - h (T - 300) - r ((T/1000)^4 - 0.3^4), duty in [0, 1]."""
    return Plant(
        lambda d, u, p: (
            d[1] - p.P * u[0] + p.h * (d[0] - 300.0) + p.r * ((d[0] / 1000.0) ** 4 - 0.0081)
        ),
        order=1,
        outputs=["T"],
        inputs=["duty"],
        parameters={"P": 4000.0, "h": 1.0, "r": 300.0},
        operating_range=[(1150.0, 1250.0)],
        input_range=[(0.0, 1.0)],
        time_unit="h",
        name="furnace",
    )


def pendulum_case(table: str) -> dict:
    design = seed_plant("pendulum", "4.1")
    return {
        "plant": seed_plant("pendulum", table),
        "design": design,
        "inverse": identify_for(plant_spec("pendulum"), "realistic").inverse,
        "filter": design_filter(1.5, 0.9),
        "reference": square(-0.2, 0.2, 10.0),
        "dt": 0.01,
        "t_final": 20.0,
        "span": 1.0,  # MSE in rad² as the table
        "sensors": [
            ("0", 0.0, None),
            ("sd 1e-4", 1e-4, None),
            ("sd 1e-3", 1e-3, None),
            ("Q 1e-3", 0.0, 1e-3),
        ],
    }


def own_case(cfg: dict) -> dict:
    plant, F = cfg["plant"], cfg["filter"]
    span = float(np.diff(np.asarray(plant.operating_range, dtype=float)[0])[0])
    ident = identify(plant, F, IdentificationRecipe(dt=cfg["dt"], integrator="rk"))
    return {
        "plant": plant.with_parameters(**cfg["drift"]),
        "design": plant,
        "inverse": ident.inverse,
        "filter": F,
        "reference": cfg["reference"],
        "dt": cfg["dt"],
        "t_final": cfg["t_final"],
        "span": span,
        "u_limit": cfg.get("u_limit"),
        "sensors": [
            ("0", 0.0, None),
            ("noise 1 %", 0.01 * span, None),
            ("Q 1 %", 0.0, 0.01 * span),
        ],
    }


CASES = {
    "4.2": lambda: pendulum_case("4.2"),
    "4.3": lambda: pendulum_case("4.3"),
    "tank": lambda: own_case(
        {
            "plant": tank(),
            "filter": design_filter(2.0, order=1),
            "reference": square(0.8, 1.6, 10.0),
            "dt": 0.01,
            "t_final": 20.0,
            "drift": {"k": 0.7},
        }
    ),
    "si_small": lambda: own_case(si_small()),
    "stage": lambda: own_case(
        {
            "plant": stage(),
            "filter": design_filter(10.0, 0.9),
            "reference": square(6e-3, 1.4e-2, 40.0),
            "dt": 0.1,
            "t_final": 120.0,
            "drift": {"c": 1.2, "g": 0.008},
        }
    ),
    "valve": lambda: own_case(
        {
            "plant": valve(),
            "filter": design_filter(8.0, 0.9),
            "reference": square(0.7e-3, 1.3e-3, 40.0),
            "dt": 0.1,
            "t_final": 80.0,
            "drift": {"c": 1.2, "g": 2.5e-4},
            "u_limit": [(0.0, 2.0)],
        }
    ),
    "furnace": lambda: own_case(
        {
            "plant": furnace(),
            "filter": design_filter(1.0, order=1),
            "reference": square(1170.0, 1230.0, 4.0),
            "dt": 0.01,
            "t_final": 8.0,
            "drift": {"h": 1.3},
            "u_limit": [(0.0, 1.0)],
        }
    ),
}


def controller(case: dict, kind: str, noise_sd: float | None) -> NIMC:
    inv = ExactInverse(case["design"]) if kind == "exact" else copy.deepcopy(case["inverse"])
    adaptation = Adaptation() if kind == "adaptive" else None
    u_limit = case.get("u_limit")
    return NIMC(case["filter"], inv, adaptation=adaptation, noise_sd=noise_sd, u_limit=u_limit)


def run(case: dict, kind: str, sd: float, quant: float | None, knob: bool) -> dict:
    sigma = sd if sd else (quant / math.sqrt(12.0) if quant else 0.0)
    if knob and not sigma:  # noise_sd's settings on a clean sensor: the largest level's
        sigma = max(s for _, s, _ in case["sensors"])
    return run_controller(case, controller(case, kind, sigma if knob else None), sd, quant)


def run_controller(case: dict, c: object, sd: float, quant: float | None) -> dict:
    """One seeded run of ``c`` on the case's plant through its sensor: the row's numbers."""
    res = nt.simulate(
        case["plant"],
        c,
        case["reference"],
        case["dt"],
        case["t_final"],
        "rk",
        measurement_noise=sd or None,
        quantization=quant,
        seed=1,
    )
    m = res.metrics()[case["plant"].outputs[0]]
    return {
        "mse": math.inf if res.diverged else float(res.mse[0]) / case["span"] ** 2,
        "u_peak": m["u_peak"],
        "u_tv": m["u_tv"],
        "chatter": m["chatter"],
    }


def main(cases: tuple[str, ...] = tuple(CASES)) -> list[dict]:
    rows = []
    print("| case | controller | settings | sensor | MSE | u_peak | u_tv | chatter |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            case = CASES[name]()
            for kind in KINDS:
                for knob in (False, True):
                    for label, sd, quant in case["sensors"]:
                        r = run(case, kind, sd, quant, knob)
                        row = {
                            "case": name,
                            "kind": kind,
                            "settings": "noise_sd" if knob else "default",
                            "sensor": label,
                        }
                        rows.append(row | r)
                        print(
                            f"| {name} | {kind} | {row['settings']} | {label} | "
                            f"{r['mse']:.3g} | {r['u_peak']:.3g} | {r['u_tv']:.3g} | "
                            f"{r['chatter']:.3f} |",
                            flush=True,
                        )
    return rows


if __name__ == "__main__":
    main(tuple(sys.argv[1:]) or tuple(CASES))
