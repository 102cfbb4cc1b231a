"""``nimc compare``: every controller on a plant file, nominal and drifted, one report."""

from __future__ import annotations

import argparse
import warnings
from typing import Any

from ..exceptions import InvalidParameterError
from ..experiments import COMPARE_CONTROLLERS, EXTRA_CONTROLLERS, compare
from ..filters import design_filter
from ._common import (
    SCALED_HELP,
    add_identification_options,
    add_inverse_option,
    add_sensor_options,
    check_outputs,
    load_inverse,
    load_plant,
    noise_sd_arg,
    parse_u_limit,
    recipe_from_args,
    scaled_run,
    write_json,
)
from ._simulate import parse_drift

__all__ = ["add_parser"]


def run(args: argparse.Namespace) -> int:
    """Compare the controllers and print the table; write the report with --out."""
    check_outputs(args)
    plant = load_plant(args.plant)
    zeta = None if plant.order == 1 else (0.9 if args.zeta is None else args.zeta)
    F = design_filter(args.ts, zeta, order=plant.order)
    controllers = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    known = COMPARE_CONTROLLERS + EXTRA_CONTROLLERS
    unknown = [c for c in controllers if c not in known]
    if unknown:
        raise InvalidParameterError(f"--controllers: unknown {unknown}; choose from {list(known)}")
    inverse = load_inverse(args.inverse, plant) if args.inverse else None
    dt, t_final, reference = scaled_run(args, F, plant.n_outputs)
    with warnings.catch_warnings():
        if args.no_progress:
            warnings.simplefilter("ignore")
        result = compare(
            plant,
            F,
            reference,
            drift=parse_drift(args.drift),
            dt=dt,
            t_final=t_final,
            u_limit=parse_u_limit(args.u_limit),
            out=args.out,
            integrator=args.integrator,
            controllers=controllers,
            nmpc_solver=args.nmpc_solver,
            progress=not args.no_progress,
            workers=args.workers,
            overwrite=args.overwrite,
            measurement_noise=args.noise,
            quantization=args.quantization,
            seed=args.noise_seed,
            estimator=args.estimator,
            noise_sd=args.noise_sd if args.noise_sd == "auto" else noise_sd_arg(args),
            recipe=recipe_from_args(args, integrator=args.integrator, dt=dt),
            inverse=inverse,
        )
    print(result.table())
    print()
    if result.noise_table():
        print(result.noise_table())
        print()
    for line in result.findings():
        print(f"- {line}")
    procs = f"{result.workers} process{'es' if result.workers > 1 else ''}"
    st, unit = result.settings, result.settings.get("time_unit") or "s"
    print(
        f"\n{len(result.rows)} runs in {result.seconds:.1f} s ({procs}); dt = {st['dt']:g} "
        f"{unit}, horizon {st['t_final']:g} {unit}, reference {st['reference']}"
    )
    if args.out:
        print(f"wrote {args.out}/report.md, report.html, results.json and figures")
    if args.json:
        write_json(
            args.json,
            {"rows": result.to_records(), "design": result.design, "settings": result.settings},
            overwrite=args.overwrite,
        )
    return 0


def add_parser(sub: Any) -> None:
    """Register ``nimc compare``."""
    c = sub.add_parser(
        "compare",
        help="every controller on your plant, nominal and drifted",
        description="Run the exact-inverse, fuzzy and adaptive fuzzy NIMC, a tuned "
        "PID-FLC and PID and the NMPC on PLANT (path/to/file.py:NAME defining a Plant or a "
        "function returning one), designed on the nominal plant, on it and on the --drift'ed "
        "plant; "
        "print one table (MSE, settling, overshoot, input peak/rms/total variation, "
        "chatter, saturation, input outside its limits, divergence, time per sample, the "
        "NMPC's failed solves and solve time) and write a report with --out.",
    )
    c.add_argument("plant", metavar="PLANT", help="path/to/file.py:NAME")
    c.add_argument(
        "--ts",
        type=float,
        required=True,
        help="the filter's 2 %% settling time, in the plant's time unit",
    )
    c.add_argument("--zeta", type=float, help="the filter's damping (default 0.9)")
    c.add_argument(
        "--reference",
        default="square",
        help="square:LOW:HIGH:PERIOD, sine:OFFSET:AMPLITUDE:PERIOD, steps:T=L,... or a name",
    )
    c.add_argument("--drift", action="append", metavar="NAME=VALUE", help="the drifted plant")
    c.add_argument(
        "--u-limit",
        help="input saturation for every controller: U (|u| <= U) or LOW:HIGH, one per input",
    )
    c.add_argument(
        "--nmpc-solver",
        choices=["sqp-rti", "ipopt"],
        default="sqp-rti",
        help="the NMPC's solver (default sqp-rti, the real-time iteration)",
    )
    c.add_argument(
        "--dt", type=float, help=f"sampling period, in the plant's time unit ({SCALED_HELP})"
    )
    c.add_argument(
        "--t-final", type=float, help="horizon, in the plant's time unit (default: as --dt's)"
    )
    c.add_argument(
        "--integrator",
        default="rk_checked",
        help="plant integrator (default rk_checked: RK4 checked against cvodes, compiled)",
    )
    c.add_argument(
        "--controllers",
        default=",".join(COMPARE_CONTROLLERS),
        help=f"comma-separated subset of {','.join(COMPARE_CONTROLLERS + EXTRA_CONTROLLERS)}",
    )
    add_identification_options(c)
    add_inverse_option(c)
    c.add_argument("--out", metavar="DIR", help="write report.md, report.html, results.json")
    c.add_argument("--json", metavar="FILE", help="write the rows as strict JSON")
    c.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a --json file that exists; write --out beside files of yours (kept)",
    )
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.add_argument(
        "--workers",
        type=int,
        help="processes the runs share: 1 (one process) or 2 (default on Linux with 2 cores)",
    )
    add_sensor_options(c, noise_aware=True)
    c.set_defaults(func=run)
