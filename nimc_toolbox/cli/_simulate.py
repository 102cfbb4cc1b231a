"""``nimc simulate``: one run of one controller, on a dissertation plant or a plant file."""

from __future__ import annotations

import argparse
import math
import warnings
from typing import Any

from ..controllers import (
    NIMC,
    NMPC,
    Adaptation,
    AdaptiveStrategy,
    ExactInverse,
    SupervisedStrategy,
)
from ..design import baseline, identify, identify_state, tune_baseline
from ..estimation import make_estimator
from ..exceptions import InvalidParameterError, RLSWindupWarning
from ..experiments import (
    NMPC_SOLVER,
    SETTINGS,
    build_controller,
    identify_for,
    input_violation,
    plant_names,
    scenario,
    setting_name,
    solver_record,
)
from ..filters import design_filter
from ..plants import StateSpacePlant
from ..simulation import SimResult, effort_metrics, sensor_note, simulate
from ._common import (
    SCALED_HELP,
    add_identification_options,
    add_inverse_option,
    add_output_options,
    add_sensor_options,
    check_outputs,
    load_inverse,
    load_plant,
    noise_sd_arg,
    parse_u_limit,
    recipe_from_args,
    save_figure,
    scaled_run,
    sensor_noise_sd,
    write_json,
)

__all__ = ["add_parser", "parse_drift"]

DISSERTATION_T_FINAL = 20.0
"""Horizon of a dissertation plant's run (its tables' 20 s)."""


def parse_drift(items: list[str] | None) -> dict[str, float]:
    """``["k=0.9", "m=2"]`` -> ``{"k": 0.9, "m": 2.0}``."""
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not name.strip():
            raise InvalidParameterError(f"--drift {item!r}: write NAME=VALUE, e.g. k=0.9")
    return out


def _dissertation_run(args: argparse.Namespace) -> tuple[SimResult, str, Any]:
    if noise_sd_arg(args) is not None:
        raise InvalidParameterError(
            "--noise-sd is for plant files: a dissertation plant runs the reproduction's "
            "settings (nimc reproduce)"
        )
    if args.region is not None or args.ident_samples is not None:
        raise InvalidParameterError(
            "--region and --samples are for plant files: a dissertation plant is identified "
            "by the dissertation's recipe, as in nimc reproduce"
        )
    sc = scenario(f"{args.scenario}/{args.plant}")
    setting = setting_name(args.setting)
    form = args.formulation or SETTINGS[setting][0]
    integ = args.integrator or SETTINGS[setting][1]
    ident = None
    if args.controller == "fuzzy":
        ident = identify_for(sc.spec, setting, formulation=form, integrator=integ)
    controller = build_controller(
        args.controller,
        sc,
        setting,
        ident,
        adaptation=Adaptation() if args.adaptive else None,
        formulation=form,
        solver=args.solver,
        estimator=make_estimator(
            args.estimator,
            sc.spec.plant(sc.spec.tables[0]).order,
            model=sc.identification_plant,
            noise_sd=sensor_noise_sd(args),
        ),
    )
    how = controller.settings.solver.value if args.controller == "nmpc" else form
    res = simulate(
        sc.plant,
        controller,
        sc.reference,
        sc.dt,
        DISSERTATION_T_FINAL if args.t_final is None else args.t_final,
        integ,
        bound=1.5 if args.bound is None else args.bound,
        progress=not args.no_progress,
        **_sensor(args),
    )
    return (
        res,
        f"{sc.name} {args.controller}{' adaptive' if args.adaptive else ''} [{how}, {integ}]",
        sc.plant,
    )


