"""A 20 s compiled run all-in against the marginal step (issue 32, "no fixed cost per run").

The README's tank (h in [0.8, 1.6] m, outflow k sqrt(h)), dt = 0.01 s, a square
reference, the fixed NIMC with the exact and with the identified fuzzy inverse, on the
drifted plant (k = 0.9):

* marginal: seconds per sample of the compiled loop on a long run (``LONG`` samples
  minus one chunk, the loop built), on CasADi's VM (what a 2,000-sample ``simulate``
  runs on: it JIT-compiles only from ``JIT_MIN_SAMPLES``) and JIT-compiled;
* all-in: one ``simulate`` call of 2000 samples (default integrator ``rk_checked``,
  engine "auto"), in three cases: the first of its structure in this process; *new
  numbers* (each run another filter settling time: other coefficients, the same
  structure; median of ``RUNS``); *same numbers* (those runs again; median); and for
  the exact inverse runs with a new filter, a new feedback gain a and an inverse built
  on another model parameter k each;
* all-in / (N x VM marginal) for the last two (goal <= 2);
* where the time of a run goes (ms per run, mean over the runs of each case): the
  controller's reset, its ``casadi_step``, the lifted loop, the compiled run itself,
  the RK4-vs-CVODES check, y_d, the copy of the controller the check keeps for a
  second attempt, and the rest (reference, result, verdict, ...).

Every run's verdict is checked (tracking) before its time is reported, and the check's
attempts are printed (how many were measured on the run, how many reused an earlier
region). The JIT libraries go to a fresh temporary cache (``--warm`` keeps
``$NIMC_CACHE_DIR`` / the user's cache instead).

Run: ``python benchmarks/bench_fixed_cost.py`` (Markdown tables, and the load average).
"""

from __future__ import annotations

import copy
import os
import sys
import tempfile
import time
import types
from collections import defaultdict

import casadi as ca
import numpy as np
from common import check_tracking, print_table

import nimc_toolbox.simulation._checked as checked_mod
import nimc_toolbox.simulation._runner as runner_mod
from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.design import identify
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant, make_stepper
from nimc_toolbox.references import square
from nimc_toolbox.simulation._compiled import CHUNK, lifted_loop, run_compiled

DT = 0.01
N = 2000  # a 20 s run
LONG = 100_000
RUNS = 9
SETTLING = np.linspace(2.0, 3.0, RUNS + 1)[1:]  # new numbers per run (the first is 2.0)

SPENT: dict[str, float] = defaultdict(float)


def _timed(name: str, fn):
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            SPENT[name] += time.perf_counter() - t0

    return wrapper


def instrument() -> None:
    """Time the parts of a run (wrappers around the functions ``simulate`` calls)."""
    runner_mod.run_compiled = _timed("compiled run", runner_mod.run_compiled)
    runner_mod.lifted_loop = _timed("lifted loop", runner_mod.lifted_loop)
    for name in ("checked_step_error", "rk_step_error"):  # "rk_step_error": before 0.3
        if hasattr(checked_mod, name):
            setattr(checked_mod, name, _timed("RK4 check", getattr(checked_mod, name)))
    checked_mod.copy = types.SimpleNamespace(deepcopy=_timed("controller copy", copy.deepcopy))
    NIMC.reset = _timed("reset", NIMC.reset)
    NIMC.casadi_step = _timed("casadi_step", NIMC.casadi_step)
    NIMC.desired_output = _timed("y_d", NIMC.desired_output)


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
        run = run_compiled(loop, z0, r[: n + 1], np.zeros((n + 1, 1)), p, bound=1e6, jit=use_jit)
        seconds = time.perf_counter() - t0
        if run.u.shape[0] != n:
            raise RuntimeError("the long compiled run stopped early")
        return seconds

    once(CHUNK)
    return min((once(LONG) - once(CHUNK)) / (LONG - CHUNK) for _ in range(3))


def all_in(plant: Plant, inverse, ts: float, what: str, checks: list, a: float = 1.0) -> float:
    """Seconds of one 20 s ``simulate`` call with a filter of settling time ``ts``."""
    c = NIMC(design_filter(ts, order=1), inverse, a=a)
    t0 = time.perf_counter()
    res = simulate(plant, c, square(0.8, 1.6, 10.0), DT, N * DT)
    seconds = time.perf_counter() - t0
    check_tracking(res, what)
    if not res.meta["engine"].startswith("casadi"):
        raise RuntimeError(f"{what}: ran on {res.meta['engine']}, not compiled")
    checks.extend(res.meta["integrator_check"]["attempts"])
    if len(checks) > 1 and checks[-1]["substeps"] != checks[0]["substeps"]:
        raise RuntimeError(f"{what}: the check chose other substeps (the runs differ in kind)")
    return seconds


