"""``nimc sweep``: a robustness map of controllers over plant parameters, on Dask."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

import numpy as np

from ..exceptions import InvalidParameterError
from ..experiments import (
    KINDS,
    check_sweep_folder,
    controller_summary,
    plant_controllers,
    plant_names,
    plant_spec,
    registered_controllers,
    sweep,
)
from ..filters import design_filter
from ._common import (
    SCALED_HELP,
    add_identification_options,
    load_plant,
    parse_u_limit,
    recipe_from_args,
    scaled_run,
)

__all__ = ["add_parser", "parse_params"]

CHOICES = ("exact", "fuzzy", "adaptive", "pidflc", "pid", "nmpc")


def _number(text: str, item: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise InvalidParameterError(f"--param {item!r}: {text!r} is not a finite number")
    return value


def parse_params(items: list[str] | None, samples: int | None) -> dict[str, Any]:
    """``--param`` values as :func:`~nimc_toolbox.experiments.sweep` takes them.

    A grid (no ``--samples``): ``NAME=LOW:HIGH:N`` (N linearly spaced values),
    ``NAME=LOW:HIGH:N:log`` (log-spaced), ``NAME=V1,V2,...`` or ``NAME=V``. With
    ``--samples``: ``NAME=LOW:HIGH`` or ``NAME=LOW:HIGH:log``.

    Returns
    -------
    dict
        Name -> list of values (grid) or (low, high[, "log"]) (samples).
    """
    if not items:
        raise InvalidParameterError("give at least one --param NAME=LOW:HIGH:N")
    out: dict[str, Any] = {}
    for item in items:
        name, sep, spec = item.partition("=")
        name = name.strip()
        if not sep or not name or not spec:
            raise InvalidParameterError(f"--param {item!r}: write NAME=LOW:HIGH:N, e.g. m=0.1:3:12")
        if name in out:
            raise InvalidParameterError(f"--param {name!r} is given twice")
        parts = spec.split(":")
        log = parts[-1] == "log"
        nums = parts[:-1] if log else parts
        if samples is not None:
            if len(nums) != 2:
                raise InvalidParameterError(
                    f"--param {item!r}: with --samples write NAME=LOW:HIGH[:log]"
                )
            lo, hi = (_number(p, item) for p in nums)
            out[name] = (lo, hi, "log") if log else (lo, hi)
        elif len(nums) == 3:
            lo, hi = _number(nums[0], item), _number(nums[1], item)
            try:
                n = int(nums[2])
            except ValueError:
                n = 0
            if n < 1 or (log and (lo <= 0 or hi <= 0)):
                raise InvalidParameterError(
                    f"--param {item!r}: N must be an integer >= 1 (and LOW, HIGH > 0 for log)"
                )
            values = np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)
            out[name] = [float(v) for v in values]
        elif len(nums) == 1 and not log:
            out[name] = [_number(v, item) for v in nums[0].split(",")]
        else:
            raise InvalidParameterError(
                f"--param {item!r}: write NAME=LOW:HIGH:N[:log] or NAME=V1,V2,..."
            )
    return out


def _positive_sd(text: str) -> float:
    """``--noise-sd``: a finite number > 0 (argparse reports a bad one with the flag)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a number (output units), got {text!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"a finite number > 0, got {text!r}")
    return value


def _same(a: Any, b: Any) -> bool:
    """Two SISO transfer functions with the same coefficients."""
    na, da = np.ravel(a.num[0][0]), np.ravel(a.den[0][0])
    nb, db = np.ravel(b.num[0][0]), np.ravel(b.den[0][0])
    return bool(
        na.shape == nb.shape
        and da.shape == db.shape
        and np.allclose(na, nb, rtol=1e-12, atol=0)
        and np.allclose(da, db, rtol=1e-12, atol=0)
    )


