"""Names and ranges of a plant as text: CasADi identifiers and the repr's range table."""

from __future__ import annotations

import re

from .._validation import check_time_unit

__all__ = ["casadi_identifier", "check_time_unit", "format_ranges"]


def casadi_identifier(text: str) -> str:
    """``text`` as a name CasADi accepts for a Function.

    CasADi wants a letter, then letters, digits and single underscores, and not
    ``null``, ``jac`` or ``hess``; everything else becomes one ``_``.
    """
    out = re.sub(r"_+", "_", re.sub(r"[^0-9A-Za-z_]", "_", text)).strip("_")
    out = out if out[:1].isalpha() else f"plant_{out}".rstrip("_")
    return f"{out}_plant" if out in ("null", "jac", "hess") else out


def format_ranges(labels: tuple[str, ...], ranges: tuple[tuple[float, float], ...]) -> str:
    """``{'name': (low, high), ...}`` for the repr."""
    pairs = (f"{k!r}: ({lo:g}, {hi:g})" for k, (lo, hi) in zip(labels, ranges, strict=True))
    return "{" + ", ".join(pairs) + "}"