def _file_run(args: argparse.Namespace) -> tuple[SimResult, str, Any]:
    nominal = load_plant(args.plant)
    if args.ts is None:
        raise InvalidParameterError("--ts is needed for a plant file (the filter's settling time)")
    zeta = None if nominal.order == 1 else (0.9 if args.zeta is None else args.zeta)
    F = design_filter(args.ts, zeta, order=nominal.order)
    dt, t_final, reference = scaled_run(args, F, nominal.n_outputs)
    drift = parse_drift(args.drift)
    plant = nominal.with_parameters(**drift) if drift else nominal
    integ = args.integrator or "rk_checked"
    u_limit = parse_u_limit(args.u_limit)
    adaptation: Any = None
    aware = noise_sd_arg(args)
    if args.adaptive:
        adaptation = Adaptation() if args.strategy == "literal" else SupervisedStrategy()
        if aware is not None:  # noise_sd builds the supervisor (with its dead zones)
            literal = args.strategy == "literal"
            adaptation = AdaptiveStrategy(Adaptation()) if literal else Adaptation()
    est = make_estimator(
        args.estimator, nominal.order, model=nominal, noise_sd=sensor_noise_sd(args)
    )
    # a plant with internal states: the inverses run on its model's state (as compare's)
    imc: dict[str, Any] = {}
    if isinstance(nominal, StateSpacePlant):
        imc = {"structure": "classic", "model": nominal}
    if args.controller == "exact":
        controller: Any = NIMC(
            F,
            ExactInverse(nominal),
            adaptation=adaptation,
            u_limit=u_limit,
            estimator=est,
            noise_sd=aware,
            **imc,
        )
    elif args.controller == "fuzzy":
        if getattr(args, "inverse", None):  # learned elsewhere (e.g. `nimc identify` from a log)
            inverse: Any = load_inverse(args.inverse, nominal)
        elif imc:  # u = C(x, w) on the model's state
            inverse = identify_state(nominal, F, dt=dt, integrator=integ).inverse
        else:
            recipe = recipe_from_args(args, integrator=integ, dt=dt)
            inverse = identify(nominal, F, recipe, u_limit=u_limit).inverse
        controller = NIMC(
            F,
            inverse,
            adaptation=adaptation,
            u_limit=u_limit,
            estimator=est,
            noise_sd=aware,
            **imc,
        )
    elif args.controller == "nmpc":
        controller = NMPC(
            F, nominal, u_limit=u_limit, solver=args.solver or NMPC_SOLVER, estimator=est
        )
    else:
        tuned = tune_baseline(args.controller, nominal, F, reference, dt=dt, u_limit=u_limit)
        controller = baseline(args.controller, nominal, tuned.gains, F, u_limit=u_limit)
    res = simulate(
        plant,
        controller,
        reference,
        dt,
        t_final,
        integ,
        bound=args.bound,  # None: stop far outside the operating region (BOUND_SPANS)
        progress=not args.no_progress,
        **_sensor(args),
    )
    where = f" drifted {drift}" if drift else ""
    title = f"{nominal.name}{where} {args.controller}{' adaptive' if args.adaptive else ''}"
    return res, title, plant


def _sensor(args: argparse.Namespace) -> dict[str, Any]:
    return {
        "measurement_noise": args.noise,
        "quantization": args.quantization,
        "seed": args.noise_seed,
    }


def run(args: argparse.Namespace) -> int:
    """Run once and print MSE, effort, chatter, limits (and the solver's figures); plot, JSON."""
    check_outputs(args)
    if args.controller == "nmpc" and args.adaptive:
        raise InvalidParameterError("--adaptive is for the NIMC; the NMPC has no adaptation")
    if args.solver is not None and args.controller != "nmpc":
        raise InvalidParameterError("--solver is for --controller nmpc")
    with warnings.catch_warnings():  # the RLS wind-up guard may warn in adaptive runs
        warnings.simplefilter("ignore", RLSWindupWarning)
        if args.plant in plant_names():
            res, title, plant = _dissertation_run(args)
        else:
            res, title, plant = _file_run(args)
    u_limit = parse_u_limit(args.u_limit) if args.plant not in plant_names() else None
    outside = input_violation(res, plant, u_limit)
    solver = solver_record(res)
    unit = res.meta.get("time_unit") or "s"
    if res.diverged:
        status = f"diverged at {res.t_diverged:.3g} {unit} ({res.cause})"
    else:
        status = str(res.verdict)
    events = res.domain_events()
    mse = ", ".join(f"{n} {m:.4g}" for n, m in zip(res.outputs, res.mse, strict=True))
    print(f"{title}: MSE {mse}; {status}")
    dt = float(res.t[1] - res.t[0]) if len(res.t) > 1 else math.nan
    print(f"  dt = {dt:g} {unit}, horizon {float(res.t[-1]):g} {unit} ({len(res.t) - 1} samples)")
    for ch, m in res.metrics().items():
        overshoot = "-" if math.isnan(m["overshoot"]) else f"{m['overshoot']:.3g} %"  # compare's
        step = (
            "no first step to measure"  # r does not step away from y_0: NaN, not a number
            if math.isnan(m["settling_time"])
            else f"settling {m['settling_time']:.3g} {unit}, overshoot {overshoot}"
        )
        print(
            f"  {ch}: {step}, input peak {m['u_peak']:.3g}, rms {m['u_rms']:.3g}, "
            f"chatter {m['chatter']:.3f}, saturated {m['saturated']:.3f}"
        )
    print(
        f"  input outside its limits at {outside['fraction']:.3f} of the samples "
        f"(by up to {outside['max']:.3g})"
    )
    effort = [effort_metrics(res.u[1:, i]) for i in range(res.u.shape[1])]
    note = sensor_note(res.meta, [e["u_tv"] for e in effort], [e["chatter"] for e in effort])
    if note is not None:  # a sensor the NIMC was not told of
        print(f"  {note}; here: --noise-sd auto")
    if events:
        first = events[0]
        print(
            f"  the learned inverse's inputs left its region {len(events)} times; first "
            f"{first.feature} = {first.peak:.4g} outside [{first.low:.4g}, {first.high:.4g}] "
            f"at t = {first.t_start:.4g} {unit}"
        )
    adaptation = res.meta.get("adaptation")
    if isinstance(adaptation, dict):  # what §3.8's strategy did, and why not if nothing
        print(
            f"  adaptation: {adaptation['rls_updates']} RLS steps, "
            f"{adaptation['stability_events']} stability and "
            f"{adaptation['large_error_events']} large-error events"
            + (f" ({adaptation['reason']})" if adaptation.get("reason") else "")
        )
    if solver is not None:
        first = solver["failure_events"][0] if solver["failures"] else None
        print(
            f"  solver: {solver['failures']} failed solves"
            + (f" (first at {first['t']:.3g} {unit}, {first['status']})" if first else "")
            + f"; solve time per sample median {1e3 * solver['solve_time_median']:.2f} ms, "
            f"max {1e3 * solver['solve_time_max']:.2f} ms; largest limit violation of a "
            f"command {solver['violation_max']:.3g}"
        )
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        save_figure(res.plot(), args.plot, overwrite=args.overwrite)
    if args.json:
        data = {
            "run": title,
            "controller": args.controller,
            "adaptive": args.adaptive,
            "mse": res.mse,
            "diverged": res.diverged,
            "t_diverged": res.t_diverged,
            "cause": res.cause,
            "verdict": res.verdict.to_dict(),
            "domain_events": [e.to_dict() for e in events],
            "metrics": res.metrics(),
            "input_violation": outside,
            "solver": solver,
            "adaptation": adaptation,
        }
        write_json(args.json, data, overwrite=args.overwrite)
    return 0


