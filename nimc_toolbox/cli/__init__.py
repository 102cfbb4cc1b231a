"""The ``nimc`` command line: one module per command.

Errors a user can fix (a bad argument, a file that is not what it should be) end in
one line on stderr and exit code 2; a run that fails for another reason exits with 1;
Ctrl-C stops with a message and exit code 130, leaving earlier results as they were.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import Any

from .._solver_log import SolverLog, solver_messages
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
from ._interrupt import interrupt_watch

__all__ = ["COMMANDS", "EXIT_INTERRUPTED", "EXIT_RUNTIME", "EXIT_USAGE", "build_parser", "main"]

_COMMANDS: dict[str, tuple[str, str]] = {
    "filter": ("_filter", "design a reference filter from a settling-time/damping spec"),
    "simulate": ("_simulate", "run one controller on a dissertation plant or a plant file"),
    "compare": ("_compare", "every controller on your plant, nominal and drifted"),
    "reproduce": ("_reproduce", "reproduce chapter 4 and write a report"),
    "sweep": (
        "_sweep",
        "map where controllers stay stable over a grid or samples of plant parameters",
    ),
    "export": ("_export", "write a controller's step as C (a source and a header, libm only)"),
    "identify": (
        "_identify",
        "learn a fuzzy inverse from logged data (no model; order from the data)",
    ),
}
"""Sub-command -> (its module in this package, its one-line help).

A command's module (``add_parser(subparsers)`` and ``run(args)``) is imported only when
that command runs, so ``nimc --help`` and ``nimc -V`` load none of the toolbox; the help
line here is the one the module's ``add_parser`` gives (``tests/test_cli_dispatch.py``).
Adding a command is one line here.
"""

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


def _command_module(name: str) -> ModuleType:
    return importlib.import_module(f"{__name__}.{_COMMANDS[name][0]}")


def __getattr__(name: str) -> Any:
    if name == "COMMANDS":  # the command modules, imported on first use
        return tuple(_command_module(c) for c in _COMMANDS)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``nimc`` argument parser with one sub-command per job.

    Parameters
    ----------
    only : str, optional
        Build this sub-command's full parser and only the name and help line of the
        others (their modules are not imported). ``None`` (the default) builds all.
    """
    parser = argparse.ArgumentParser(
        prog="nimc", description="Adaptive fuzzy nonlinear internal model control toolbox."
    )
    parser.add_argument("-V", "--version", action="version", version=f"nimc_toolbox {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, help_line) in _COMMANDS.items():
        if only is None or name == only:
            _command_module(name).add_parser(sub)
        else:
            sub.add_parser(name, help=help_line)
    return parser


def _chosen(argv: Sequence[str]) -> str | None:
    """The sub-command named in argv (the first word that is not a top-level option)."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in _COMMANDS else None
    return None


_NEGATIVE_PAIRS = re.compile(r"-[0-9.]+(e[+-]?[0-9]+)?:[-+0-9.e]+(,[-+0-9.e]+:[-+0-9.e]+)*", re.I)
"""A LOW:HIGH list whose first low end is negative (``-1:1``, ``-0.02:0.02,0:5``)."""


def _joined_negative_pairs(argv: Sequence[str]) -> list[str]:
    """``--u-limit -1:1`` -> ``--u-limit=-1:1``: argparse reads ``-1:1`` as an option.

    Parameters
    ----------
    argv : sequence of str

    Returns
    -------
    list of str
        A new list; an option followed by a LOW:HIGH list that starts with a minus sign
        is joined to it with ``=``.
    """
    out: list[str] = []
    for word in argv:
        prev = out[-1] if out else ""
        if (
            _NEGATIVE_PAIRS.fullmatch(word)
            and prev.startswith("--")
            and "=" not in prev
            and len(prev) > 2
        ):
            out[-1] = f"{prev}={word}"
        else:
            out.append(word)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``nimc`` command; returns the process exit code.

    ``nimc`` alone prints the help on stderr and returns 2 (:data:`EXIT_USAGE`). A
    LOW:HIGH value with a negative low end may follow its option with a space
    (``_joined_negative_pairs``).
    """
    argv = _joined_negative_pairs(sys.argv[1:] if argv is None else argv)
    command = _chosen(argv)
    parser = build_parser(only=command or "")
    if not argv:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    name = f"nimc {args.command}"
    with interrupt_watch() as watch:
        try:
            with solver_messages() as log:
                code = int(args.func(args) or 0)
            if log.count:
                print(f"{name}: {_kept(log)}", file=sys.stderr)
            return code
        except KeyboardInterrupt:
            return _interrupted(name)
        except Exception as exc:
            if watch.seen:  # Ctrl-C inside a library call that reported it otherwise
                return _interrupted(name)
            if isinstance(exc, USAGE_ERRORS):
                print(f"{name}: error: {_one_line(exc)}", file=sys.stderr)
                return EXIT_USAGE
            if isinstance(exc, NimcError | OSError | RecursionError | MemoryError | UnicodeError):
                # the loaders wrap these into typed errors naming the file; a bare one
                # still gets one line, never a traceback
                print(f"{name}: failed: {type(exc).__name__}: {_one_line(exc)}", file=sys.stderr)
                return EXIT_RUNTIME
            raise


def _interrupted(name: str) -> int:
    print(f"{name}: interrupted; earlier results are left as they were", file=sys.stderr)
    return EXIT_INTERRUPTED


def _kept(log: SolverLog) -> str:
    return (
        f"{log.count} solver message(s) kept off the terminal (runs keep theirs in "
        f"meta['solver_messages']); the first: {log.lines[0][:200]}"
    )


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 600 else text[:597] + "..."
