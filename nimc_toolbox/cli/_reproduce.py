"""``nimc reproduce``: every chapter-4 scenario with every controller, and the report."""

from __future__ import annotations

import argparse
import sys
import warnings
from collections import Counter
from typing import Any

from ..experiments import CONTROLLERS, NMPC_SETTINGS, default_processes, reproduce

__all__ = ["add_parser", "warning_lines"]

WARNING_WIDTH = 150
"""Characters of a warning's text kept in its summary line."""


def warning_lines(caught: list[warnings.WarningMessage]) -> list[str]:
    """One line per kind of warning the runs raised: its category, count and text.

    The dissertation's recipe gives the robot's 3125-rule fits warnings of rank
    (expected for that recipe); a line each at the end instead of their full texts in
    the middle of the progress bar.

    Parameters
    ----------
    caught : list of warnings.WarningMessage
        What :func:`warnings.catch_warnings` recorded.

    Returns
    -------
    list of str
        ``"IllConditionedWarning x2: identify: model 0 ..."``, in order of first
        appearance (texts cut at :data:`WARNING_WIDTH` characters).
    """
    counts: Counter[tuple[str, str]] = Counter()
    for w in caught:
        text = " ".join(str(w.message).split())
        if len(text) > WARNING_WIDTH:
            text = text[: WARNING_WIDTH - 1] + "…"
        counts[(w.category.__name__, text)] += 1
    return [f"{name} x{n}: {text}" for (name, text), n in counts.items()]


def run(args: argparse.Namespace) -> int:
    """Run the reproduction and write the report folder."""
    subsets: dict[str, Any] = {}
    if args.quick:
        subsets = {"settings": ("dissertation",), "plants": ("pendulum",)}
    if args.no_nmpc:
        subsets["controllers"] = tuple(c for c in CONTROLLERS if c != "nmpc")
    with warnings.catch_warnings(record=True) as caught:  # the filters stay the caller's
        try:
            rep, paths = reproduce(
                args.out,
                t_final=args.t_final,
                progress=not args.no_progress,
                ablations=not args.no_ablations,
                workers=args.workers,
                client=args.scheduler,
                overwrite=args.overwrite,
                processes=_processes(args),
                **subsets,
            )
        except BaseException:  # a failed or interrupted run still shows what was warned
            for line in warning_lines(caught):
                print(f"warning: {line}", file=sys.stderr)
            raise
    variants = len(getattr(rep, "variants", []) or [])
    extra = f" and {variants} ablation runs" if variants else ""
    nmpc = [r for r in rep.runs if r.controller == "nmpc"]
    mpc = f" ({len(nmpc)} NMPC, {sum(r.seconds for r in nmpc):.1f} s)" if nmpc else ""
    print(f"{len(rep.runs)} runs{mpc}{extra} in {rep.seconds:.1f} s")
    for kind, path in paths.items():
        print(f"wrote {path} ({kind})")
    timings = getattr(rep, "timings", None) or {}
    if timings:
        n = len(getattr(rep, "lanes", None) or [])
        head = "wall time by part" if n <= 1 else f"time by part, summed over {n} processes"
        print(f"{head}: " + ", ".join(f"{k} {v:.1f} s" for k, v in timings.items()))
    for lane in getattr(rep, "lanes", None) or []:
        where = "this process" if lane["lane"] == 0 else "spawned"
        cpu = lane.get("group_cpu_seconds") or {}
        groups = ", ".join(
            "/".join(g) + (f" {cpu[k]:.1f} s" if (k := "/".join(g)) in cpu else "")
            for g in lane["groups"]
        )
        waited = sum((lane.get("lock_wait_seconds") or {}).values())
        wait = f" (its fit waited {waited:.1f} s for the other lane's)" if waited else ""
        print(
            f"lane {lane['lane'] + 1} ({where}): {lane['cpu_seconds']:.1f} s of CPU: {groups}{wait}"
        )
    lines = warning_lines(caught)
    if lines:
        print(f"warnings during the runs ({len(caught)}, by kind):")
        for line in lines:
            print(f"  {line}")
    return 0


def _processes(args: argparse.Namespace) -> int:
    if args.processes is not None:
        return args.processes
    dask = args.scheduler is not None or args.workers not in (None, 1)
    return 1 if dask else default_processes()


def add_parser(sub: Any) -> None:
    """Register ``nimc reproduce``."""
    r = sub.add_parser(
        "reproduce",
        help="reproduce chapter 4 and write a report",
        description="Run every scenario of Tables 4.1-4.3 with the fuzzy, adaptive fuzzy "
        "and exact-inverse NIMC and the tuned PID-FLC and PID, in the dissertation and the "
        f"realistic setting, and the NMPC in the {' and '.join(NMPC_SETTINGS)} setting; "
        "write report.md, report.html, results.json and figures. The "
        "folder is replaced as a whole when the new report is complete.",
    )
    r.add_argument("--out", default="nimc_results", help="output folder (default nimc_results)")
    r.add_argument("--t-final", type=float, default=20.0, help="horizon of every run (s)")
    r.add_argument(
        "--quick", action="store_true", help="one plant, dissertation setting (a smoke run)"
    )
    r.add_argument(
        "--no-ablations",
        action="store_true",
        help="skip the adaptive strategy's ablations (a only, RLS only, literal settings)",
    )
    r.add_argument(
        "--no-nmpc",
        action="store_true",
        help="skip the NMPC column (its runs cost seconds of solver time each)",
    )
    r.add_argument(
        "--processes",
        type=int,
        default=None,
        help="run the (setting, plant) groups on N processes, this one and spawned ones "
        "(default 2 on a machine with 2 cores or more; 1: in this process; same results)",
    )
    r.add_argument(
        "--workers",
        type=int,
        default=None,
        help="run on a local Dask cluster of N worker processes (same results)",
    )
    r.add_argument(
        "--scheduler",
        default=None,
        help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786",
    )
    r.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an --out folder that also holds files of yours (they are kept)",
    )
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=run)
