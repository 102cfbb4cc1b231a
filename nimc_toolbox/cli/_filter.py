"""``nimc filter``: design F(s) from a settling-time/damping spec and show what it does."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from ..filters import DiscreteFilter, design_filter, filter_report
from ._common import check_outputs, save_figure

__all__ = ["add_parser"]


def _poly(coeffs: np.ndarray, var: str) -> str:
    n = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        p = n - i
        mono = "" if p == 0 else (var if p == 1 else f"{var}^{p}")
        terms.append(f"{c:.6g}" + (f" {mono}" if mono else "") if c != 1 or not mono else mono)
    return " + ".join(terms).replace("+ -", "- ")


def run(args: argparse.Namespace) -> int:
    """Print F(s), its measured metrics, optionally F(z) and a plot."""
    check_outputs(args)
    zeta = args.zeta
    if args.order >= 2 and zeta is None and args.overshoot is None:
        zeta = 0.9  # the dissertation's damping (eq 4.2)
    F = design_filter(args.ts, zeta, overshoot=args.overshoot, order=args.order, rule=args.rule)
    num = np.ravel(F.num[0][0])
    den = np.ravel(F.den[0][0])
    print(f"F(s) = {_poly(num, 's')} / ({_poly(den, 's')})   [rule={args.rule}]")
    report = filter_report(F, args.ts, zeta, overshoot=args.overshoot, time_unit=args.time_unit)
    print(report)
    if args.dt is not None:
        block = DiscreteFilter(F, args.dt, method=args.method)
        Fz = block.discrete[0]
        print(f"\nF(z), dt = {args.dt} {report.time_unit}, {args.method}:")
        print(f"  num: {np.array2string(np.ravel(Fz.num[0][0]), precision=8)}")
        print(f"  den: {np.array2string(np.ravel(Fz.den[0][0]), precision=8)}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        ax = report.plot()
        save_figure(ax.figure, args.plot, overwrite=args.overwrite, dpi=120)
    return 0


def add_parser(sub: Any) -> None:
    """Register ``nimc filter``."""
    f = sub.add_parser(
        "filter",
        help="design a reference filter from a settling-time/damping spec",
        description="Design F(s) from ts and zeta (or overshoot), print it, its discrete "
        "coefficients and its measured step metrics beside the spec.",
    )
    f.add_argument("--ts", type=float, required=True, help="2 %% settling time, in --time-unit")
    f.add_argument(
        "--time-unit",
        default="s",
        help="the plant's time unit, for the text and plot (default s; e.g. h, ms)",
    )
    f.add_argument("--zeta", type=float, help="damping ratio (default 0.9 if no --overshoot)")
    f.add_argument("--overshoot", type=float, help="max overshoot (percent), instead of --zeta")
    f.add_argument(
        "--rule",
        choices=["exact", "dissertation"],
        default="exact",
        help="exact: measured ts equals the spec; dissertation: wn = 4/(zeta ts)",
    )
    f.add_argument("--order", type=int, default=2, help="filter order (default 2)")
    f.add_argument(
        "--dt", type=float, help="sampling period for the discrete coefficients, in --time-unit"
    )
    f.add_argument(
        "--method",
        choices=["backward_diff", "zoh", "tustin"],
        default="backward_diff",
        help="discretisation (default backward_diff, eq 3.31)",
    )
    f.add_argument("--plot", metavar="FILE", help="write the step response plot (PNG)")
    f.add_argument("--overwrite", action="store_true", help="replace a plot file that exists")
    f.set_defaults(func=run)
