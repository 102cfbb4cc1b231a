"""One place where the report decides whether a run counts as bounded.

Every finding and every claim of chapter 4 (Table 4.3: "not stable" without
adaptation, bounded with it) reads a run's outcome through :func:`run_outcome`, so the
notion lives in one function: a run is unstable when the band rule of
:mod:`~nimc_toolbox.experiments.reproduction._divergence` stopped it
(``summary["diverged"]``: an output left its band, or the integrator failed) or when its
verdict (:attr:`~nimc_toolbox.simulation.SimResult.verdict`, in ``summary["verdict"]``)
is ``growing`` (the error's envelope grows: an oscillation that is not bounded, though
it has not yet left the band) or ``diverged``. A run whose results carry no verdict
(written before verdicts existed) is judged by the band rule alone.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

__all__ = ["UNSTABLE_VERDICTS", "Outcome", "is_bounded", "lost_when", "run_outcome"]

Outcome = Literal["bounded", "unstable"]

UNSTABLE_VERDICTS = ("growing", "diverged")
"""Verdict kinds that make a run unstable even inside the band."""


def run_outcome(summary: Mapping[str, Any]) -> Outcome:
    """``"unstable"`` or ``"bounded"`` for one run's summary (an entry of ``results.json``).

    Parameters
    ----------
    summary : mapping
        A run's summary: its ``"diverged"`` flag and, when present, its ``"verdict"``.

    Returns
    -------
    {"bounded", "unstable"}
    """
    if summary["diverged"]:
        return "unstable"
    verdict = summary.get("verdict")
    if isinstance(verdict, Mapping) and verdict.get("kind") in UNSTABLE_VERDICTS:
        return "unstable"
    return "bounded"


def is_bounded(summary: Mapping[str, Any] | None) -> bool:
    """True for a run that was made and counts as bounded (:func:`run_outcome`)."""
    return summary is not None and run_outcome(summary) == "bounded"


def lost_when(summary: Mapping[str, Any]) -> str:
    """How an unstable run was lost, as words for a sentence.

    ``"at 2.34 s"`` when it left its band (``t_diverged``), else its verdict (``"with a
    growing error"``): a run judged unstable by its verdict alone left at no time.

    Parameters
    ----------
    summary : mapping
        An unstable run's summary (:func:`run_outcome`).

    Returns
    -------
    str
    """
    t = summary.get("t_diverged")
    if t is not None:
        return f"at {t:.2f} s"
    verdict = summary.get("verdict")
    kind = verdict.get("kind") if isinstance(verdict, Mapping) else None
    return f"with a {kind} error" if kind == "growing" else f"({kind or 'unstable'})"