def add_parser(sub: Any) -> None:
    """Register ``nimc simulate``."""
    s = sub.add_parser(
        "simulate",
        help="run one controller on a dissertation plant or a plant file",
        description="PLANT is a dissertation plant (its scenario of Tables 4.1-4.3) or "
        "path/to/file.py:NAME defining a Plant (or a function returning one); a plant file "
        "needs --ts (the filter spec) and takes --reference, --drift and --u-limit.",
    )
    s.add_argument("plant", metavar="PLANT", help=f"one of {list(plant_names())} or file.py:NAME")
    s.add_argument(
        "--controller", default="fuzzy", choices=["fuzzy", "exact", "pidflc", "pid", "nmpc"]
    )
    s.add_argument("--adaptive", action="store_true", help="the adaptive strategy (NIMC only)")
    s.add_argument(
        "--strategy",
        choices=["supervised", "literal"],
        default="supervised",
        help="with --adaptive on a plant file: §3.8 under the supervisor (default) or as "
        "printed (the dissertation plants always run it as printed, as nimc reproduce)",
    )
    s.add_argument(
        "--solver",
        choices=["sqp-rti", "ipopt"],
        help=f"the NMPC's solver (default {NMPC_SOLVER}, as in nimc reproduce and compare)",
    )
    s.add_argument(
        "--t-final",
        type=float,
        help="horizon, in the plant's time unit (default 20 for the dissertation plants; "
        "for plant files as --dt's)",
    )
    s.add_argument("--integrator", help="override the integrator")
    s.add_argument(
        "--bound",
        type=float,
        help="divergence bound on |y| (default 1.5 for the dissertation plants, as in "
        "nimc reproduce; for plant files a run stops 1000 spans of the operating range "
        "beyond it, and the printed verdict judges the run against the range itself)",
    )
    s.add_argument("--no-progress", action="store_true")
    g = s.add_argument_group("dissertation plants")
    g.add_argument(
        "--scenario", default="4.1", choices=["4.1", "4.2", "4.3"], help="parameter table"
    )
    g.add_argument(
        "--setting",
        default="realistic",
        choices=["realistic", "dissertation"],
        help="realistic (robust formulation, ZOH, cvodes) or dissertation (eq 3.26 on the "
        "backward-difference discretisation)",
    )
    g.add_argument(
        "--formulation", choices=["robust", "dissertation"], help="override the formulation"
    )
    h = s.add_argument_group("plant files")
    h.add_argument(
        "--ts", type=float, help="the filter's 2 %% settling time, in the plant's time unit"
    )
    h.add_argument("--zeta", type=float, help="the filter's damping (default 0.9)")
    h.add_argument(
        "--reference",
        default="square",
        help="square:LOW:HIGH:PERIOD, sine:OFFSET:AMPLITUDE:PERIOD, steps:T=L,... or a name",
    )
    h.add_argument("--drift", action="append", metavar="NAME=VALUE", help="run on a drifted plant")
    h.add_argument("--u-limit", help="input saturation: U (|u| <= U) or LOW:HIGH, one per input")
    add_inverse_option(h)
    h.add_argument(
        "--dt",
        type=float,
        help=f"sampling period (plant time unit), of the identification too ({SCALED_HELP})",
    )
    add_identification_options(s)
    add_sensor_options(s, noise_aware=True)
    add_output_options(s)
    s.set_defaults(func=run)
