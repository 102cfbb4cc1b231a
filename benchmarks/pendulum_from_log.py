"""The dissertation's inverted pendulum learned from a log of its own Table 4.1 run.

Issue 30's second done-when: identify the pendulum's fuzzy inverse from a log alone
and compare the Table 4.1 / 4.2 figures (the fuzzy and the adaptive fuzzy NIMC's MSE)
with those of today's model-based identification
(:func:`nimc_toolbox.experiments.identify_for`).

The log: the Table 4.1 run (its square reference, dt, 20 s) of the PID with the
shipped tuned gains (the stabilising controller a user of the rig would have), on
the Table 4.1 plant, the sensor noisy at ``--noise`` (default 1 %) of the operating
span; the PID sees the noisy sensor and the log keeps it. The log goes to
:func:`nimc_toolbox.design.identify_from_data` with ``closed_loop=True``, the order
found from the data (``--order 2`` gives it). Both inverses then run the Table 4.1
and 4.2 scenarios in the realistic setting (the robust formulation, whose features
the log's are; CVODES), as ``nimc reproduce`` runs them
(:func:`~nimc_toolbox.experiments.reproduction._reproduction.run_scenario`).

Run: ``PYTHONPATH=$PWD python benchmarks/pendulum_from_log.py [--noise 0.01] [--order auto]``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from nimc_toolbox.design import IdentificationData, identify_from_data
from nimc_toolbox.experiments import build_controller, identify_for, plant_spec, scenario
from nimc_toolbox.experiments.reproduction._reproduction import run_scenario
from nimc_toolbox.filters import design_filter
from nimc_toolbox.simulation import simulate

PLANT = "inverted_pendulum"
SETTING = "realistic"
INTEGRATOR = "cvodes"


def pendulum_log(noise: float, seed: int = 1) -> IdentificationData:
    """The Table 4.1 run of the shipped PID, sensor noise at ``noise`` of the span."""
    sc = scenario(f"4.1/{PLANT}")
    pid = build_controller("pid", sc, SETTING)
    lo, hi = sc.plant.operating_range[0]
    sd = noise * (hi - lo) if noise > 0 else None
    res = simulate(
        sc.plant, pid, sc.reference, sc.dt, sc.t_final, INTEGRATOR, measurement_noise=sd, seed=seed
    )
    return IdentificationData.from_simresult(res, source="Table 4.1 PID run")


def table_mse(ident: object) -> dict[tuple[str, str], float]:
    """(table, controller) -> MSE of the fuzzy and adaptive NIMC with this inverse."""
    out = {}
    for table in ("4.1", "4.2"):
        sc = scenario(f"{table}/{PLANT}")
        for kind in ("fuzzy", "adaptive"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                c = build_controller(kind, sc, SETTING, ident)
                res = run_scenario(sc.plant, c, sc, INTEGRATOR)
            out[table, kind] = float(np.mean(res.mse))  # inf where the run left its band
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise", type=float, default=0.01)
    ap.add_argument("--order", default="auto")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    spec = plant_spec(PLANT)
    t0 = time.perf_counter()
    model = identify_for(spec, SETTING)
    print(f"model-based identification {time.perf_counter() - t0:.1f} s", flush=True)
    data = pendulum_log(args.noise, args.seed)
    order = args.order if args.order == "auto" else int(args.order)
    t0 = time.perf_counter()
    filt = spec.filter if order != "auto" else design_filter(1.0, 0.9, order=4)
    learned = identify_from_data(data, filt, order=order, closed_loop=True)
    print(
        f"from the log ({data.y.shape[0]} samples, noise {args.noise:g} of span): order "
        f"{learned.order}"
        + (f" ({learned.selection.rule})" if learned.selection else "")
        + f"; held-out u rms {learned.validation_rms[0]:.3g}, window {learned.window}, "
        f"{time.perf_counter() - t0:.1f} s",
        flush=True,
    )
    if learned.order != spec.plant(spec.tables[0]).order:
        learned = identify_from_data(data, spec.filter, order=2, closed_loop=True)
        print(f"  at the true order 2: held-out u rms {learned.validation_rms[0]:.3g}")
    a, b = table_mse(model), table_mse(learned)
    print("\n| table | controller | MSE, model-based inverse | MSE, inverse from the log | ratio |")
    print("| --- | --- | --- | --- | --- |")
    for key in a:
        print(f"| {key[0]} | {key[1]} | {a[key]:.3g} | {b[key]:.3g} | {b[key] / a[key]:.3g} |")


if __name__ == "__main__":
    main()
