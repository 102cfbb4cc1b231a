"""Solve time per sample of NMPC (issue #19) beside the NIMC step, and the plants table.

Run: ``python benchmarks/bench_nmpc.py`` (horizons 10/20/40 on the inverted pendulum of
Table 4.2 with the Table 4.1 model, both solvers, the exact-inverse NIMC step of the same
run, and do-mpc if it is installed); ``python benchmarks/bench_nmpc.py --plants`` (the
four dissertation plants, nominal and under Table 4.2, 20 s square runs: MSE, effort,
chatter and solve times of NMPC beside the exact-inverse NIMC, for docs/nmpc.md);
``python benchmarks/bench_nmpc.py --harness`` (issue #32: the NMPC as the harness runs
it, CPU and wall seconds: ``compare``'s two NMPC runs on the README's tank, nominal and
drifted, from a fresh copy of one controller, and the NMPC part of ``nimc reproduce``,
its 12 runs of the realistic setting; with the load average, which wall times follow).
Solve times are wall times of the solver call on a machine whose 2 cores other jobs
share: read the medians, the maxima are noisy.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from common import best, check_tracking, print_table

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, NMPC, ExactInverse, NMPCSettings, solver_statistics
from nimc_toolbox.controllers.nmpc._design import ReferencePreview
from nimc_toolbox.experiments import plant_spec
from nimc_toolbox.filters import DiscreteFilter
from nimc_toolbox.plants import make_stepper

DT = 0.01
PLANTS = ("inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot")


def horizon_rows(seconds: float = 10.0) -> list[tuple[str, float, str, str]]:
    """NMPC solve times for N = 10, 20, 40 and the NIMC step, inverted pendulum 4.2."""
    spec = plant_spec("inverted_pendulum")
    model, true = spec.plant("4.1"), spec.plant("4.2")
    rows = []
    for solver in ("ipopt", "sqp-rti"):
        for N in (10, 20, 40):
            c = NMPC(spec.filter, model, solver=solver, settings=NMPCSettings(horizon=N))
            t0 = time.perf_counter()
            c.reset(DT, np.zeros(1))
            build = time.perf_counter() - t0
            res = simulate(true, c, "square", DT, seconds, "cvodes")
            st = solver_statistics(res.signals)
            h = c.prediction_interval
            tag = f"{solver}, N = {N} (h = {h:.2f} s)"
            check_tracking(res, f"NMPC {tag}")
            rows += [
                (f"build, {tag}", build, "s", ""),
                (f"solve median, {tag}", st["solve_time_median"] * 1e3, "ms", ""),
                (f"solve max, {tag}", st["solve_time_max"] * 1e3, "ms", ""),
                (f"NMPC.step median, {tag}", st["step_time_median"] * 1e3, "ms", ""),
                (f"iterations median, {tag}", st["iterations_median"], "", ""),
                (f"MSE, {tag}", float(res.mse[0]), "rad²", ""),
            ]
    nimc = NIMC(spec.filter, ExactInverse(model))
    nimc.reset(DT, np.zeros(1))
    step = best(lambda: nimc.step([0.1], [0.0]), 2000)
    rows.append(("NIMC.step all-in (exact inverse)", step * 1e6, "µs", ""))
    # timed on the model's own plant: on the Table 4.2 plant the exact NIMC's verdict is
    # "inaccurate" (rms error about 10 % of y_d's spread), and no time is reported for a
    # run that does not track; its MSE there is reported below
    t0 = time.perf_counter()
    res = simulate(model, NIMC(spec.filter, ExactInverse(model)), "square", DT, seconds, "cvodes")
    per = (time.perf_counter() - t0) / round(seconds / DT)
    check_tracking(res, "simulate per step, NIMC")
    rows.append(("simulate per step, NIMC (cvodes, Table 4.1 plant)", per * 1e6, "µs", ""))
    res = simulate(true, NIMC(spec.filter, ExactInverse(model)), "square", DT, seconds, "cvodes")
    verdict = res.verdict.kind.value
    rows.append((f"MSE, NIMC on Table 4.2 ({verdict})", float(res.mse[0]), "rad²", ""))
    rows += dompc_rows()
    return rows


def dompc_rows(samples: int = 300) -> list[tuple[str, float, str, str]]:
    """do-mpc 5 on the same model, grid (uniform h of N = 20), weights and IPOPT, if installed."""
    try:
        import do_mpc  # optional: the evaluation of issue #19, not a dependency
    except ImportError:
        return []
    import casadi as ca

    spec = plant_spec("inverted_pendulum")
    model = spec.plant("4.1")
    ref = NMPC(spec.filter, model)
    ref.reset(DT, np.zeros(1))
    N, h, w = 20, ref.prediction_interval, ref.weights
    t0 = time.perf_counter()
    step = make_stepper(model, h, "rk").step_function
    m = do_mpc.model.Model("discrete", "SX")
    x = m.set_variable("_x", "x", (2, 1))
    u = m.set_variable("_u", "u", (1, 1))
    yd = m.set_variable("_tvp", "yd")
    m.set_rhs("x", step(x, u, ca.DM(model.parameter_vector)))
    m.setup()
    mpc = do_mpc.controller.MPC(m)
    mpc.settings.n_horizon = N
    mpc.settings.t_step = h
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "ipopt.tol": 1e-8,
        "expand": True,
    }
    e = x[0] - yd
    mpc.set_objective(
        lterm=w.output[0] * e**2,
        mterm=w.terminal[0] * e**2 + w.terminal[1] * x[1] ** 2,
    )
    mpc.set_rterm(u=w.move[0])
    # the same target as NMPC's: the filter's preview for the held reference, at the nodes
    filt = DiscreteFilter(spec.filter, DT)
    filt.reset(np.zeros(1))
    mult = ref.multiple
    preview = ReferencePreview.identify(filt, np.array([j * mult - 1 for j in range(1, N + 1)]))
    target = {"yd": np.zeros(N)}
    tvp = mpc.get_tvp_template()

    def tvp_fun(_t):
        for j in range(N):
            tvp["_tvp", j + 1, "yd"] = target["yd"][j]
        tvp["_tvp", 0, "yd"] = target["yd"][0]
        return tvp

    mpc.set_tvp_fun(tvp_fun)
    mpc.setup()
    build = time.perf_counter() - t0
    sim = make_stepper(model, DT, "rk")
    sim.reset(np.zeros(2))
    xv = np.zeros(2)
    mpc.x0 = xv
    mpc.set_initial_guess()
    times = []
    for k in range(samples):
        r = np.array([0.2 if k * DT < 5 else -0.2])
        V = filt.step(r)
        target["yd"] = preview(V, r, r)[:, 0, 0]
        t1 = time.perf_counter()
        uk = mpc.make_step(xv)
        times.append(time.perf_counter() - t1)
        sim.step(uk.ravel())
        xv = sim.state
    return [
        (
            f"do-mpc {do_mpc.__version__} build, IPOPT, N = 20 (uniform h = {h:.2f} s)",
            build,
            "s",
            "",
        ),
        ("do-mpc make_step median (true state, nominal)", np.median(times) * 1e3, "ms", ""),
        ("do-mpc make_step max", float(np.max(times)) * 1e3, "ms", ""),
    ]


def plant_table(seconds: float = 20.0) -> None:
    """Markdown table of the four plants, nominal and Table 4.2, NMPC beside NIMC."""
    print(
        "| plant | table | controller | MSE | u_peak | u_rms | u_tv | chatter "
        "| solve median (ms) | solve max (ms) | failures |"
    )
    print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for name in PLANTS:
        spec = plant_spec(name)
        model = spec.plant("4.1")
        for table in ("4.1", "4.2"):
            true = spec.plant(table)
            runs = {
                "NMPC ipopt": NMPC(spec.filter, model),
                "NMPC sqp-rti": NMPC(spec.filter, model, solver="sqp-rti"),
                "NIMC exact": NIMC(spec.filter, ExactInverse(model)),
            }
            for label, c in runs.items():
                res = simulate(true, c, "square", DT, seconds, "cvodes")
                m = res.metrics()
                chans = res.outputs

                def col(key, m=m, chans=chans):
                    return " / ".join(f"{m[ch][key]:.3g}" for ch in chans)

                st = solver_statistics(res.signals) if isinstance(c, NMPC) else None
                solve = (
                    f"{st['solve_time_median'] * 1e3:.2f} | {st['solve_time_max'] * 1e3:.1f} "
                    f"| {st['failures']:.0f}"
                    if st
                    else "- | - | -"
                )
                mse = " / ".join(f"{v:.3g}" for v in res.mse)
                print(
                    f"| {name} | {table} | {label} | {mse} | {col('u_peak')} | {col('u_rms')} "
                    f"| {col('u_tv')} | {col('chatter')} | {solve} |",
                    flush=True,
                )


def harness_rows() -> list[tuple[str, float, str, str]]:
    """The NMPC in compare (README's tank) and in reproduce (realistic setting), CPU and wall."""
    import copy
    import os
    from pathlib import Path

    from nimc_toolbox.experiments._solver import NMPC_SOLVER
    from nimc_toolbox.experiments.reproduction._reproduction import reproduce_runs

    sys.path.insert(0, str(Path(__file__).parents[1] / "examples"))
    from compare_own_plants import tank  # the README's tank

    from nimc_toolbox.filters import design_filter
    from nimc_toolbox.references import square

    rows = [("load average at the start (2 cores)", os.getloadavg()[0], "", "")]
    plant, F, ref = tank(), design_filter(2.0, order=1), square(0.8, 1.6, 10.0)
    proto = NMPC(F, plant, solver=NMPC_SOLVER)  # compare copies one controller per run
    cpu, wall = time.process_time(), time.perf_counter()
    for label, true in (("nominal", plant), ("drifted k = 0.9", plant.with_parameters(k=0.9))):
        res = simulate(true, copy.deepcopy(proto), ref, DT, 20.0, "rk_checked")
        verdict = res.verdict.kind.value
        if verdict != "saturated":  # the tank's inflow >= 0 acts at the step down: it works
            check_tracking(res, f"tank {label}")
        label = f"{label} ({verdict})"
        st = solver_statistics(res.signals)
        rows += [
            (f"compare tank {label}: solve median", st["solve_time_median"] * 1e6, "µs", ""),
            (f"compare tank {label}: NMPC.step median", st["step_time_median"] * 1e6, "µs", ""),
            (f"compare tank {label}: MSE", float(res.mse[0]), "m²", ""),
        ]
    rows += [
        ("compare tank, NMPC nominal + drifted, CPU", time.process_time() - cpu, "s", ""),
        ("compare tank, NMPC nominal + drifted, wall", time.perf_counter() - wall, "s", ""),
    ]
    cpu, wall = time.process_time(), time.perf_counter()
    rep = reproduce_runs(settings=("realistic",), controllers=("nmpc",), ablations=False)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    # the part's time is every run's, as nimc reproduce spends it; the runs that do not
    # track (the reproduction reports them as such) are named
    lost = [
        f"{r.scenario.plant.name} {r.scenario.table}: {r.result.verdict.kind.value}"
        for r in rep.runs
        if r.result.verdict.kind.value != "tracking"
    ]
    what = f"reproduce NMPC part ({len(rep.runs)} runs"
    what += f"; not tracking: {lost}" if lost else ""
    rows += [
        (f"{what}), CPU", cpu, "s", ""),
        (f"{what}), wall", wall, "s", ""),
        ("load average at the end", os.getloadavg()[0], "", ""),
    ]
    return rows


if __name__ == "__main__":
    if "--harness" in sys.argv:
        print_table(harness_rows())
    elif "--plants" in sys.argv:
        plant_table()
    else:
        print_table(horizon_rows())
