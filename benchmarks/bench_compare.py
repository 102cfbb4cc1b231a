"""Wall time of ``compare``, by part, on the README's tank and two plants of other scales.

Two measurements:

* ``nimc compare`` as a user runs it on the tank of ``examples/compare_own_plants.py``
  (a fresh process, all controllers, nominal and drifted);
* :func:`nimc_toolbox.compare` in this process, all six controllers, nominal and
  drifted, 2,000-3,000 samples a run, on three plants: the README's tank (20 s at
  dt 0.01 s), a heater whose input acts through its square (temperature near 350 K,
  time in hours: 30 h at dt 0.01 h) and a micro-positioner behind a saturating
  actuator (position near 1e-2 m, time in ms: 0.3 s at dt 0.1 ms). Each part is timed:
  identification and set-up (the rest), the two tunings, and the runs of each
  controller (nominal + drifted). A controller's run time is reported only where both
  of its runs track (verdict "tracking"); the others are named with their verdicts
  (their time is still in the total).

The call's wall time and its CPU time in this process and in compare's worker
process (``workers=2``, the default on Linux with two cores: it runs the NMPC's, the
exact NIMC's and the baselines' tasks while this process identifies) come first;
``--workers 1,2`` runs each plant with each setting (``1``: everything in one
process), in one session. ``--cpu`` reads every part's clock as CPU time of the
process that ran it (``time.process_time`` in place of ``perf_counter`` in the
comparison and the tuner; the worker forks with it), so a run on a shared machine can
be compared with another at a different load; ``--no-cli`` skips the
fresh-process row. ``--python`` also reports the same with ``integrator="cvodes"``
(the default before ``rk_checked``: every run on the Python path). ``NIMC_CACHE_DIR``
chooses the JIT cache (an empty folder measures a first run on a new machine). Prints
Markdown tables and the load average, which the figures depend on.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
from common import print_table

EXAMPLE = Path(__file__).parents[1] / "examples" / "compare_own_plants.py"
ARGS = ["--ts", "2", "--reference", "square:0.8:1.6:10", "--drift", "k=0.9", "--no-progress"]
BOUNDED = ("tracking",)


def wall(extra: list[str]) -> float:
    """Seconds of one ``nimc compare`` process."""
    cmd = [sys.executable, "-m", "nimc_toolbox.cli", "compare", f"{EXAMPLE}:tank", *ARGS, *extra]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def cases() -> list[tuple[str, object, object, object, dict, float, float]]:
    """(name, plant, filter, reference, drift, dt, t_final) of the three plants."""
    from nimc_toolbox.filters import design_filter
    from nimc_toolbox.plants import Plant
    from nimc_toolbox.references import square

    tank = Plant(
        lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u,
        order=1,
        outputs=["h"],
        inputs=["q"],
        parameters={"k": 0.5},
        operating_range=[(0.8, 1.6)],
        input_range=[(0.0, np.inf)],
        name="tank",
    )
    # T' = (-(T - 300) + g u^2) / tau, hours; heating only (u >= 0)
    heater = Plant(
        lambda d, u, p: p.tau * d[1] + (d[0] - 300.0) - p.g * u**2,
        order=1,
        outputs=["T"],
        inputs=["u"],
        parameters={"tau": 2.0, "g": 50.0},
        operating_range=[(330.0, 370.0)],
        input_range=[(0.0, np.inf)],
        name="heater",
    )
    # m x'' + c x' + k x = F tanh(u), metres and seconds (ms dynamics)
    stage = Plant(
        lambda d, u, p: (
            d[2] + 2 * 0.7 * 300.0 * d[1] + 300.0**2 * d[0] - p.b * 300.0**2 * 0.02 * ca.tanh(u)
        ),
        order=2,
        outputs=["x"],
        inputs=["u"],
        parameters={"b": 1.0},
        operating_range=[(0.005, 0.015)],
        input_range=[(-np.inf, np.inf)],
        name="stage",
    )
    return [
        ("tank", tank, design_filter(2.0, order=1), square(0.8, 1.6, 10.0), {"k": 0.9}, 0.01, 20.0),
        (
            "heater (h, u^2)",
            heater,
            design_filter(6.0, order=1),
            square(335.0, 365.0, 15.0),
            {"g": 35.0},
            0.01,
            30.0,
        ),
        (
            "stage (ms, tanh u)",
            stage,
            design_filter(0.05, 0.9),
            square(0.007, 0.013, 0.15),
            {"b": 0.85},
            1e-4,
            0.3,
        ),
    ]


def parts(
    name: str, plant, F, ref, drift, dt, t_final, cpu: bool = False, **kw
) -> list[tuple[str, float, str, str]]:
    """Time one ``compare`` by part; returns table rows.

    The first rows are the call's wall time and its CPU time in this process and in
    compare's worker (``workers=2``: the worker runs tasks while this process
    identifies); the parts are clocked in the process that ran them.
    """
    from nimc_toolbox import compare

    workers = kw.get("workers")
    tag = "" if workers is None else f", workers={workers}"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    res = compare(plant, F, ref, drift=drift, dt=dt, t_final=t_final, progress=False, **kw)
    wall_s, here = time.perf_counter() - wall0, time.process_time() - cpu0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    worker = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    rows = [
        (
            f"{name}: compare, 6 controllers x 2 plants ({round(t_final / dt)} samples){tag}, wall",
            wall_s,
            "s",
            "<= 5 s",
        ),
        (f"{name}: CPU, this process / the worker", here, "s", f"{worker:.3g} s"),
    ]
    tuned = 0.0
    for kind in ("pidflc", "pid"):
        sec = res.design.get(kind, {}).get("seconds", 0.0)
        tuned += sec
        rows.append(
            (f"{name}: tuning {kind} ({res.design[kind]['evaluations']} runs)", sec, "s", "")
        )
    run_total = 0.0
    for c in ("exact", "fuzzy", "adaptive", "pidflc", "pid", "nmpc"):
        rr = [r for r in res.rows if r.controller == c]
        sec = sum(r.seconds for r in rr)
        run_total += sec
        verdicts = [r.verdict for r in rr]
        ok = all(v in BOUNDED for v in verdicts)
        label = f"{name}: runs {c}, nominal + drifted"
        rows.append(
            (
                label if ok else f"{label} ({'/'.join(verdicts)}: not timed)",
                sec if ok else float("nan"),
                "s",
                "",
            )
        )
    # the parts overlap in wall time when a worker ran some: the rest is then CPU's
    total = here + worker if cpu else res.seconds
    rest = total - tuned - run_total if cpu or worker == 0.0 else float("nan")
    rows.append((f"{name}: identification and set-up (the rest)", rest, "s", ""))
    return rows


class _CPUClock:
    """``time`` with ``perf_counter`` reading the process's CPU time (``--cpu``)."""

    def __getattr__(self, name: str) -> object:
        return getattr(time, name)

    @staticmethod
    def perf_counter() -> float:
        return time.process_time()