def _controllers(
    args: argparse.Namespace, kinds: list[str]
) -> tuple[Any, dict, float | None, tuple[float, float, Any]]:
    """(nominal plant, factories, default bound, (dt, t_final, reference)).

    For a registered plant or a plant file. The bound: 1.5 for a registered plant (as
    ``nimc reproduce``), None (simulate's rule in spans of the operating range) for a
    plant file. dt, t_final and the reference: as given, else in the filter's time
    scale (:func:`~nimc_toolbox.cli._common.scaled_run`).
    """
    if args.plant in plant_names():
        spec = plant_spec(args.plant)
        nominal = spec.plant(spec.tables[0])
        F = spec.filter
        if args.ts is not None:  # the dissertation's rule, as the plant's own filter
            F = design_filter(args.ts, 0.9 if args.zeta is None else args.zeta, rule="dissertation")
        custom = (
            args.region is not None
            or args.ident_samples is not None
            or args.u_limit is not None
            or args.noise_sd is not None
        )
        run = scaled_run(args, F, nominal.n_outputs)
        if _same(F, spec.filter) and run[0] == 0.01 and not custom:
            return nominal, registered_controllers(args.plant, kinds, progress=print), 1.5, run
        print(
            "--ts/--zeta/--dt/--region/--ident-samples/--u-limit/--noise-sd differ from "
            f"{args.plant}'s reproduction: its tuned baselines are kept, the fuzzy inverse "
            "is identified anew"
            + ("" if args.noise_sd is None else f", the NIMCs get noise_sd={args.noise_sd:g}")
        )
        factories = plant_controllers(
            nominal,
            F,
            kinds,
            structure=spec.structure,
            tuned=spec.tuned,
            progress=print,
            dt=run[0],
            recipe=recipe_from_args(args, dt=run[0], integrator=args.integrator),
            u_limit=parse_u_limit(args.u_limit),
            noise_sd=args.noise_sd,
        )
        return nominal, factories, 1.5, run
    nominal = load_plant(args.plant)
    if args.ts is None:
        raise InvalidParameterError("--ts is needed for a plant file (the filter's settling time)")
    zeta = None if nominal.order == 1 else (0.9 if args.zeta is None else args.zeta)
    F = design_filter(args.ts, zeta, order=nominal.order)
    run = scaled_run(args, F, nominal.n_outputs)
    factories = plant_controllers(
        nominal,
        F,
        kinds,
        reference=run[2],
        progress=print,
        dt=run[0],
        recipe=recipe_from_args(args, dt=run[0], integrator=args.integrator),
        u_limit=parse_u_limit(args.u_limit),
        noise_sd=args.noise_sd,
    )
    return nominal, factories, None, run


def run(args: argparse.Namespace) -> int:
    """Design the controllers once, run the sweep, print the summary and the files."""
    kinds = [k.strip() for k in args.controllers.split(",") if k.strip()]
    bad = [k for k in kinds if k not in CHOICES]
    if not kinds or bad:
        raise InvalidParameterError(f"--controllers: choose from {list(CHOICES)}, got {bad}")
    if args.samples is not None and args.samples < 1:
        raise InvalidParameterError(f"--samples must be >= 1, got {args.samples}")
    if args.workers is not None and args.workers < 1:
        raise InvalidParameterError(f"--workers must be >= 1, got {args.workers}")
    if args.serial and args.scheduler:
        raise InvalidParameterError("--serial and --scheduler exclude each other")
    params = parse_params(args.param, args.samples) if args.param else {}
    for flag, axis in (("noise", "noise_sd"), ("quantization", "quantization")):
        text = getattr(args, flag)
        if text is not None:
            if axis in params:
                raise InvalidParameterError(f"--{flag} and --param {axis}=... exclude each other")
            values = [_number(v, f"--{flag} {text}") for v in text.split(",") if v.strip()]
            if args.samples is not None:
                if len(values) != 2:
                    raise InvalidParameterError(f"--{flag} with --samples: write LOW,HIGH")
                params[axis] = tuple(values)
            else:
                params[axis] = values
    if not params:
        parse_params(None, args.samples)  # the message that asks for a --param
    check_sweep_folder(args.out)  # before the identification: a bad folder loses no work
    nominal, factories, bound, (dt, t_final, reference) = _controllers(args, kinds)
    client: Any = "serial" if args.serial else args.scheduler
    result = sweep(
        nominal,
        factories,
        params,
        reference,
        dt=dt,
        t_final=t_final,
        samples=args.samples,
        seed=args.seed,
        sampler=args.sampler,
        client=client,
        workers=args.workers,
        out=args.out,
        integrator=args.integrator,
        bound=bound if args.bound is None else args.bound,
        batch_size=args.batch_size,
        progress=not args.no_progress,
    )
    print(
        f"{len(result.table)} runs ({result.ran} now, {result.reused} from earlier parts) in "
        f"{result.seconds:.1f} s on {result.workers} worker(s)"
    )
    for r in controller_summary(result):
        print(
            f"  {r['controller']}: stable {r['stable']}/{r['runs']} ({r['tracking']} tracking), "
            f"diverged {r['diverged']}, "
            f"left the region or grew {r['unbounded']}, "
            f"failed {r['failed']}, median MSE {r['mse_median']:.3g}"
            + (
                f"; input outside the plant's input_range in {r['outside_input']} stable runs "
                f"(up to {r['outside_share_max']:.1%} of the samples: give --u-limit)"
                if r["outside_input"]
                else ""
            )
        )
    for kind, path in result.paths.items():
        print(f"wrote {path} ({kind})")
    failed = result.table["failed"].to_numpy(dtype=bool)
    if failed.size and failed.all():
        causes = result.table["cause"].value_counts()
        print(
            f"nimc sweep: every one of the {failed.size} runs raised (most often: "
            f"{causes.index[0]}); nothing was measured",
            file=sys.stderr,
        )
        return 1
    return 0