def case(
    plant: Plant, inverse, settling, what: str, gains=None
) -> tuple[float, dict[str, float], list]:
    """Median all-in seconds over ``settling`` and the mean breakdown (ms per run).

    ``inverse`` is one inverse or one per run; ``gains`` one ``a`` per run (default 1).
    """
    SPENT.clear()
    checks: list = []
    inverses = inverse if isinstance(inverse, list) else [inverse] * len(settling)
    gains = [1.0] * len(settling) if gains is None else gains
    times = [
        all_in(plant, inv, ts, what, checks, a)
        for ts, inv, a in zip(settling, inverses, gains, strict=True)
    ]
    parts = {k: v / len(times) * 1e3 for k, v in SPENT.items()}
    parts["rest"] = float(np.mean(times)) * 1e3 - sum(parts.values())
    return float(np.median(times)), parts, checks


def main() -> None:
    if "--warm" not in sys.argv:
        os.environ["NIMC_CACHE_DIR"] = tempfile.mkdtemp(prefix="nimc_jit_")
    plant = tank()
    drifted = plant.with_parameters(k=0.9)
    F = design_filter(2.0, order=1)
    fuzzy = identify(plant, F).inverse
    exact = ExactInverse(plant)
    instrument()
    rows, breakdown, notes = [], [], []
    # new numbers in every block: the filter, the feedback gain a and the inverse's k
    models = [ExactInverse(plant.with_parameters(k=0.5 + 0.01 * i)) for i in range(RUNS)]
    gains = list(np.linspace(0.9, 1.0, RUNS))
    fuzzies = []  # new fuzzy inverses: the identified one with its weights moved by 0.1 % steps
    for i in range(RUNS):
        other = copy.deepcopy(fuzzy)
        for m in other.models:
            m.theta_ = m.theta_ * (1.0 + 1e-3 * (i + 1))
        fuzzies.append(other)
    new_inverses = {
        "exact": (models, "new filter, a, k"),
        "fuzzy": (fuzzies, "new filter, a, theta"),
    }
    for name, inverse in (("exact", exact), ("fuzzy", fuzzy)):
        first, _, c1 = case(drifted, inverse, [2.0], f"{name} first")
        new, new_parts, c2 = case(drifted, inverse, SETTLING, f"{name} new numbers")
        same, same_parts, c3 = case(drifted, inverse, SETTLING, f"{name} same numbers")
        invs, what = new_inverses[name]
        every, every_parts, c4 = case(drifted, invs, SETTLING + 0.05, f"{name} {what}", gains)
        for part in sorted(every_parts):
            breakdown.append((f"{name}: {part} ({what})", every_parts[part], "ms", ""))
        vm = marginal(drifted, lambda inv=inverse: NIMC(F, inv), False)
        jit = marginal(drifted, lambda inv=inverse: NIMC(F, inv), True)
        rows += [
            (f"{name}: marginal step, VM", vm * 1e6, "µs", ""),
            (f"{name}: marginal step, JIT", jit * 1e6, "µs", ""),
            (f"{name}: 20 s simulate all-in, first of its structure", first * 1e3, "ms", ""),
            (f"{name}: 20 s simulate all-in, new numbers", new * 1e3, "ms", ""),
            (f"{name}: 20 s simulate all-in, same numbers", same * 1e3, "ms", ""),
            (f"{name}: new numbers all-in / (N × VM marginal)", new / (N * vm), "×", "≤ 2"),
        ]
        rows += [
            (f"{name}: all-in, a new inverse each run ({what})", every * 1e3, "ms", ""),
            (f"{name}: {what} all-in / (N × VM marginal)", every / (N * vm), "×", "≤ 2"),
        ]
        rows += [
            (f"{name}: same numbers all-in / (N × VM marginal)", same / (N * vm), "×", "≤ 2"),
        ]
        for part in sorted(set(new_parts) | set(same_parts)):
            breakdown.append((f"{name}: {part} (new numbers)", new_parts.get(part, 0.0), "ms", ""))
            breakdown.append(
                (f"{name}: {part} (same numbers)", same_parts.get(part, 0.0), "ms", "")
            )
        for label, c in (("first", c1), ("new", c2), ("same", c3), (what, c4)):
            reused = sum(bool(a.get("reused")) for a in c)
            cvodes = sum(int(a.get("samples", 0)) for a in c)
            notes.append(
                f"{name} {label}: {len(c)} check attempts, {reused} reused an earlier region, "
                f"{cvodes} CVODES steps in all, "
                f"substeps {sorted({a['substeps'] for a in c})}, largest error "
                f"{max(a['step_error'] for a in c):.3g}"
            )
    print_table(rows)
    print("\nWhere the time of a run goes (ms per run, mean):\n")
    print_table(breakdown)
    print("\n" + "\n".join(notes))
    print(f"\nload average {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