def main() -> list[tuple[str, float, str, str]]:
    """Measure; returns the table rows."""
    load = os.getloadavg()[0]
    cpu = "--cpu" in sys.argv
    if cpu:
        import nimc_toolbox.design._tuning as tuning
        import nimc_toolbox.experiments.comparison._compare as comparing

        tuning.time = comparing.time = _CPUClock()  # type: ignore[assignment]
    rows = []
    if "--no-cli" not in sys.argv:
        rows.append(("nimc compare, tank (README), 20 s, fresh process", wall([]), "s", ""))
    settings = [{}]
    if "--workers" in sys.argv:  # e.g. --workers 1,2: each case with each
        text = sys.argv[sys.argv.index("--workers") + 1]
        settings = [{"workers": int(w)} for w in text.split(",")]
    for case in cases():
        for kw in settings:
            rows += parts(*case, cpu=cpu, **kw)
            if "--python" in sys.argv:
                rows += parts(case[0] + " [cvodes]", *case[1:], cpu=cpu, integrator="cvodes", **kw)
    print_table(rows)
    print(f"\nclock: {'CPU (process_time)' if cpu else 'wall (perf_counter)'}")
    print(f"\nload average before the runs: {load:.2f}, after: {os.getloadavg()[0]:.2f} (2 cores)")
    return rows


if __name__ == "__main__":
    main()
