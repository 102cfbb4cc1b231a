"""Speed of exported C controllers (issue #13): one ``<name>_step`` per sample from a C loop.

Each controller is written by ``nimc_toolbox.codegen.export_c`` and compiled with its
own small C driver (``-O2``), which calls ``<name>_step`` N times with a square
reference and a synthetic, smooth y and reports the best of 5 repeats per step. For
scale, the same samples through the controller's Python ``step``.

Run: ``python benchmarks/bench_codegen.py [--steps N]`` (Markdown table; needs gcc or cc).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from common import best, print_table

from nimc_toolbox.codegen import export_c
from nimc_toolbox.controllers import NIMC, Adaptation, ExactInverse
from nimc_toolbox.design import IdentificationRecipe, baseline, identify
from nimc_toolbox.experiments import plant_spec
from nimc_toolbox.plants import seed_plant

DT = 0.01
FLAGS = ("-O2", "-std=c99")
VECTOR_FLAGS = ("-O3", "-march=native", "-std=c99")
"""Also measured for the adaptive NIMC: its in-place RLS update is made of loops that
``-O3`` vectorises with this CPU's instructions."""

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "NAME.h"

/* sample k: the reference is a square of period 10 s, y a smooth made-up output */
static void inputs(long k, double* r, double* y) {
  int j;
  for (j = 0; j < UPPER_N_OUTPUTS; ++j) {
    r[j] = ((k / 500) % 2) ? -0.1 : 0.1;
    y[j] = 0.1 * sin(0.002 * (double)k) + 0.01 * sin(0.05 * (double)k);
  }
}

int main(int argc, char** argv) {
  long n = argc > 1 ? atol(argv[1]) : 1000000, k;
  int rep, faults = 0;
  double best = 1e300, sink = 0.0;
  static NAME_state state;
  double r[UPPER_N_OUTPUTS], y[UPPER_N_OUTPUTS], u[UPPER_N_OUTPUTS];
  for (rep = 0; rep < 5; ++rep) {
    struct timespec t0, t1;
    double seconds;
    NAME_init(&state);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k = 1; k <= n; ++k) {
      inputs(k, r, y);
      if (NAME_step(&state, r, y, u) != 0) ++faults;
      sink += u[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    seconds = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    if (seconds < best) best = seconds;
  }
  printf("%.9g %d %.17g\n", best / (double)n, faults, sink);
  return 0;
}
"""


def controllers() -> dict[str, object]:
    """The benchmarked controllers, on the inverted pendulum (Table 4.1)."""
    plant = seed_plant("inverted_pendulum")
    spec = plant_spec("inverted_pendulum")
    F = spec.filter
    inverse = identify(plant, F, IdentificationRecipe(integrator="rk")).inverse  # 125 rules
    return {
        "exact NIMC": NIMC(F, ExactInverse(plant)),
        f"fuzzy NIMC ({inverse.models[0].theta_.size} rules)": NIMC(F, inverse),
        # error_threshold=0: a large-error episode at every sample, so RLS runs every step
        f"adaptive fuzzy NIMC (RLS every sample, {inverse.models[0].theta_.size} rules)": NIMC(
            F, inverse, adaptation=Adaptation(error_threshold=0.0)
        ),
        "PID-FLC (7 x 7 rules)": baseline("pidflc", plant, spec.tuned["pidflc"], F),
        "PID": baseline("pid", plant, spec.tuned["pid"], F),
    }


def c_per_step(
    controller: object, folder: Path, name: str, cc: str, n: int, flags: tuple = FLAGS
) -> tuple:
    """(seconds per C step, faults, compile seconds, source lines) of one controller."""
    exported = export_c(controller, folder, DT, name=name)
    driver = folder / f"{name}_main.c"
    driver.write_text(DRIVER.replace("UPPER", name.upper()).replace("NAME", name))
    exe = folder / f"{name}_bench"
    start = time.perf_counter()
    done = subprocess.run(
        [cc, *flags, "-o", str(exe), str(driver), str(exported.source), "-lm"],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise SystemExit(f"{cc} failed on {driver.name}:\n{done.stderr}")
    compile_seconds = time.perf_counter() - start
    out = subprocess.run([str(exe.resolve()), str(n)], check=True, capture_output=True, text=True)
    per_step, faults, _ = out.stdout.split()
    lines = exported.source.read_text().count("\n")
    return float(per_step), int(faults), compile_seconds, lines


def python_per_step(controller: object, n: int = 2000) -> float:
    """Seconds per ``controller.step`` on the driver's inputs (``reset`` not timed)."""
    k = np.arange(1, n + 1)
    r = np.where((k // 500) % 2 == 1, -0.1, 0.1)[:, None]
    y = (0.1 * np.sin(0.002 * k) + 0.01 * np.sin(0.05 * k))[:, None]
    controller.reset(DT, np.zeros(1))  # discretises the filter: milliseconds, once

    def run() -> None:
        for i in range(n):
            controller.step(r[i], y[i])

    return best(run, 1) / n


def main(steps: int = 1_000_000) -> list[tuple[str, float, str, str]]:
    cc = shutil.which(os.environ.get("CC") or "gcc") or shutil.which("cc")
    if cc is None:
        raise SystemExit("bench_codegen needs a C compiler (gcc or cc) on PATH")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (label, controller) in enumerate(controllers().items()):
            # the made-up input never excites the adaptive NIMC's RLS: after about 28,000
            # samples its covariance winds up and u stops being finite (a fault, -3), so
            # its runs are 20,000 samples
            n = min(steps, 20_000) if "adaptive" in label else steps
            per_step, faults, compile_s, lines = c_per_step(controller, Path(tmp), f"c{i}", cc, n)
            if faults:
                raise SystemExit(f"{label}: {faults} faults in the C loop")
            goal = "≤ 5 µs" if "adaptive" in label else ""
            rows.append((f"{label}: C step ({' '.join(FLAGS)})", per_step * 1e9, "ns", goal))
            if "adaptive" in label:
                fast, faults, _, _ = c_per_step(
                    controller, Path(tmp), f"c{i}v", cc, n, VECTOR_FLAGS
                )
                if faults:
                    raise SystemExit(f"{label}: {faults} faults in the vectorised C loop")
                flags = " ".join(VECTOR_FLAGS)
                rows.append((f"{label}: C step ({flags})", fast * 1e9, "ns", goal))
            rows.append((f"{label}: Python step", python_per_step(controller) * 1e6, "µs", ""))
            rows.append((f"{label}: gcc build of the exported C", compile_s, "s", ""))
            rows.append((f"{label}: generated source", lines, "lines", ""))
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000, help="C steps per repeat")
    args = parser.parse_args()
    load = os.getloadavg()
    rows = main(args.steps)
    print_table(rows)
    after = os.getloadavg()
    print(
        f"\nload average (1, 5, 15 min) before {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, "
        f"after {after[0]:.2f} {after[1]:.2f} {after[2]:.2f}; {os.cpu_count()} cores"
    )
