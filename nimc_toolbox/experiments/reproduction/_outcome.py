"""One place where the report decides whether a run counts as bounded.

Every finding and every claim of chapter 4 (Table 4.3: "not stable" without
adaptation, bounded with it) reads a run's outcome through :func:`run_outcome`, so the
notion can change in one function: today it is the band rule of
:mod:`~nimc_toolbox.experiments.reproduction._divergence` (``summary["diverged"]``: an output left
its band, or the integrator failed). A per-run verdict (tracking, stuck, saturated,
left its region, diverged; a growing oscillation is not bounded) replaces it here
when the results carry one.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

__all__ = ["Outcome", "is_bounded", "run_outcome"]

Outcome = Literal["bounded", "unstable"]


def run_outcome(summary: Mapping[str, Any]) -> Outcome:
    """``"unstable"`` or ``"bounded"`` for one run's summary (an entry of ``results.json``).

    Parameters
    ----------
    summary : mapping
        A run's summary; today its ``"diverged"`` flag is read.

    Returns
    -------
    {"bounded", "unstable"}
    """
    return "unstable" if summary["diverged"] else "bounded"


def is_bounded(summary: Mapping[str, Any] | None) -> bool:
    """True for a run that was made and counts as bounded (:func:`run_outcome`)."""
    return summary is not None and run_outcome(summary) == "bounded"
