"""What the adaptive strategy did in a run, and why it did nothing when it did nothing.

An adaptive NIMC whose adaptation never acted runs the fixed NIMC's loop sample by
sample, so its row in a comparison repeats the fixed one's to every digit; without a
record nothing says which. :func:`adaptation_record` counts, from a run's signals and
the law's state after it, the monitor's events (eq 3.33's stability events, the
large-error criterion's starts), the samples it asked to adapt, the RLS steps the law
let through (and the inverse took), the supervisor's skips and interventions, and, when
no step was taken, the reason as a sentence formatted from those numbers
(:func:`adaptation_reason`): the inverse cannot be adapted by the law, no criterion
fired (the largest error against the threshold and the dead zone), or every adapting
sample was skipped (by what).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ._adaptation import EventKind
from ._protocols import AdaptiveInverse

__all__ = ["adaptation_reason", "adaptation_record"]


def _count(signals: Mapping[str, Any], name: str) -> int | None:
    value = signals.get(name)
    if value is None:
        return None
    return int(np.count_nonzero(np.asarray(value, dtype=float)))


def adaptation_record(law: Any, inverse: Any, signals: Mapping[str, Any]) -> dict[str, Any]:
    """The adaptation of one run, counted (module docstring).

    Parameters
    ----------
    law : AdaptiveStrategy or SupervisedStrategy
        The run's adaptation law, in its state after the run.
    inverse : object
        The run's inverse (what RLS adapts).
    signals : mapping
        The run's recorded signals (``d`` of shape (N, q), ``event_mask``,
        ``adapting``, ``rls_update``).

    Returns
    -------
    dict
        ``law`` (class name), ``inverse`` (class name), ``can_learn``,
        ``stability_events``, ``large_error_events``, ``adapting_samples``,
        ``rls_updates`` (None when the run recorded no ``rls_update`` signal),
        ``inverse_updates`` (steps the inverse reports taking, None when it does not
        count), ``skipped`` (the supervisor's skips by reason), ``interventions`` (by
        kind), ``max_error`` (max_i |d_i| / s_i over the run), ``error_threshold``,
        ``dead_zone`` (span units) and ``reason`` (None when RLS stepped).
    """
    strategy = getattr(law, "strategy", law)
    settings = getattr(strategy, "settings", None)
    mask = signals.get("event_mask")
    bits = np.asarray([] if mask is None else mask, dtype=int).reshape(-1)
    d = np.asarray(signals.get("d", np.zeros((0, 1))), dtype=float)
    scale = np.asarray(getattr(strategy, "scale", 1.0), dtype=float)
    err = np.abs(d.reshape(d.shape[0], -1)) / scale if d.size else np.zeros((0, 1))
    err = err[np.all(np.isfinite(err), axis=1)] if err.size else err
    can = getattr(law, "_can_learn", getattr(strategy, "can_learn", None))
    interventions: dict[str, int] = {}
    for item in getattr(law, "interventions", []):
        interventions[item.kind] = interventions.get(item.kind, 0) + 1
    record: dict[str, Any] = {
        "law": type(law).__name__,
        "inverse": type(inverse).__name__,
        "can_learn": None if can is None else bool(can),
        "has_update": isinstance(inverse, AdaptiveInverse),
        "stability_events": int(np.count_nonzero(bits & EventKind.STABILITY.bit)),
        "large_error_events": int(np.count_nonzero(bits & EventKind.LARGE_ERROR.bit)),
        "adapting_samples": _count(signals, "adapting"),
        "rls_updates": _count(signals, "rls_update"),
        "inverse_updates": getattr(inverse, "updates", None),
        "skipped": dict(getattr(law, "n_skipped", {})),
        "interventions": interventions,
        "max_error": float(err.max()) if err.size else None,
        "error_threshold": getattr(settings, "error_threshold", None),
        "dead_zone": getattr(settings, "dead_zone", None),
    }
    record["reason"] = adaptation_reason(record)
    return record


def adaptation_reason(record: Mapping[str, Any]) -> str | None:
    """Why a run's adaptation took no RLS step, from :func:`adaptation_record`'s numbers.

    Parameters
    ----------
    record : mapping
        :func:`adaptation_record`'s dict (its ``reason`` is not read).

    Returns
    -------
    str or None
        None when RLS stepped (or nothing was recorded to tell).
    """
    updates = record.get("rls_updates")
    taken = record.get("inverse_updates")
    if updates is None or (updates and (taken is None or taken)):
        return None
    law, inv = record["law"], record["inverse"]
    if record.get("can_learn") is False:
        if not record.get("has_update"):
            return (
                f"{inv} has no update(): {law} cannot adapt it, the inverse stays the one it "
                "was given"
            )
        return (
            f"{law} cannot guard {inv} (its checks need per-model parameters and "
            "predictions from output derivatives): no RLS step, the inverse stays the one it "
            "was given"
        )
    if updates:  # handed over but the inverse took none
        return (
            f"{updates} RLS steps were handed to {inv}, which took none (the applied "
            "inputs were not ones it computed: a limit changed them)"
        )
    adapting = record.get("adapting_samples") or 0
    x, thr, dz = record.get("max_error"), record.get("error_threshold"), record.get("dead_zone")
    if not adapting:
        what = "no criterion fired"
        if x is not None and dz is not None and x <= dz:
            large, stab = record.get("large_error_events", 0), record.get("stability_events", 0)
            if large or stab:  # they fired, and the dead zone kept every sample from learning
                what = f"{large} large-error and {stab} stability events fired"
                return (
                    f"{what}, but the largest |d| / span, {x:.3g}, stayed within the dead "
                    f"zone {dz:.3g}: no sample was learned from"
                )
            return f"{what}: the largest |d| / span, {x:.3g}, stayed within the dead zone {dz:.3g}"
        if x is not None and thr is not None:
            rel = "stayed below" if x <= thr else "exceeded"
            what += f": the largest |d| / span, {x:.3g}, {rel} the large-error threshold"
            what += f" {thr:.3g}"
        if dz is not None:
            what += f" and the dead zone {dz:.3g}"
        return what + f"; {record['stability_events']} stability events"
    skipped = {k: v for k, v in (record.get("skipped") or {}).items() if v}
    if skipped:
        parts = ", ".join(f"{v} {k}" for k, v in skipped.items())
        return f"all {adapting} adapting samples were skipped by the supervisor ({parts})"
    return f"none of the {adapting} adapting samples had a usable learning pair (a limit acted)"
