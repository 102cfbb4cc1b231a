"""What every ``nimc`` command shares: output checks, strict JSON, plant specs, errors."""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from typing import Any

import cloudpickle

from .._files import atomic_path, check_destination, strict_json, write_text_atomic
from .._validation import pairs_from_text
from ..controllers import FuzzyInverse, u_limit_from_text
from ..design import IdentificationRecipe
from ..estimation import ESTIMATORS
from ..exceptions import InvalidParameterError
from ..plants import Plant
from ..references import parse_reference, run_defaults

__all__ = [
    "add_identification_options",
    "add_inverse_option",
    "add_output_options",
    "add_sensor_options",
    "check_outputs",
    "load_inverse",
    "load_plant",
    "noise_sd_arg",
    "parse_pairs",
    "parse_u_limit",
    "recipe_from_args",
    "save_figure",
    "sensor_noise_sd",
    "write_json",
]


def add_sensor_options(
    parser: argparse.ArgumentParser, *, seed: bool = True, noise_aware: bool = False
) -> None:
    """The sensor flags: ``--noise``, ``--quantization``, ``--noise-seed``, ``--estimator``.

    With ``noise_aware`` also ``--noise-sd SD|auto`` (``NIMC(noise_sd=)``).
    """
    g = parser.add_argument_group("sensor")
    g.add_argument(
        "--noise",
        type=float,
        metavar="SD",
        help="white measurement noise of this sd (output units)",
    )
    g.add_argument("--quantization", type=float, metavar="Q", help="the sensor's quantiser step")
    if seed:
        g.add_argument("--noise-seed", type=int, default=0, help="seed of the noise (default 0)")
    g.add_argument(
        "--estimator",
        choices=list(ESTIMATORS),
        help="state estimator of the NIMC and NMPC (default finite-difference)",
    )
    if noise_aware:
        g.add_argument(
            "--noise-sd",
            metavar="SD|auto",
            help="NIMC(noise_sd=SD): the noise-aware NIMC settings (docs/sensors.md); "
            "'auto' takes the sensor's level (--noise, or --quantization / sqrt(12))",
        )


def sensor_noise_sd(args: argparse.Namespace) -> float | None:
    """The noise level an estimator is told: --noise, else the quantiser's Q/sqrt(12)."""
    if args.noise:
        return float(args.noise)
    if args.quantization:
        return float(args.quantization) / 12**0.5
    return None


def noise_sd_arg(args: argparse.Namespace) -> float | None:
    """``--noise-sd`` as a number (None when not given); 'auto' is the sensor's level."""
    given = getattr(args, "noise_sd", None)
    if given is None:
        return None
    if given == "auto":
        level = sensor_noise_sd(args)
        if level is None:
            raise InvalidParameterError(
                "--noise-sd auto takes the sensor's level: give --noise SD or --quantization Q"
            )
        return level
    try:
        return float(given)
    except ValueError:
        raise InvalidParameterError(
            f"--noise-sd must be a number (output units) or 'auto', got {given!r}"
        ) from None


def add_output_options(parser: argparse.ArgumentParser, *, plot: bool = True) -> None:
    """``--plot FILE``, ``--json FILE`` and ``--overwrite``."""
    if plot:
        parser.add_argument("--plot", metavar="FILE", help="write the figure (PNG, PDF, ...)")
    parser.add_argument("--json", metavar="FILE", help="write the numbers as strict JSON")
    parser.add_argument(
        "--overwrite", action="store_true", help="replace output files that exist already"
    )


def check_outputs(args: argparse.Namespace) -> None:
    """Refuse unwritable ``--plot``/``--json`` destinations before any computation."""
    for name in ("plot", "json"):
        path = getattr(args, name, None)
        if path:
            try:
                check_destination(path, overwrite=args.overwrite)
            except InvalidParameterError as exc:
                text = str(exc).replace("pass overwrite=True", "pass --overwrite")
                raise InvalidParameterError(f"--{name}: {text}") from None


def write_json(path: str, data: Any, *, overwrite: bool) -> None:
    """Write ``data`` as strict JSON (NaN and inf as null), atomically."""
    write_text_atomic(path, strict_json(data, indent=1) + "\n", overwrite=overwrite)
    print(f"wrote {path}")


def save_figure(fig: Any, path: str, *, overwrite: bool, dpi: int = 110) -> None:
    """Save a matplotlib figure atomically (the format from the file's suffix)."""
    with atomic_path(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=dpi, format=Path(path).suffix.lstrip(".") or "png")
    print(f"wrote {path}")


