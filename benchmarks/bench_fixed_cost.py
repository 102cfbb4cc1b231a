"""A 20 s compiled run all-in against the marginal step (issue 32, "no fixed cost per run").

The README's tank (h in [0.8, 1.6] m, outflow k sqrt(h)), dt = 0.01 s, a square
reference, the fixed NIMC with the exact and with the identified fuzzy inverse:

* marginal: seconds per sample of the compiled loop on a long run (``LONG`` samples
  minus one chunk, the loop and its JIT library built), on CasADi's VM and JIT-compiled;
* all-in: one ``simulate`` call of 2000 samples (default integrator ``rk_checked``,
  engine "auto"), the first of its structure in this process and a second with other
  numbers (another filter settling time: other coefficients, same structure);
* the compiled part alone of a run (``casadi_step``, the loop, ``run_compiled``), first
  and second, the rest being the runner's set-up and the integrator check.

Every run's verdict is checked (tracking) before its time is reported. The JIT
libraries go to a fresh temporary cache (a first run compiles, as on a new machine;
``--warm`` keeps ``$NIMC_CACHE_DIR`` / the user's cache instead).

Run: ``python benchmarks/bench_fixed_cost.py`` (Markdown tables, and the load average).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

import casadi as ca
import numpy as np
from common import check_tracking, print_table

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.design import identify
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant, make_stepper
from nimc_toolbox.references import square
from nimc_toolbox.simulation._compiled import CHUNK, closed_loop_function, run_compiled

try:
    from nimc_toolbox.simulation._compiled import lifted_loop
except ImportError:  # a release before the lifted step: its numbers are constants

    def lifted_loop(plant_step, step, q):
        return closed_loop_function(plant_step, step, q), np.zeros(0)


DT = 0.01
N = 2000  # a 20 s run
LONG = 100_000


def tank() -> Plant:
    return Plant(
        lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u,
        order=1,
        outputs=["h"],
        inputs=["q"],
        parameters={"k": 0.5},
        operating_range=[(0.8, 1.6)],
        input_range=[(0.0, np.inf)],
        name="tank",
    )


def reference(n: int) -> np.ndarray:
    t = np.arange(n + 1) * DT
    return np.where(t % 10 < 5, 0.8, 1.6)[:, None]


def compiled_part(plant: Plant, make, n: int, use_jit: bool) -> float:
    """Seconds of the compiled part of one run: step, loop, run (fresh controller)."""
    c = make()
    stepper = make_stepper(plant, DT, "rk")
    y0 = stepper.reset(np.array([0.8]))
    t0 = time.perf_counter()
    c.reset(DT, y0)
    step = c.casadi_step()
    loop, numbers = lifted_loop(stepper.step_function, step, 1)
    z0 = np.concatenate([stepper.internal_state, step.x0, y0])
    r = reference(n)
    p = np.concatenate([plant.p, numbers])
    run = run_compiled(loop, z0, r, np.zeros_like(r), p, bound=1e6, jit=use_jit)
    seconds = time.perf_counter() - t0
    if run.u.shape[0] != n:
        raise RuntimeError("the compiled run stopped early")
    return seconds


def marginal(plant: Plant, make, use_jit: bool) -> float:
    """Seconds per sample of ``run_compiled`` alone (the loop built, the library loaded)."""
    c = make()
    stepper = make_stepper(plant, DT, "rk")
    y0 = stepper.reset(np.array([0.8]))
    c.reset(DT, y0)
    step = c.casadi_step()
    loop, numbers = lifted_loop(stepper.step_function, step, 1)
    z0 = np.concatenate([stepper.internal_state, step.x0, y0])
    p = np.concatenate([plant.p, numbers])
    r = reference(LONG)

    def once(n: int) -> float:
        t0 = time.perf_counter()
        run_compiled(loop, z0, r[: n + 1], np.zeros((n + 1, 1)), p, bound=1e6, jit=use_jit)
        return time.perf_counter() - t0

    once(CHUNK)
    return min((once(LONG) - once(CHUNK)) / (LONG - CHUNK) for _ in range(3))


def all_in(plant: Plant, make, what: str, **options) -> float:
    """Seconds of one 20 s ``simulate`` call (it must track)."""
    c = make()
    t0 = time.perf_counter()
    res = simulate(plant, c, square(0.8, 1.6, 10.0), DT, N * DT, **options)
    seconds = time.perf_counter() - t0
    check_tracking(res, what)
    return seconds


def main() -> None:
    if "--warm" not in sys.argv:
        os.environ["NIMC_CACHE_DIR"] = tempfile.mkdtemp(prefix="nimc_jit_")
    plant = tank()
    drifted = plant.with_parameters(k=0.9)
    F = design_filter(2.0, order=1)
    F2 = design_filter(2.5, order=1)
    fuzzy = identify(plant, F).inverse
    exact = ExactInverse(plant)
    rows = []
    for name, inverse in (("exact", exact), ("fuzzy", fuzzy)):
        first = all_in(drifted, lambda inv=inverse: NIMC(F, inv), f"{name} first")
        second = all_in(drifted, lambda inv=inverse: NIMC(F2, inv), f"{name} second")
        jit_first = compiled_part(drifted, lambda inv=inverse: NIMC(F, inv), N, True)
        part = {
            (j, k): compiled_part(drifted, lambda inv=inverse, f=f: NIMC(f, inv), N, j)
            for j in (False, True)
            for k, f in (("second", F2),)
        }
        vm = marginal(drifted, lambda inv=inverse: NIMC(F, inv), False)
        jit = marginal(drifted, lambda inv=inverse: NIMC(F, inv), True)
        rows += [
            (f"{name}: marginal step, VM", vm * 1e6, "µs", ""),
            (f"{name}: marginal step, JIT", jit * 1e6, "µs", ""),
            (f"{name}: 20 s simulate all-in, first", first * 1e3, "ms", ""),
            (f"{name}: 20 s simulate all-in, second", second * 1e3, "ms", "≤ 2× marginal"),
            (f"{name}: second all-in / (N × VM marginal)", second / (N * vm), "×", "≤ 2"),
            (f"{name}: compiled part, VM, second", part[(False, "second")] * 1e3, "ms", ""),
            (f"{name}: compiled part, JIT, first of process", jit_first * 1e3, "ms", ""),
            (f"{name}: compiled part, JIT, second", part[(True, "second")] * 1e3, "ms", ""),
            (
                f"{name}: compiled part JIT second / (N × JIT marginal)",
                part[(True, "second")] / (N * jit),
                "×",
                "≤ 2",
            ),
        ]
    print_table(rows)
    print(f"\nload average {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
