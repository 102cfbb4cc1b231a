"""The compiled closed loop against the Python loop and a plain scipy/python-control loop.

Inverted pendulum (Table 4.1 model; the fixed controllers on the Table 4.1 plant, the
adaptive one on Table 4.2), square reference, dt = 0.01 s,
RK4 ZOH plant (``integrator="rk"``). Per-step figures of the compiled engine are taken on
a long run (``LONG`` samples) so the fixed cost of building the CasADi functions is
amortised; that fixed cost is reported on its own (a 1-sample run), and so is the JIT's
compile time (first run with an empty cache) and its cached load.

Run: ``python benchmarks/bench_compiled.py`` (a Markdown table).
"""

from __future__ import annotations

import os
import tempfile
import time

import control
import numpy as np
from common import check_tracking, print_table
from scipy.integrate import solve_ivp

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, ExactInverse
from nimc_toolbox.design import IdentificationRecipe, baseline, identify
from nimc_toolbox.exceptions import NotCompilableError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import make_stepper, seed_plant
from nimc_toolbox.simulation import _jit as jit
from nimc_toolbox.simulation._compiled import CHUNK, closed_loop_function, run_compiled

DT = 0.01
SHORT = 2000  # a 20 s run
LONG = 200_000  # per-step figures of the compiled engine
LONG_ADAPTIVE = 20_000  # the adaptive step updates a 125 x 125 covariance per sample
PIDFLC_GAINS = {"ke": [1.937], "kd": [0.02393], "ku": [362.85], "ki": [2103.8]}


def timed(plant, make, n: int, **options) -> float:
    """Wall time of one ``simulate`` run of ``n`` samples (one that tracks: else it raises).

    Runs of a single sample are the fixed-cost probes; they have no verdict to check.
    """
    t0 = time.perf_counter()
    res = simulate(plant, make(), "square", DT, n * DT, "rk", **options)
    seconds = time.perf_counter() - t0
    if n > 1:
        check_tracking(res, f"{n} samples, {options}")
    return seconds


def loop_step_alone(plant, make, use_jit: bool) -> float:
    """Seconds per sample of the closed-loop step itself (the mapaccum chunks only)."""
    stepper = make_stepper(plant, DT, "rk")
    stepper.reset(np.zeros(plant.n_states))
    c = make()
    c.reset(DT, np.zeros(plant.n_outputs))
    step = c.casadi_step()
    loop = closed_loop_function(stepper.step_function, step, plant.n_outputs)
    z0 = np.concatenate([stepper.internal_state, step.x0, np.zeros(plant.n_outputs)])
    t = np.arange(LONG + 1) * DT
    r = np.where(t % 10 < 5, 0.2, -0.2)[:, None]
    d = np.zeros_like(r)

    def once(n: int) -> float:
        t0 = time.perf_counter()
        run_compiled(loop, z0, r[: n + 1], d[: n + 1], plant.p, bound=1e6, jit=use_jit)
        return time.perf_counter() - t0

    once(CHUNK)  # warm: the JIT's library is compiled or found here
    return (once(LONG) - once(CHUNK)) / (LONG - CHUNK)


def plain_loop(n: int) -> float:
    """What a user writes without the toolbox: solve_ivp per sample, python-control filter.

    The dissertation formulation (eq 3.26) with the pendulum's closed-form inverse, the
    filter discretised by python-control (backward Euler) and stepped with numpy.
    """
    m, M, ell, g = 0.1, 1.0, 0.25, 9.8  # the model (Table 4.1)
    mt, Mt = 0.1, 1.0  # the plant (Table 4.2 changes m, M; the loop cost does not care)
    F = design_filter(1.5, 0.9)
    ss = control.ss(F)
    sysd = control.c2d(ss, DT, method="backward_diff")
    A, B = np.asarray(sysd.A), np.asarray(sysd.B).ravel()
    Ac, Bc, Cc = np.asarray(ss.A), np.asarray(ss.B).ravel(), np.asarray(ss.C).ravel()

    def rhs(t, x, u):
        th, w = x
        s, c = np.sin(th), np.cos(th)
        dd = ((mt + Mt) * g * s - mt * ell * s * c * w * w - u * c) / (ell * (Mt + mt * s * s))
        return [w, dd]

    x = np.zeros(2)
    xi = np.zeros(2)
    y_hist = [0.0, 0.0]
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        r = 0.5 if (k * DT) % 10 < 5 else -0.5
        e = r  # a = 0 keeps the plain loop minimal: the cost is the same
        xi = A @ xi + B * e
        v = float(Cc @ xi)
        d1 = (v - y_hist[0]) / DT
        d2 = (v - 2 * y_hist[0] + y_hist[1]) / DT**2
        s, c = np.sin(v), np.cos(v)
        u = ((m + M) * g * s - m * ell * s * c * d1 * d1 - ell * (M + m * s * s) * d2) / c
        sol = solve_ivp(rhs, (0.0, DT), x, args=(u,), rtol=1e-8, atol=1e-10)
        x = sol.y[:, -1]
        y_hist = [x[0], y_hist[0]]
        _ = Ac, Bc  # the continuous filter is what python-control designed
    return (time.perf_counter() - t0) / n


