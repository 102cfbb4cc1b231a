"""Measure the weights of ``nimc reproduce``'s lanes (``_lanes.GROUP_SECONDS``), ready to paste.

Each (setting, plant) group's CPU seconds: its identification, runs, ablations, NMPC
and (the realistic pendulum) the noise section, one BLAS thread, as a lane runs it;
its run figures apart (``FIGURE_SECONDS`` is what :func:`~nimc_toolbox.experiments.
reproduction._lanes.plan_lanes` adds for them). Two ways (issue 32)::

    # from the lanes lines a full `nimc reproduce` printed (no new run)
    nimc reproduce --out /tmp/r | tee /tmp/r.log
    PYTHONPATH=$PWD python benchmarks/group_seconds.py --from-log /tmp/r.log

    # or run the groups here, one after the other (about the CPU of the whole command)
    PYTHONPATH=$PWD python benchmarks/group_seconds.py [setting/plant ...]

Prints one line per group and the ``GROUP_SECONDS`` literal. From a log the figures
are inside each group's seconds: :data:`FIGURE_SECONDS` is subtracted. Only the
ratios matter; measure on an idle machine (the memory-bound robot groups slow more
than the others under load).
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

from nimc_toolbox.experiments.reproduction._lanes import FIGURE_SECONDS, GROUP_SECONDS, Group

LANE_LINE = re.compile(r"^lane \d+ \([^)]*\): [\d.]+ s of CPU: (?P<groups>.*?)(?: \(its fit|$)")
GROUP_ITEM = re.compile(r"(?P<setting>[\w]+)/(?P<plant>[\w]+) (?P<cpu>[\d.]+) s")


def from_log(text: str) -> dict[Group, float]:
    """Each group's CPU seconds less its figures, from ``nimc reproduce``'s lanes lines.

    Parameters
    ----------
    text : str
        The command's printed output.

    Returns
    -------
    dict of (setting, plant) to float
    """
    out: dict[Group, float] = {}
    for line in text.splitlines():
        m = LANE_LINE.match(line.strip())
        if m is None:
            continue
        for g in GROUP_ITEM.finditer(m["groups"]):
            out[g["setting"], g["plant"]] = max(float(g["cpu"]) - FIGURE_SECONDS, 0.1)
    return out


def measure(groups: list[Group]) -> dict[Group, float]:
    """Run each group here (as a lane does, figures apart) and return its CPU seconds."""
    from nimc_toolbox.experiments.reproduction._noise_section import NOISE_TABLES, noise_study
    from nimc_toolbox.experiments.reproduction._report_figures import render_run_figures
    from nimc_toolbox.experiments.reproduction._reproduction import reproduce_runs

    out: dict[Group, float] = {}
    for setting, plant in groups:
        c0 = time.process_time()
        with threadpool_limits(1):
            rep = reproduce_runs(settings=(setting,), plants=(plant,))
            if (setting, plant) == ("realistic", "pendulum"):
                inverse = rep.inverses[setting, plant]
                noise_study(t_final=20.0, tables=NOISE_TABLES, inverse=inverse)
        c1 = time.process_time()
        rep.inverses.clear()
        render_run_figures(rep)
        c2 = time.process_time()
        out[setting, plant] = c1 - c0
        print(f"{setting}/{plant}: {c1 - c0:.1f} s of CPU, its run figures {c2 - c1:.1f} s")
    return out


def literal(weights: dict[Group, float]) -> str:
    """``weights`` as the ``GROUP_SECONDS`` literal, in its order (others after)."""
    order = list(GROUP_SECONDS) + [g for g in weights if g not in GROUP_SECONDS]
    lines = ["GROUP_SECONDS: dict[Group, float] = {"]
    for g in order:
        if g in weights:
            note = "  # and the noise section" if g == ("realistic", "pendulum") else ""
            lines.append(f"    {g!r}: {weights[g]:.1f},{note}")
    return "\n".join([*lines, "}"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("groups", nargs="*", help="setting/plant (default: every group)")
    parser.add_argument("--from-log", help="read the lanes lines of a `nimc reproduce` output")
    args = parser.parse_args(argv)
    if args.from_log:
        weights = from_log(Path(args.from_log).read_text())
        if not weights:
            print("no lanes lines (`lane N (...): ... s of CPU: ...`) in the log", file=sys.stderr)
            return 1
    else:
        groups = [tuple(g.split("/", 1)) for g in args.groups] or list(GROUP_SECONDS)
        weights = measure(groups)  # type: ignore[arg-type]
    print(literal(weights))
    return 0


if __name__ == "__main__":
    sys.exit(main())