def load_plant(spec: str) -> Plant:
    """A plant from ``path/to/file.py:NAME``: a Plant, or a function returning one.

    Parameters
    ----------
    spec : str
        The file and the name of the object in it, separated by the last colon.

    Returns
    -------
    Plant
    """
    path, sep, name = spec.rpartition(":")
    if not sep or not path.endswith(".py") or not name.isidentifier():
        raise InvalidParameterError(
            f"plant {spec!r}: give a dissertation plant's name or path/to/file.py:NAME"
        )
    file = Path(path)
    if not file.is_file():
        raise InvalidParameterError(f"plant {spec!r}: no file {path!r}")
    module_name = f"nimc_user_plant_{abs(hash(file.resolve()))}"
    loader = importlib.util.spec_from_file_location(module_name, file)
    if loader is None or loader.loader is None:
        raise InvalidParameterError(f"plant {spec!r}: {path!r} cannot be imported")
    module = importlib.util.module_from_spec(loader)
    sys.modules[module_name] = module
    loader.loader.exec_module(module)
    # a sweep's workers cannot import this module: its helpers travel by value
    cloudpickle.register_pickle_by_value(module)
    obj = getattr(module, name, None)
    if obj is None:
        raise InvalidParameterError(f"plant {spec!r}: {path!r} defines no {name!r}")
    try:
        plant = obj() if callable(obj) and not isinstance(obj, Plant) else obj
    except TypeError as exc:  # a helper that needs arguments, not a plant factory
        raise InvalidParameterError(
            f"plant {spec!r}: {name}() could not be called without arguments ({exc}); "
            "name a Plant or a function of no arguments returning one"
        ) from None
    if not isinstance(plant, Plant):
        raise InvalidParameterError(
            f"plant {spec!r}: {name} is a {type(plant).__name__}, not a Plant (or a function "
            "returning one)"
        )
    return plant


def scaled_run(args: argparse.Namespace, F: Any, q: int) -> tuple[float, float, Any]:
    """(dt, t_final, reference) of a run from ``--dt``, ``--t-final`` and ``--reference``.

    Each as given, else in the filter's time scale
    (:func:`~nimc_toolbox.filters.run_scales`); a named square wave or sine gets its
    period.
    """
    reference = parse_reference(args.reference)
    run = run_defaults(F, q, args.dt, getattr(args, "t_final", None), reference)
    return run.dt, run.t_final, run.reference


SCALED_HELP = (
    "default: the filter's time scale (dt = ts/150, horizon two periods of the square "
    "wave, 20/3 ts each, 1-2-5 rounded)"
)


def parse_pairs(text: str, option: str) -> list[tuple[float, float]]:
    """``"0:5"`` or ``"0:5,-1:1"`` (one LOW:HIGH per channel) -> ``[(0.0, 5.0), ...]``."""
    return pairs_from_text(text, option)


def parse_u_limit(text: str | None) -> Any:
    """``--u-limit``: ``"U"`` (|u| <= U), ``"LOW:HIGH"`` or ``"LOW:HIGH,LOW:HIGH"`` per input.

    The parser of a string ``u_limit`` in Python too
    (:func:`~nimc_toolbox.controllers.u_limit_from_text`).
    """
    if text is None:
        return None
    return u_limit_from_text(text, "--u-limit")


def add_identification_options(
    parser: argparse.ArgumentParser, samples_flag: str = "--samples"
) -> None:
    """``--region`` and ``--samples`` (or ``samples_flag``) of the identification."""
    g = parser.add_argument_group("identification of the fuzzy inverse")
    g.add_argument(
        "--region",
        metavar="LOW:HIGH[,LOW:HIGH]",
        help="output region of the identification data, one per output (default the "
        "operating range widened twice, as far as the input limits allow)",
    )
    g.add_argument(
        samples_flag,
        type=int,
        dest="ident_samples",
        metavar="N",
        help="identification samples (default from coverage, in settling times)",
    )


def recipe_from_args(args: argparse.Namespace, **settings: Any) -> Any:
    """An ``IdentificationRecipe`` with ``settings`` and the command's --region/--samples."""
    region = getattr(args, "region", None)
    if region is not None:
        settings["region"] = tuple(parse_pairs(region, "--region"))
    samples = getattr(args, "ident_samples", None)
    if samples is not None:
        if samples < 10:
            raise InvalidParameterError(f"--samples must be >= 10, got {samples}")
        settings["n_samples"] = samples
    return IdentificationRecipe(**settings)


INVERSE_HELP = "a saved fuzzy inverse (nimc identify --out) instead of identifying on the model"


def add_inverse_option(parser: Any) -> None:
    """``--inverse FILE.npz``: a fuzzy inverse learned elsewhere (``nimc identify``)."""
    parser.add_argument("--inverse", metavar="FILE.npz", help=INVERSE_HELP)


def load_inverse(path: str, plant: Plant) -> Any:
    """The ``FuzzyInverse`` saved at ``path``, checked against the plant's order and outputs.

    Raises
    ------
    FileFormatError
        When the file is not a saved FuzzyInverse.
    InvalidParameterError
        When its order or number of outputs is not the plant's.
    """
    inverse = FuzzyInverse.load(path)
    if inverse.order != plant.order:
        raise InvalidParameterError(
            f"--inverse {path} has order {inverse.order}, the plant {plant.order}: "
            f"identify it again with --order {plant.order}"
        )
    if inverse.n_outputs != plant.n_outputs:
        raise InvalidParameterError(
            f"--inverse {path} has {inverse.n_outputs} outputs, the plant {plant.n_outputs}"
        )
    return inverse
