"""Speed of the sweep engine (issue #14): 2-worker LocalCluster against serial.

The same sweep (the inverted pendulum's four NIMC/FLC controllers on an n x n grid of
(m, M), as in ``examples/sweep_inverted_pendulum.py``) runs in-process
(``client="serial"``) and on a warm 2-worker LocalCluster; the tables must be equal bit
for bit. The engine's overhead per task is what the cluster's worker time adds to the
tasks' own run time: (workers x wall - sum of task seconds) / tasks, which holds
scheduling, transfers, result handling, Parquet parts and the idle tail.

Run: ``python benchmarks/bench_sweep.py [--n 5] [--t-final 5] [--repeat 3] [--quiet 1.8]``
(Markdown tables; ``--quiet`` waits for idle cores before each repeat).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import tempfile
import time
import timeit
import warnings
from typing import Any

import numpy as np
import pandas as pd
from common import check_tracking, print_table
from distributed import Client, LocalCluster
from threadpoolctl import threadpool_limits

from nimc_toolbox.exceptions import RLSWindupWarning
from nimc_toolbox.experiments import KINDS, plant_spec, registered_controllers, sweep
from nimc_toolbox.experiments.sweeps._engine import WORKER_ENV
from nimc_toolbox.experiments.sweeps._tasks import Payload, SweepSettings
from nimc_toolbox.simulation import simulate


def _spin(_: int) -> float:
    t0 = time.perf_counter()
    s = 0
    for i in range(3_000_000):
        s += i * i
    return time.perf_counter() - t0


def capacity(pool: Any, workers: int) -> float:
    """What the machine gives now: a pure-Python loop's speed-up on ``workers`` processes.

    2.0 on two idle cores; less when other jobs share them (the ceiling of any engine).
    """
    one = min(_spin(0) for _ in range(2))
    t0 = time.perf_counter()
    pool.map(_spin, range(workers))
    return workers * one / (time.perf_counter() - t0)


def blas_effect(controllers, plant) -> tuple[float, float]:
    """Seconds of one 10 s adaptive run at Table 4.3 with the default BLAS pool and with 1."""
    p = plant.with_parameters(m=3.0, M=10.0)

    def run():
        res = simulate(p, controllers["adaptive"](), "square", 0.01, 10.0, "cvodes", bound=1.5)
        check_tracking(res, "10 s adaptive run at Table 4.3")

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RLSWindupWarning)
        default = min(timeit.repeat(run, number=1, repeat=3))
        with threadpool_limits(limits=1):
            single = min(timeit.repeat(run, number=1, repeat=3))
    return default, single


def main(
    n: int = 5, t_final: float = 5.0, workers: int = 2, repeat: int = 3, quiet: float = 0.0
) -> list[tuple[str, float, str, str]]:
    """Serial and cluster runs of the same sweep, interleaved ``repeat`` times; best of each.

    ``quiet`` > 0 waits (up to 20 min a repeat) until the machine's speed-up on
    ``workers`` processes reaches it before each repeat.
    """
    spec = plant_spec("inverted_pendulum")
    plant = spec.plant(spec.tables[0])
    ctrls = registered_controllers("inverted_pendulum", KINDS)
    grid = {"m": np.geomspace(0.05, 5.0, n).tolist(), "M": np.geomspace(0.2, 50.0, n).tolist()}
    kw = {"t_final": t_final, "progress": False}
    tasks = n * n * len(ctrls)

    t0 = time.perf_counter()
    sweep(plant, ctrls, {"m": [0.1], "M": [1.0]}, client=None, workers=workers, **kw)
    cold = time.perf_counter() - t0

    reps = []
    with (
        multiprocessing.get_context("spawn").Pool(workers) as pool,
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            env=dict(WORKER_ENV),
        ) as cluster,
        Client(cluster) as client,
    ):
        pool.map(_spin, range(workers))
        sweep(plant, ctrls, {"m": [0.1, 1.0], "M": [1.0]}, client=client, **kw)  # warm up
        for _ in range(repeat):
            deadline = time.monotonic() + 1200
            while quiet and capacity(pool, workers) < quiet and time.monotonic() < deadline:
                time.sleep(15)
            before = capacity(pool, workers)
            t0 = time.perf_counter()
            serial = sweep(plant, ctrls, grid, client="serial", **kw)
            serial_wall = time.perf_counter() - t0
            with tempfile.TemporaryDirectory() as out:
                t0 = time.perf_counter()
                dist = sweep(plant, ctrls, grid, client=client, out=out, figures=False, **kw)
                dist_wall = time.perf_counter() - t0
            reps.append((before, serial_wall, dist_wall, capacity(pool, workers), serial, dist))
    print(
        "| repeat | machine speed-up before | serial (s) | cluster (s) | speed-up | after |\n"
        "| ---: | ---: | ---: | ---: | ---: | ---: |"
    )
    for i, (b, sw, dw, a, _, _) in enumerate(reps):
        print(f"| {i + 1} | {b:.2f} | {sw:.1f} | {dw:.1f} | {sw / dw:.2f} | {a:.2f} |")
    print()
    for _, _, _, _, serial, dist in reps:
        same = dist.table.drop(columns="seconds")
        pd.testing.assert_frame_equal(serial.table.drop(columns="seconds"), same, check_exact=True)
    serial_wall = min(r[1] for r in reps)
    dist_wall = min(r[2] for r in reps)
    best = min(reps, key=lambda r: r[2])
    work = min(float(r[4].table["seconds"].sum()) for r in reps)
    dist_work = float(best[5].table["seconds"].sum())
    overhead = (workers * best[2] - dist_work) / tasks
    data = Payload(plant, ctrls, SweepSettings(t_final=t_final)).dumps()
    loads = min(timeit.repeat(lambda: Payload.loads(data), number=10, repeat=5)) / 10
    default, single = blas_effect(ctrls, plant)
    return [
        (
            f"serial, {tasks} runs ({n}x{n} points x 4 controllers, {t_final:g} s), best",
            serial_wall,
            "s",
            "",
        ),
        (f"{workers}-worker LocalCluster (warm), same runs, best", dist_wall, "s", ""),
        ("speed-up (best / best)", serial_wall / dist_wall, "×", "≥ 1.7"),
        ("tables equal bit for bit, every repeat (1 = yes)", 1.0, "", ""),
        ("run time per task, serial (best repeat)", work / tasks * 1e3, "ms", ""),
        ("run time per task, on the cluster (best repeat)", dist_work / tasks * 1e3, "ms", ""),
        (
            "engine overhead per task (workers × wall − Σ run time)",
            overhead * 1e3,
            "ms",
            "",
        ),
        ("engine overhead / run time", 100 * overhead * tasks / dist_work, "%", "≤ 5 %"),
        ("payload deserialisation per task (inside the run time)", loads * 1e3, "ms", ""),
        ("sweep with its own LocalCluster, 4 runs (start, import, close)", cold, "s", ""),
        ("10 s adaptive run, default BLAS threads", default, "s", ""),
        ("10 s adaptive run, 1 BLAS thread", single, "s", ""),
    ]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=5)
    parser.add_argument("--t-final", type=float, default=5.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--quiet", type=float, default=0.0, help="wait for this machine speed-up first"
    )
    args = parser.parse_args()
    load = os.getloadavg()
    print(f"load average before: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print_table(main(args.n, args.t_final, args.workers, args.repeat, args.quiet))
    load = os.getloadavg()
    print(f"load average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
