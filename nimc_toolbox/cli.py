"""The ``nimc`` command line."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from . import __version__

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The ``nimc`` argument parser with one sub-command per job."""
    parser = argparse.ArgumentParser(
        prog="nimc", description="Adaptive fuzzy nonlinear internal model control toolbox."
    )
    parser.add_argument("--version", action="version", version=f"nimc_toolbox {__version__}")
    parser.add_subparsers(dest="command", metavar="COMMAND")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``nimc`` command; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    return int(args.func(args) or 0)
