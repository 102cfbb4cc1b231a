"""The ``nimc`` command line: one module per command.

Errors a user can fix (a bad argument, a file that is not what it should be) end in
one line on stderr and exit code 2; a run that fails for another reason exits with 1;
Ctrl-C stops with a message and exit code 130, leaving earlier results as they were.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .._version import __version__
from ..exceptions import (
    DataQualityError,
    FileFormatError,
    InvalidParameterError,
    NimcError,
    NoEquilibriumError,
    NonFiniteError,
    NotInvertibleError,
    ShapeError,
)
from . import _compare as compare_cmd
from . import _export as export_cmd
from . import _filter as filter_cmd
from . import _identify as identify_cmd
from . import _reproduce as reproduce_cmd
from . import _simulate as simulate_cmd
from . import _sweep as sweep_cmd

__all__ = ["COMMANDS", "EXIT_INTERRUPTED", "EXIT_RUNTIME", "EXIT_USAGE", "build_parser", "main"]

COMMANDS = (
    filter_cmd,
    simulate_cmd,
    compare_cmd,
    reproduce_cmd,
    sweep_cmd,
    export_cmd,
    identify_cmd,
)
"""The command modules; each has ``add_parser(subparsers)``."""

EXIT_USAGE = 2
"""Exit code of an error the user can fix (a bad argument, a file that is not what it should be)."""
EXIT_RUNTIME = 1
"""Exit code of a run that failed for another reason."""
EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C (earlier results are left as they were)."""

USAGE_ERRORS = (
    DataQualityError,
    InvalidParameterError,
    ShapeError,
    NonFiniteError,
    FileFormatError,
    NoEquilibriumError,
    NotInvertibleError,
    FileNotFoundError,
)


def build_parser() -> argparse.ArgumentParser:
    """The ``nimc`` argument parser with one sub-command per job."""
    parser = argparse.ArgumentParser(
        prog="nimc", description="Adaptive fuzzy nonlinear internal model control toolbox."
    )
    parser.add_argument("--version", action="version", version=f"nimc_toolbox {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``nimc`` command; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    name = f"nimc {args.command}"
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"{name}: interrupted; earlier results are left as they were", file=sys.stderr)
        return EXIT_INTERRUPTED
    except USAGE_ERRORS as exc:
        print(f"{name}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except (NimcError, OSError, RecursionError, MemoryError, UnicodeError) as exc:
        # the loaders wrap these into typed errors naming the file; a bare one still
        # gets one line, never a traceback
        print(f"{name}: failed: {type(exc).__name__}: {_one_line(exc)}", file=sys.stderr)
        return EXIT_RUNTIME


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 600 else text[:597] + "..."