def main() -> list[tuple[str, float, str, str]]:
    model = seed_plant("inverted_pendulum")
    plant = seed_plant("inverted_pendulum", "4.2")
    F = design_filter(1.5, 0.9)
    fuzzy = identify(model, F, IdentificationRecipe(integrator="rk")).inverse
    makers = {
        "exact NIMC": lambda: NIMC(F, ExactInverse(model)),
        "fuzzy NIMC (125 rules)": lambda: NIMC(F, fuzzy),
        # the shipped tuning (reproduction/tuned_baselines.json), with the plant's input
        # gain sign (negative here) as the reproduction applies it: PIDFLC(F, ku=+362.85)
        # drives the pendulum over (verdict left_region, MSE 3.3 rad²)
        "PID-FLC": lambda: baseline("pidflc", model, PIDFLC_GAINS, F),
    }
    # the fixed controllers run on the model's own plant (Table 4.1): on the Table 4.2
    # plant the exact and fuzzy NIMC's verdict is "inaccurate" (rms error 10-13 % of
    # y_d's spread), and no time is reported for a run that does not track
    rows: list[tuple[str, float, str, str]] = []
    cache = tempfile.mkdtemp(prefix="nimc_jit_")
    os.environ["NIMC_CACHE_DIR"] = cache
    for name, make in makers.items():
        plant = model
        py = timed(plant, make, SHORT, engine="python")
        try:
            one = timed(plant, make, 1, engine="casadi")
        except NotCompilableError as exc:
            rows.append((f"{name}: no compiled step ({exc})", float("nan"), "", ""))
            continue
        long_vm = timed(plant, make, LONG, engine="casadi", jit=False)
        short_vm = timed(plant, make, SHORT, engine="casadi", jit=False)
        alone = loop_step_alone(plant, make, False)
        rows += [
            (f"{name}: Python loop, per step (20 s run)", py / SHORT * 1e6, "µs", ""),
            (f"{name}: closed-loop step alone, CasADi VM", alone * 1e6, "µs", "≤ 2 µs"),
            (f"{name}: compiled (CasADi VM), fixed cost of a run", one * 1e3, "ms", ""),
            (
                f"{name}: compiled (CasADi VM), simulate per step all-in",
                (long_vm - one) / LONG * 1e6,
                "µs",
                "≤ 2 µs",
            ),
            (f"{name}: compiled (CasADi VM), 20 s run all-in", short_vm * 1e3, "ms", ""),
            (f"{name}: speed-up of a 20 s run, VM over Python", py / short_vm, "×", ""),
        ]
        if jit.c_compiler() is not None:
            first = timed(plant, make, LONG, engine="casadi", jit=True)
            cached = timed(plant, make, LONG, engine="casadi", jit=True)
            per = (cached - one) / LONG
            alone_jit = loop_step_alone(plant, make, True)
            rows += [
                (f"{name}: closed-loop step alone, JIT", alone_jit * 1e6, "µs", "≤ 2 µs"),
                (f"{name}: JIT, compile (first run) minus cached run", (first - cached), "s", ""),
                (f"{name}: JIT (gcc -O2, cached), simulate per step all-in", per * 1e6, "µs", ""),
                (
                    f"{name}: JIT speed-up per step over the Python loop",
                    py / SHORT / per,
                    "×",
                    "≥ 15×",
                ),
            ]
    rows += adaptive_rows(seed_plant("inverted_pendulum", "4.2"), F, fuzzy)
    plain = plain_loop(SHORT)
    rows.append(
        (
            "plain loop (solve_ivp per sample + python-control filter), per step",
            plain * 1e6,
            "µs",
            "",
        )
    )
    return rows


def adaptive_rows(plant, F, fuzzy) -> list[tuple[str, float, str, str]]:
    """The adaptive fuzzy NIMC with RLS at every sample (``error_threshold=0``, 125 rules).

    Without forgetting (``forgetting=1.0``): with the default 0.995 the covariance winds
    up on this reference and the pendulum falls over (verdict left_region, MSE 293 rad²).
    """

    def make():
        return NIMC(F, fuzzy, adaptation=Adaptation(error_threshold=0.0, forgetting=1.0))

    name = "adaptive fuzzy NIMC (RLS every sample, 125 rules)"
    py = timed(plant, make, SHORT, engine="python")
    one = timed(plant, make, 1, engine="casadi", jit=False)
    vm = timed(plant, make, LONG_ADAPTIVE, engine="casadi", jit=False)
    short_vm = timed(plant, make, SHORT, engine="casadi", jit=False)
    rows = [
        (f"{name}: Python loop, per step (20 s run)", py / SHORT * 1e6, "µs", ""),
        (f"{name}: compiled (CasADi VM), fixed cost of a run", one * 1e3, "ms", ""),
        (f"{name}: compiled (CasADi VM), per step", (vm - one) / LONG_ADAPTIVE * 1e6, "µs", ""),
        (f"{name}: compiled (CasADi VM), 20 s run all-in", short_vm * 1e3, "ms", ""),
    ]
    if jit.c_compiler() is not None:  # the C loop: the covariance updated in place
        first = timed(plant, make, LONG_ADAPTIVE, engine="casadi", jit=True)
        cached = timed(plant, make, LONG_ADAPTIVE, engine="casadi", jit=True)
        one_c = timed(plant, make, 1, engine="casadi", jit=True)
        per = (cached - one_c) / LONG_ADAPTIVE
        short_c = timed(plant, make, SHORT, engine="casadi", jit=True)
        rows += [
            (f"{name}: C loop, compile (first run) minus cached run", first - cached, "s", ""),
            (f"{name}: C loop (cached), fixed cost of a run", one_c * 1e3, "ms", ""),
            (f"{name}: C loop (gcc -O3 -march=native), per step", per * 1e6, "µs", "≤ 10 µs"),
            (f"{name}: C loop, 20 s run all-in", short_c * 1e3, "ms", ""),
            (f"{name}: C loop speed-up per step over the Python loop", py / SHORT / per, "×", ""),
        ]
    return rows


if __name__ == "__main__":
    print_table(main())
