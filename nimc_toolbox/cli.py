"""The ``nimc`` command line."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections.abc import Sequence

import numpy as np

from ._version import __version__
from .controllers import Adaptation
from .exceptions import InvalidParameterError, NimcError, RLSWindupWarning
from .experiments import (
    SETTINGS,
    build_controller,
    identify_for,
    plant_names,
    reproduce,
    scenario,
    setting_name,
)
from .filters import DiscreteFilter, design_filter, filter_report
from .simulation import simulate

__all__ = ["build_parser", "main"]


def _poly(coeffs: np.ndarray, var: str) -> str:
    n = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        p = n - i
        mono = "" if p == 0 else (var if p == 1 else f"{var}^{p}")
        terms.append(f"{c:.6g}" + (f" {mono}" if mono else "") if c != 1 or not mono else mono)
    return " + ".join(terms).replace("+ -", "- ")


def _cmd_filter(args: argparse.Namespace) -> int:
    zeta = args.zeta
    if args.order >= 2 and zeta is None and args.overshoot is None:
        zeta = 0.9  # the seed's damping (eq 4.2)
    F = design_filter(args.ts, zeta, overshoot=args.overshoot, order=args.order, rule=args.rule)
    num = np.ravel(F.num[0][0])
    den = np.ravel(F.den[0][0])
    print(f"F(s) = {_poly(num, 's')} / ({_poly(den, 's')})   [rule={args.rule}]")
    report = filter_report(F, args.ts, zeta, overshoot=args.overshoot)
    print(report)
    if args.dt is not None:
        block = DiscreteFilter(F, args.dt, method=args.method)
        Fz = block.discrete[0]
        print(f"\nF(z), dt = {args.dt} s, {args.method}:")
        print(f"  num: {np.array2string(np.ravel(Fz.num[0][0]), precision=8)}")
        print(f"  den: {np.array2string(np.ravel(Fz.den[0][0]), precision=8)}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        ax = report.plot()
        ax.figure.savefig(args.plot, dpi=120, bbox_inches="tight")
        print(f"\nwrote {args.plot}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    subsets = {}
    if args.quick:
        subsets = {"settings": ("dissertation",), "plants": ("pendulum",)}
    rep, paths = reproduce(args.out, t_final=args.t_final, progress=not args.no_progress, **subsets)
    print(f"{len(rep.runs)} runs in {rep.seconds:.1f} s")
    for kind, path in paths.items():
        print(f"wrote {path} ({kind})")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    with warnings.catch_warnings():  # the RLS wind-up guard may warn in adaptive runs
        warnings.simplefilter("ignore", RLSWindupWarning)
        return _simulate_one(args)


def _simulate_one(args: argparse.Namespace) -> int:
    sc = scenario(f"{args.scenario}/{args.plant}")
    setting = setting_name(args.setting)
    setting_form, setting_integ = SETTINGS[setting]
    form = args.formulation or setting_form
    integ = args.integrator or setting_integ
    ident = None
    if args.controller == "fuzzy":
        ident = identify_for(sc.spec, setting, formulation=form, integrator=integ)
    if args.adaptive and args.controller not in ("fuzzy", "exact"):
        raise InvalidParameterError("--adaptive applies to the NIMC controllers (fuzzy, exact)")
    controller = build_controller(
        args.controller,
        sc,
        setting,
        ident,
        adaptation=Adaptation() if args.adaptive else None,
        formulation=form,
    )
    res = simulate(
        sc.plant,
        controller,
        sc.reference,
        sc.dt,
        args.t_final,
        integ,
        bound=args.bound,
        progress=not args.no_progress,
    )
    status = f"unstable at {res.t_diverged:.3g} s ({res.cause})" if res.diverged else "stable"
    print(
        f"{sc.name} {args.controller}{' adaptive' if args.adaptive else ''} "
        f"[{form}, {integ}]: MSE {np.array2string(res.mse, precision=4)}; {status}"
    )
    for ch, m in res.metrics().items():
        print(
            f"  {ch}: settling {m['settling_time']:.3g} s, overshoot {m['overshoot']:.3g} %, "
            f"RMS input {m['effort_rms']:.3g}"
        )
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        res.plot().savefig(args.plot, dpi=100)
        print(f"wrote {args.plot}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                {
                    "scenario": sc.name,
                    "controller": args.controller,
                    "adaptive": args.adaptive,
                    "formulation": form,
                    "integrator": integ,
                    "mse": [None if not np.isfinite(m) else float(m) for m in res.mse],
                    "diverged": res.diverged,
                    "t_diverged": res.t_diverged,
                    "cause": res.cause,
                    "metrics": res.metrics(),
                },
                fh,
                indent=1,
                default=lambda x: None,
            )
        print(f"wrote {args.json}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``nimc`` argument parser with one sub-command per job."""
    parser = argparse.ArgumentParser(
        prog="nimc", description="Adaptive fuzzy nonlinear internal model control toolbox."
    )
    parser.add_argument("--version", action="version", version=f"nimc_toolbox {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    f = sub.add_parser(
        "filter",
        help="design a reference filter from a settling-time/damping spec",
        description="Design F(s) from ts and zeta (or overshoot), print it, its discrete "
        "coefficients and its measured step metrics beside the spec.",
    )
    f.add_argument("--ts", type=float, required=True, help="2 %% settling time (s)")
    f.add_argument("--zeta", type=float, help="damping ratio (default 0.9 if no --overshoot)")
    f.add_argument("--overshoot", type=float, help="max overshoot (percent), instead of --zeta")
    f.add_argument(
        "--rule",
        choices=["exact", "dissertation", "seed"],
        default="exact",
        help="exact: measured ts equals the spec; dissertation: wn = 4/(zeta ts) ('seed' is "
        "its old name)",
    )
    f.add_argument("--order", type=int, default=2, help="filter order (default 2)")
    f.add_argument("--dt", type=float, help="sampling period for the discrete coefficients (s)")
    f.add_argument(
        "--method",
        choices=["backward_diff", "zoh", "tustin"],
        default="backward_diff",
        help="discretisation (default backward_diff, eq 3.31)",
    )
    f.add_argument("--plot", metavar="FILE", help="write the step response plot (PNG)")
    f.set_defaults(func=_cmd_filter)

    r = sub.add_parser(
        "reproduce",
        help="reproduce chapter 4 and write a report",
        description="Run every scenario of Tables 4.1-4.3 with the fuzzy, "
        "adaptive fuzzy and exact-inverse NIMC and the tuned PID-FLC and PID, "
        "in the seed and the realistic setting; write report.md, report.html, "
        "results.json and figures.",
    )
    r.add_argument("--out", default="nimc_results", help="output directory (default nimc_results)")
    r.add_argument("--t-final", type=float, default=20.0, help="horizon of every run (s)")
    r.add_argument("--quick", action="store_true", help="one plant, seed setting (a smoke run)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_reproduce)

    s = sub.add_parser("simulate", help="run one scenario with one controller")
    s.add_argument("plant", choices=list(plant_names()))
    s.add_argument(
        "--scenario",
        default="4.1",
        choices=["4.1", "4.2", "4.3"],
        help="parameter table (default 4.1)",
    )
    s.add_argument("--controller", default="fuzzy", choices=["fuzzy", "exact", "pidflc", "pid"])
    s.add_argument("--adaptive", action="store_true", help="the adaptive strategy (NIMC only)")
    s.add_argument(
        "--setting",
        default="realistic",
        choices=["realistic", "dissertation", "seed"],
        help="realistic (robust formulation, ZOH, cvodes) or dissertation (eq 3.26 on the "
        "backward-difference discretisation; 'seed' is its old name)",
    )
    s.add_argument("--integrator", help="override the setting's integrator")
    s.add_argument(
        "--formulation", choices=["robust", "dissertation"], help="override the formulation"
    )
    s.add_argument("--t-final", type=float, default=20.0)
    s.add_argument("--bound", type=float, default=1.5, help="divergence bound on |y|")
    s.add_argument("--plot", metavar="FILE", help="write the Fig. 4.10-style plot (PNG)")
    s.add_argument("--json", metavar="FILE", help="write the numbers as JSON")
    s.add_argument("--no-progress", action="store_true")
    s.set_defaults(func=_cmd_simulate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``nimc`` command; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except NimcError as exc:  # bad input: a one-line message, not a traceback
        print(f"nimc {args.command}: error: {exc}", file=sys.stderr)
        return 2
