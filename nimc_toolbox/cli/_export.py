"""``nimc export``: a controller for a plant, written as a C source and header.

The controller is built as ``nimc simulate`` builds it (the exact or the identified
fuzzy inverse in a NIMC loop, or a tuned PID / PID-FLC) and written by
:func:`~nimc_toolbox.codegen.export_c`. A dissertation plant uses its own filter and
its shipped baseline gains unless ``--ts`` asks for another filter (the baselines are
then tuned for it, as for a plant file).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..codegen import check_c_name, check_export_folder, export_c
from ..controllers import NIMC, Adaptation, ExactInverse
from ..design import IdentificationRecipe, baseline, identify, identify_state, tune_baseline
from ..exceptions import InvalidParameterError, NotCompilableError
from ..experiments import plant_names, plant_spec
from ..filters import design_filter, run_scales
from ..plants import Plant, StateSpacePlant
from ..references import initial_state, parse_reference
from ._common import (
    add_identification_options,
    add_inverse_option,
    load_inverse,
    load_plant,
    parse_u_limit,
    recipe_from_args,
)

__all__ = ["add_parser"]

KINDS = ("exact", "fuzzy", "adaptive", "pid", "pidflc")
"""The controllers ``nimc export`` builds."""


def _plant_and_filter(args: argparse.Namespace) -> tuple[Plant, Any, Any, str]:
    """(design plant, filter F, fuzzy inverse structure, where F came from)."""
    if args.plant in plant_names():
        spec = plant_spec(args.plant)
        plant = spec.plant(spec.tables[0])
        if args.ts is None:
            return plant, spec.filter, spec.structure, "the dissertation's filter"
        structure = spec.structure
    else:
        plant = load_plant(args.plant)
        structure = None
        if args.ts is None:
            raise InvalidParameterError(
                "--ts is needed for a plant file (the filter's settling time)"
            )
    zeta = None if plant.order == 1 else (0.9 if args.zeta is None else args.zeta)
    F = design_filter(args.ts, zeta, order=plant.order)
    unit = plant.time_unit or "s"
    return plant, F, structure, f"ts = {args.ts:g} {unit}" + (f", zeta = {zeta:g}" if zeta else "")


def _controller(args: argparse.Namespace, plant: Plant, F: Any, structure: Any) -> tuple:
    """(controller, how it was made)."""
    u_limit = parse_u_limit(args.u_limit)
    limits: dict[str, Any] = {"u_limit": u_limit}
    on_state = isinstance(plant, StateSpacePlant)
    if on_state:  # internal states: the inverse runs on its model's state (as simulate's)
        limits.update(structure="classic", model=plant)
    if args.controller == "exact":
        return NIMC(F, ExactInverse(plant), **limits), "the exact inverse"
    if args.controller in ("fuzzy", "adaptive"):
        if args.inverse:  # learned elsewhere (e.g. `nimc identify` from a log)
            inverse, made = load_inverse(args.inverse, plant), f"loaded from {args.inverse}"
        elif on_state:
            inverse = identify_state(plant, F, dt=args.dt, integrator=args.integrator).inverse
            made = "identified on the model's state"
        else:
            if args.plant in plant_names() and args.ts is None:  # the dissertation's recipe
                recipe = IdentificationRecipe.dissertation(integrator=args.integrator, dt=args.dt)
            else:
                recipe = recipe_from_args(args, integrator=args.integrator, dt=args.dt)
            inverse = identify(plant, F, recipe, structure=structure, u_limit=u_limit).inverse
            made = "identified"
        if args.controller == "adaptive":  # §3.8 as printed (the supervisor is Python only)
            c = NIMC(F, inverse, adaptation=Adaptation(), **limits)
            return c, f"{made} {inverse!r}, adapted on line (Adaptation())"
        return NIMC(F, inverse, **limits), f"{made} {inverse!r}"
    shipped = (
        plant_spec(args.plant).tuned.get(args.controller) if args.plant in plant_names() else None
    )
    if shipped is not None and args.ts is None and args.u_limit is None:
        gains, how = shipped, "the shipped tuned gains"
    else:
        reference = parse_reference(args.reference)
        tuned = tune_baseline(args.controller, plant, F, reference, dt=args.dt, u_limit=u_limit)
        gains, how = tuned.gains, f"gains tuned on {args.reference!r}"
    return baseline(args.controller, plant, gains, F, u_limit=u_limit), how


def run(args: argparse.Namespace) -> int:
    """Build the controller, export it, print what was written."""
    name = check_c_name(args.name or args.controller)
    out = Path(args.out)
    try:  # refuse a folder that cannot be written before identifying or tuning anything
        check_export_folder(out, [f"{name}.c", f"{name}.h"], overwrite=args.overwrite)
    except InvalidParameterError as exc:
        text = str(exc).replace("pass overwrite=True", "pass --overwrite")
        raise InvalidParameterError(f"--out: {text}") from None
    start = time.perf_counter()
    plant, F, structure, filter_note = _plant_and_filter(args)
    if args.dt is None:  # the loop's and the identification's: the filter's time scale
        args.dt = run_scales(F, plant.n_outputs).dt
    controller, how = _controller(args, plant, F, structure)
    y0 = initial_state(plant)[: plant.n_outputs] if args.y0 is None else np.array(args.y0)
    try:
        exported = export_c(
            controller,
            out,
            args.dt,
            y0,
            name=name,
            overwrite=args.overwrite,
            time_unit=plant.time_unit or "s",
        )
    except NotCompilableError as exc:
        raise InvalidParameterError(f"--controller {args.controller}: {exc}") from None
    seconds = time.perf_counter() - start
    unit = plant.time_unit or "s"
    print(f"{plant.name} {args.controller} ({how}; {filter_note}; dt = {args.dt:g} {unit})")
    print(f"  {controller!r}")
    print(
        f"  state {exported.n_states}, signals {sum(s.size for s in exported.signals)}, "
        f"blocks {', '.join(exported.blocks)}; at rest at y0 = {np.asarray(y0).tolist()}"
        + (f" ({exported.name}_reset(state, y0) for another start)" if exported.has_reset else "")
    )
    print(f"wrote {exported.source} and {exported.header} in {seconds:.1f} s")
    print(f"  build: cc -O2 -c {exported.source.name} (link with -lm)")
    return 0


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas, got {text!r}"
        ) from None


def add_parser(sub: Any) -> None:
    """Register ``nimc export``."""
    s = sub.add_parser(
        "export",
        help="write a controller's step as C (a source and a header, libm only)",
        description="PLANT is a dissertation plant or path/to/file.py:NAME defining a Plant "
        "(a plant file needs --ts). Writes OUT/NAME.c and OUT/NAME.h: a state struct, "
        "NAME_init and NAME_step(state, r, y, u) -> fault code. 'adaptive' is the fuzzy "
        "NIMC with the adaptive strategy and RLS in the C (its step copies the RLS "
        "covariance: tens of microseconds).",
    )
    s.add_argument("plant", metavar="PLANT", help=f"one of {list(plant_names())} or file.py:NAME")
    s.add_argument("--controller", default="exact", choices=list(KINDS))
    s.add_argument(
        "--ts", type=float, help="the filter's 2 %% settling time, in the plant's time unit"
    )
    s.add_argument("--zeta", type=float, help="the filter's damping (default 0.9)")
    s.add_argument(
        "--dt",
        type=float,
        help="sampling period (plant time unit), of the identification too (default the "
        "filter's settling time / 150, 1-2-5 rounded)",
    )
    s.add_argument("--out", required=True, metavar="DIR", help="folder of the C files")
    s.add_argument("--name", help="prefix of the C names (default the controller's kind)")
    s.add_argument(
        "--y0",
        type=_floats,
        help="outputs the controller starts at rest at, comma-separated "
        "(default the middle of the operating range)",
    )
    s.add_argument("--u-limit", help="input saturation: U (|u| <= U) or LOW:HIGH, one per input")
    s.add_argument(
        "--integrator",
        default="rk_checked",
        help="plant integrator of the fuzzy inverse's identification runs "
        "(default rk_checked: RK4 checked against cvodes, compiled)",
    )
    s.add_argument(
        "--reference",
        default="square",
        help="reference the baselines are tuned on, when they are (see nimc simulate)",
    )
    add_identification_options(s)
    add_inverse_option(s)
    s.add_argument("--overwrite", action="store_true", help="replace existing C files")
    s.set_defaults(func=run)
