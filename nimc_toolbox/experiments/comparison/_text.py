"""The text :func:`~nimc_toolbox.experiments.compare` writes for its settings and cells."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..._validation import check_time_unit
from ...design import TuningResult
from ...exceptions import NimcError
from ...filters import settling_time
from ...references import Reference, StandardReference

__all__ = [
    "LABELS",
    "cells_text",
    "filter_text",
    "ms_text",
    "reference_text",
    "sensor_text",
    "tuning_record",
]


LABELS = {
    "exact": "exact-inverse NIMC",
    "fuzzy": "fuzzy NIMC",
    "adaptive": "adaptive fuzzy NIMC",
    "literal": "adaptive fuzzy NIMC (literal §3.8)",
    "pidflc": "PID-FLC (tuned)",
    "pid": "PID (tuned)",
    "nmpc": "NMPC",
}
"""Controller kind -> its name in the tables and sentences."""


def ms_text(seconds: float | None) -> str:
    """Seconds as milliseconds with two decimals ("-" when unknown)."""
    return "-" if seconds is None else f"{1e3 * seconds:.2f}"


def cells_text(values: Sequence[float], fmt: str = ".3g") -> str:
    """Values joined by " / " ("-" for NaN)."""
    return " / ".join("-" if math.isnan(v) else format(v, fmt) for v in values)


def tuning_record(tuned: TuningResult) -> dict[str, Any]:
    """What the report keeps of a tuning."""
    return {
        "gains": tuned.gains,
        "mse": tuned.mse,
        "evaluations": tuned.evaluations,
        "seconds": round(tuned.seconds, 2),
    }


def filter_text(filter: Any, time_unit: str = "s") -> str:
    """A filter as num/den coefficients and its settling time in the plant's ``time_unit``.

    E.g. ``"[1.304008]/[1.0, 1.304008] (settles in 3 h)"`` for a plant in hours
    (:func:`~nimc_toolbox.filters.settling_time`, the figure
    :func:`~nimc_toolbox.filters.filter_report` reports, without the report's 40,001-point
    step response); its repr if it has no coefficients.
    """
    try:
        num = np.ravel(filter.num[0][0])
        den = np.ravel(filter.den[0][0])
    except (AttributeError, IndexError, TypeError):
        return repr(filter)
    text = f"{np.round(num, 6).tolist()}/{np.round(den, 6).tolist()}"
    try:
        settles, unit = settling_time(filter), check_time_unit(time_unit)
    except NimcError:  # a filter the report refuses (e.g. not SISO) keeps its coefficients
        return text
    return f"{text} (settles in {settles:.3g} {unit})"


def reference_text(reference: Any, time_unit: str = "s") -> str:
    """A reference in words (its period in the plant's ``time_unit``)."""
    if isinstance(reference, str):
        return reference
    if isinstance(reference, StandardReference):
        return f"{reference.name} (period {reference.period:g} {time_unit})"
    if isinstance(reference, Reference):
        if reference.kind == "steps":
            return f"steps at {reference.times.tolist()} to {reference.levels.tolist()}"
        extra = f", period {reference.period:g} {time_unit}"
        return f"{reference.kind}({reference.a.tolist()}, {reference.b.tolist()}{extra})"
    return type(reference).__name__


def sensor_text(value: Any) -> Any:
    """A sensor setting as JSON-able data (a long sequence by its shape)."""
    if value is None or np.ndim(value) == 0:
        return None if value is None else float(value)
    arr = np.asarray(value, dtype=float)
    return arr.tolist() if arr.size <= 16 else f"sequence of shape {arr.shape}"
