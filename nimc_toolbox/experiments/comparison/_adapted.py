"""The status cell's "; adaptation: ..." part and the report's sentence on what §3.8 did.

An adaptive row whose law took no RLS step is the fixed NIMC's loop, so its numbers
repeat the fuzzy row's to every digit; the row says so, with the reason
(:func:`~nimc_toolbox.controllers.adaptation_record`), and counts what did happen:
"; adaptation: 0 RLS steps, 0 stability and 1 large-error events (SupervisedStrategy
cannot guard StateFuzzyInverse ...)". Every number is the run's own.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["adaptation_findings", "adaptation_text"]


def _counts(record: Mapping[str, Any]) -> str:
    steps = record.get("rls_updates")
    steps_text = "RLS steps not recorded" if steps is None else f"{steps} RLS steps"
    return (
        f"{steps_text}, {record.get('stability_events', 0)} stability and "
        f"{record.get('large_error_events', 0)} large-error events"
    )


def adaptation_text(record: Mapping[str, Any] | None) -> str:
    """The status cell's part: "; adaptation: 12 RLS steps, 0 stability and 1 ..." or "".

    Parameters
    ----------
    record : mapping or None
        The run's ``meta["adaptation"]`` (None: not an adaptive run).
    """
    if not record:
        return ""
    reason = record.get("reason")
    return f"; adaptation: {_counts(record)}" + (f" ({reason})" if reason else "")


def adaptation_findings(plant: str, rows: Sequence[Any], labels: Mapping[str, str]) -> list[str]:
    """One sentence per adaptive row of ``plant``: what the adaptation did, or why not.

    Parameters
    ----------
    plant : str
        The plant label of the rows.
    rows : sequence of ComparisonRow
    labels : mapping
        Controller key -> the table's label.
    """
    out = []
    for r in rows:
        rec = getattr(r, "adaptation", None)
        if not rec:
            continue
        text = f"{labels.get(r.controller, r.controller)} on the {plant} plant: {_counts(rec)}"
        if rec.get("adapting_samples") is not None:
            text += f" over {rec['adapting_samples']} adapting samples"
        skipped = {k: v for k, v in (rec.get("skipped") or {}).items() if v}
        if skipped:
            text += " (skipped: " + ", ".join(f"{v} {k}" for k, v in skipped.items()) + ")"
        if rec.get("interventions"):
            text += "; supervisor: " + ", ".join(
                f"{v} {k}" for k, v in rec["interventions"].items()
            )
        if rec.get("reason"):
            text += f"; {rec['reason']}"
        out.append(text + ".")
    return out