def add_parser(sub: Any) -> None:
    """Register ``nimc sweep`` on ``sub`` (the parser's ``add_subparsers()`` action)."""
    s = sub.add_parser(
        "sweep",
        help="map where controllers stay stable over a grid or samples of plant parameters",
        description="Run every controller at every point of a parameter grid (or of "
        "--samples points drawn in ranges) on a Dask cluster (a local one by default) and "
        "write results.parquet, results.csv, report.md, report.html and map.png into --out; "
        "the same command resumes an interrupted sweep. PLANT is a dissertation plant (its "
        "Table 4.1 plant, filter and tuned gains) or path/to/file.py:NAME (needs --ts).",
    )
    s.add_argument("plant", metavar="PLANT", help=f"one of {list(plant_names())} or file.py:NAME")
    s.add_argument(
        "--param",
        action="append",
        metavar="NAME=SPEC",
        help="LOW:HIGH:N[:log] or V1,V2,... (a grid); LOW:HIGH[:log] with --samples",
    )
    s.add_argument(
        "--controllers",
        default=",".join(KINDS),
        help=f"comma-separated, from {list(CHOICES)} (default {','.join(KINDS)})",
    )
    s.add_argument("--out", default="nimc_sweep", help="output folder (default nimc_sweep)")
    s.add_argument("--samples", type=int, help="draw N points in the ranges (Monte Carlo)")
    s.add_argument("--sampler", default="sobol", choices=["sobol", "lhs"])
    s.add_argument("--seed", type=int, default=0, help="seed of the samples and the tasks")
    g = s.add_argument_group("where the runs go")
    g.add_argument("--scheduler", metavar="ADDR", help="a running Dask scheduler, tcp://host:port")
    g.add_argument("--workers", type=int, help="worker processes of the local cluster")
    g.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    g.add_argument("--batch-size", type=int, help="runs per Dask task (default: automatic)")
    r = s.add_argument_group("every run")
    r.add_argument(
        "--t-final", type=float, help="horizon, in the plant's time unit (default: as --dt's)"
    )
    r.add_argument(
        "--dt",
        type=float,
        help=f"sampling period (plant time unit), of the identification too ({SCALED_HELP})",
    )
    add_identification_options(s, samples_flag="--ident-samples")
    r.add_argument(
        "--integrator",
        default="rk_checked",
        help="the plant's integrator (default rk_checked: RK4 checked against cvodes, compiled)",
    )
    r.add_argument("--reference", default="square", help="as nimc simulate's --reference")
    r.add_argument(
        "--u-limit",
        help="input saturation for every controller, its identification and tuning: "
        "U (|u| <= U) or LOW:HIGH, one per input",
    )
    r.add_argument(
        "--bound",
        type=float,
        help="divergence bound on |y| (default 1.5 for dissertation plants; for a plant file "
        "an output 1000 spans of its operating range beyond it)",
    )
    r.add_argument(
        "--ts", type=float, help="the filter's 2 %% settling time, in the plant's time unit"
    )
    r.add_argument("--zeta", type=float, help="the filter's damping (default 0.9)")
    n = s.add_argument_group("sensor (swept like a parameter)")
    n.add_argument(
        "--noise",
        metavar="SD1,SD2,...",
        help="measurement-noise sd values, an axis named noise_sd (LOW,HIGH with --samples)",
    )
    n.add_argument(
        "--quantization", metavar="Q1,Q2,...", help="quantiser steps, an axis named quantization"
    )
    n.add_argument(
        "--noise-sd",
        type=_positive_sd,
        metavar="SD",
        help="NIMC(noise_sd=SD) for every NIMC: designed for a sensor of this sd (output "
        "units; docs/sensors.md); the --noise axis varies the sensor the runs see",
    )
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=run)
