"""The fuzzy inverse learned from logged data only (issue 30's done-when measurement).

Three plants of our own (not the dissertation's), in their own scales:

* ``tank`` (order 1): a level in metres over hours, a pump through a soft saturation;
* ``spring`` (order 2): a hardening spring in metres near 1e-2 over milliseconds, the
  input through ``tanh``;
* ``thermal`` (order 3): a three-lag chain with a ``sin`` nonlinearity and an input gain
  that depends on the output.

Each is logged for 4000 samples with white sensor noise of ``--noise`` (default 1 %)
of the operating span, ``--loop closed`` (default): under a PID (the user's: tuned once
on the model by :func:`nimc_toolbox.design.tune_baseline` on a clean sensor, derivative
filtered over Td/10, at least five samples (``--pid-tf``), saturated at the input range) that
sees the noisy sensor and tracks an APRBS reference over the operating range
(:func:`nimc_toolbox.design.excitation` with ``kind="reference"``, holds a third to
4/3 of the filter's settling time, as the validation's steps), widened after two pilot
logs of 1/8 the samples each (``--pilot 0.125 --rounds 2``; ``--pilot 0`` for none:
:func:`nimc_toolbox.design.widen_reference` stretches the reference by the loop's
shortfall per side so the log reaches the operating range's ends), or ``--loop open``: a
rate-limited APRBS input over the inputs that hold the operating range, widened by a
quarter. The log alone goes to :func:`nimc_toolbox.design.identify_from_data` with
``order="auto"`` (and ``closed_loop=True`` for a closed-loop log). The fuzzy NIMC
from the log then runs on the *true* plant (noise-free
sensor) on held-out random steps over the operating range next to the exact-inverse
NIMC (:func:`nimc_toolbox.design._check.validate_inverse`): normalised MSE (MSE/span^2).
Both run with ``u_limit`` = the input range for the tank (its pump cannot make a
negative flow; ``--u-limit all`` for every plant, ``none`` for none).

Run: ``PYTHONPATH=$PWD python benchmarks/identification_from_data.py [--noise 0.01]
[--plants tank,spring,thermal] [--seed 1] [--loop closed|open]
[--ridge default|none|gcv|X] [--reach default|none] [--u-limit pump|all|none]
[--select held-out|loop] [--pilot 0.125] [--rounds 2] [--fit-region none|operating]``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import casadi as ca
import numpy as np

from nimc_toolbox.controllers import PID
from nimc_toolbox.design import (
    IdentificationData,
    excitation,
    identify_from_data,
    span_coverage,
    tune_baseline,
    widen_reference,
)
from nimc_toolbox.design._check import validate_inverse
from nimc_toolbox.exceptions import NimcError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant, make_stepper
from nimc_toolbox.simulation import simulate


def plants(op: dict | None = None) -> dict[str, tuple[Plant, float, float, float]]:
    """name -> (plant, dt, plant settling time, filter settling time), own time units.

    ``op``: name -> an operating range to use instead of the plant's (``--range log``).
    """
    op = op or {}
    tank = Plant(
        lambda d, u, p: d[1] + 0.8 * ca.sqrt(ca.fmax(d[0], 1e-6))
        - 0.5 * u * (1 + 0.3 * ca.tanh(u)),
        order=1, outputs=["h"], inputs=["q"], parameters={},
        operating_range=[op.get("tank", (0.5, 2.0))], input_range=[(0.0, 6.0)], name="tank",
    )  # fmt: skip
    spring = Plant(
        lambda d, u, p: d[2] + 30 * d[1] + 4e4 * d[0] + 1e8 * d[0] ** 3 - 2e3 * ca.tanh(u),
        order=2, outputs=["x"], inputs=["v"], parameters={},
        operating_range=[op.get("spring", (-0.02, 0.02))], input_range=[(-2.5, 2.5)], name="spring",
    )  # fmt: skip
    thermal = Plant(
        lambda d, u, p: d[3] + 3 * d[2] + 3 * d[1] + d[0] + 0.2 * ca.sin(d[0])
        - (1 + 0.2 * ca.cos(d[0])) * u,
        order=3, outputs=["T"], inputs=["P"], parameters={},
        operating_range=[op.get("thermal", (-1.0, 1.0))], input_range=[(-5.0, 5.0)], name="thermal",
    )  # fmt: skip
    return {
        "tank": (tank, 0.05, 10.0, 6.0),
        "spring": (spring, 5e-4, 0.25, 0.05),
        "thermal": (thermal, 0.02, 8.0, 4.0),
    }


def make_log(plant: Plant, dt: float, ts: float, noise: float, n: int, seed: int):
    """An open-loop APRBS log of the plant with sensor noise (share of operating span)."""
    lo, hi = plant.operating_range[0]
    ua, ub = (float(plant.equilibrium([v]).u[0]) for v in (lo, hi))
    ulo, uhi = min(ua, ub), max(ua, ub)
    wide = 0.25 * (uhi - ulo)
    rng_u = (ulo - wide, uhi + wide)
    ex = excitation(
        [rng_u], dt=dt, settling_time=ts, order=plant.order, n_samples=n, seed=seed,
        rate_limit=(rng_u[1] - rng_u[0]) / (0.2 * ts),
    )  # fmt: skip
    x0 = plant.equilibrium([0.5 * (lo + hi)]).x
    Y, _ = make_stepper(plant, dt, "rk").run(ex.signal[1:], x0)
    Y = Y if len(Y) == n else np.vstack([[0.5 * (lo + hi)], Y])  # y_0 ... y_N
    rng = np.random.default_rng(seed + 100)
    Ylog = Y + noise * (hi - lo) * rng.standard_normal(Y.shape)
    return IdentificationData(ex.t, ex.signal, Ylog, source=f"{plant.name} log")


class Dithered:
    """A controller with a seeded white dither added to its output, then saturated."""

    def __init__(self, inner, dither: np.ndarray, limits: tuple[float, float]) -> None:
        self.inner, self.dither, self.limits, self.k = inner, dither, limits, 0

    def reset(self, dt: float, y0: np.ndarray) -> None:
        self.inner.reset(dt, y0)
        self.k = 0

    def step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        u = self.inner.step(r, y) + self.dither[min(self.k, len(self.dither) - 1)]
        self.k += 1
        return np.clip(u, *self.limits)


def make_closed_loop_log(
    plant: Plant, dt: float, ts_f: float, noise: float, n: int, seed: int, tf: float = 0.0,
    dither: float = 0.0, pid_budget: tuple[int, int] = (6, 5), hold: float = 1.0,
    pilot: float = 0.125, rounds: int = 2,
):  # fmt: skip
    """A log of the plant under a PID tracking an APRBS reference, noisy sensor.

    ``pilot`` > 0: first a pilot log of that share of ``n`` under the reference, then
    the log under the reference widened from it (:func:`widen_reference`); 0: one log.
    """
    lo, hi = plant.operating_range[0]
    F = design_filter(ts_f, None if plant.order == 1 else 0.9, order=plant.order)
    ex = excitation(
        [(lo, hi)], dt=dt, settling_time=hold * 8 / 3 * ts_f, order=plant.order, n_samples=n + 1,
        seed=seed, kind="reference", dither=0.0,
    )  # fmt: skip
    r = ex.signal[:, 0]
    k = int(20 * ts_f / dt)
    it, pop = pid_budget  # the differential evolution's generations and population
    g = tune_baseline("pid", plant, F, r[:k], dt=dt, t_final=(k - 1) * dt, maxiter=it, popsize=pop)
    g = g.gains
    # the derivative filter: Td / 10 (Astrom and Hagglund's N = 10), at least the PID's
    # own five samples; or --pid-tf shares of the filter's settling time
    tf_ = tf * ts_f if tf > 0 else max(0.1 * g["kd"][0] / g["kp"][0], 5 * dt)
    pid = PID(F, g["kp"], g["ki"], g["kd"], tf=tf_, u_limit=[tuple(plant.input_range[0])])
    ctrl = pid
    if dither > 0:  # white, a share of the input range's span, on the PID's output
        ulo, uhi = (float(v) for v in plant.input_range[0])
        d = dither * (uhi - ulo) * np.random.default_rng(seed + 200).standard_normal((n + 1, 1))
        ctrl = Dithered(pid, d, (ulo, uhi))

    def run(ref, samples, noise_seed):
        return simulate(
            plant, ctrl, ref, dt, samples * dt, "rk", measurement_noise=noise * (hi - lo),
            seed=noise_seed,
        )  # fmt: skip

    k_p = int(pilot * n)
    for i in range(rounds if pilot > 0 else 0):  # pilots, the reference stretched after each
        first = IdentificationData.from_simresult(run(ex.signal[: k_p + 1], k_p, seed + 300 + i))
        ex = widen_reference(ex, first, plant.operating_range).excitation
    r = ex.signal[:, 0]
    res = run(r, n, seed)
    return IdentificationData.from_simresult(res, source=f"{plant.name} closed-loop log")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise", type=float, default=0.01)
    ap.add_argument("--plants", default="tank,spring,thermal")
    ap.add_argument("--samples", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--loop", choices=["closed", "open"], default="closed")
    ap.add_argument(
        "--pid-tf", type=float, default=0.0,
        help="the PID's derivative filter, share of the filter's settling time (0: Td/10)",
    )  # fmt: skip
    ap.add_argument(
        "--pilot", type=float, default=0.125,
        help="closed loop: a pilot log of this share of --samples, then the log under the "
        "reference widened from it (design.widen_reference); 0: the reference as drawn",
    )  # fmt: skip
    ap.add_argument("--rounds", type=int, default=2, help="pilot rounds (each --pilot long)")
    ap.add_argument("--dither", type=float, default=0.0, help="share of the input span")
    ap.add_argument(
        "--pid-budget", default="6,5",
        help="the logging PID's tuning: differential evolution's maxiter,popsize "
        "(6,5: a quick tuning; 12,6: tune_baseline's defaults)",
    )  # fmt: skip
    ap.add_argument(
        "--hold", type=float, default=1.0,
        help="the logged reference's holds, times the default (a third to 4/3 of the "
        "filter's settling time)",
    )  # fmt: skip
    ap.add_argument(
        "--ridge", default="default",
        help="FBF ridge: default (the library's, 1 sample), none, gcv, or a number",
    )  # fmt: skip
    ap.add_argument(
        "--reach", default="default",
        help="derivative domain: default (2x the filter's peaks), or none (the data's)",
    )  # fmt: skip
    ap.add_argument(
        "--range", choices=["operating", "log"], default="operating",
        help="validation steps over the plant's operating range, or the log's 1-99 %% range",
    )  # fmt: skip
    ap.add_argument(
        "--u-limit", choices=["pump", "all", "none"], default="pump",
        help="validate with u_limit = the input range: the tank's pump only, all, none",
    )  # fmt: skip
    ap.add_argument(
        "--fit-region", choices=["operating", "none"], default="none",
        help="identify_from_data(region=): the plant's operating range, or none (the log's)",
    )  # fmt: skip
    ap.add_argument("--ridge-prior", choices=["affine", "zero"], default="affine")
    ap.add_argument(
        "--select", choices=["held-out", "loop"], default="held-out",
        help="window and terms: held-out error of u, or the loop on the log's model",
    )  # fmt: skip
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    rows = []
    for name in args.plants.split(","):
        plant, dt, ts, ts_f = plants()[name]
        closed = args.loop == "closed"
        if closed:
            data = make_closed_loop_log(
                plant, dt, ts_f, args.noise, args.samples, args.seed, args.pid_tf, args.dither,
                tuple(int(v) for v in args.pid_budget.split(",")), args.hold, args.pilot,
                args.rounds,
            )  # fmt: skip
        else:
            data = make_log(plant, dt, ts, args.noise, args.samples, args.seed)
        F = design_filter(ts_f, None if plant.order == 1 else 0.9, order=plant.order)
        # the tank's pump cannot make a negative flow: both NIMCs run inside its range
        limited = args.u_limit == "all" or (args.u_limit == "pump" and name == "tank")
        t0 = time.perf_counter()
        kw: dict = {"ridge_prior": args.ridge_prior}
        if args.ridge != "default":
            named = {"none": None, "gcv": "gcv"}
            kw["ridge"] = named[args.ridge] if args.ridge in named else float(args.ridge)
        if args.reach != "default":
            kw["reach"] = None if args.reach == "none" else float(args.reach)
        sel_kw = {"select": args.select} if closed else {}
        if args.fit_region == "operating":
            kw["region"] = plant.operating_range
        try:
            res = identify_from_data(
                data,
                design_filter(ts_f, 0.9, order=4),
                order="auto",
                closed_loop=closed,
                **kw,
                **sel_kw,
            )
        except NimcError as exc:
            rows.append((name, plant.order, "refused", "", "", "", str(exc)[:120]))
            print(rows[-1], flush=True)
            continue
        sel = res.selection
        found = res.order
        line = (
            f"{name}: true order {plant.order}, found {found} (cv {sel.cv_order}, "
            f"lipschitz {sel.lipschitz_order}); cv {[f'{v:.3g}' for v in sel.validation_rms]}"
            f" Q {[f'{v:.3g}' for v in sel.lipschitz]}; window {res.window}, "
            f"{res.inverse.models[0].n_mf} terms, {time.perf_counter() - t0:.1f} s"
        )
        print(line, flush=True)
        if found != plant.order:  # learn at the true order too, to see the tracking
            res = identify_from_data(data, F, order=plant.order, closed_loop=closed, **kw, **sel_kw)
        true = plant
        if args.range == "log":  # the same plant, judged over what the log covered
            q = tuple(float(v) for v in np.quantile(data.y, [0.01, 0.99]))
            true = plants({name: q})[name][0]
        v = validate_inverse(
            true, F, res.inverse, dt=dt, hold=(ts_f / 3, 4 * ts_f / 3),
            n_samples=int(16 * ts_f / dt), formulation="robust", integrator="rk",
            u_limit=[tuple(plant.input_range[0])] if limited else None, seed=args.seed + 7,
        )  # fmt: skip
        ratio = v.nmse / v.exact_nmse if v.exact_nmse else float("nan")
        # the raw log's 1-99 % span against the operating range (what region= would flag)
        span = span_coverage(data.y, plant.operating_range, data.output_names).share[0]
        rows.append(
            (name, plant.order, found, f"{v.exact_nmse:.3g}", f"{v.nmse:.3g}", f"{ratio:.3g}",
             f"held-out u rms {res.validation_rms[0]:.3g}; log spans {span:.0%} of the range")
        )  # fmt: skip
        print(rows[-1], flush=True)
    print(
        f"\n{args.loop}-loop logs, noise {args.noise:g} of span, {args.samples} samples, "
        f"seed {args.seed}, u_limit {args.u_limit}, validation over the {args.range} range"
    )
    print("| plant | true order | found | exact nMSE | fuzzy-from-log nMSE | ratio | note |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print("| " + " | ".join(str(c) for c in r) + " |")


if __name__ == "__main__":
    main()
