"""The report's sentences about the NMPC beside the NIMC and the FLCs, formatted from the runs.

Every sentence reads the results mapping (``results.json``) through
:class:`~nimc_toolbox.experiments.reproduction._report_tables.Index`, is written only when the
runs it
speaks of were made, and takes its wording (which controller, lower or higher, how
many rows) from comparing the numbers it quotes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ._outcome import is_bounded, lost_when, run_outcome
from ._report_tables import LABELS, Index

__all__ = ["nmpc_findings"]

MISMATCH = ("4.2", "4.3")


def _names(items: Sequence[str]) -> str:
    items = list(items)
    if not items:
        return "none"
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _worst(s: Mapping[str, Any]) -> float:
    return max(s["mse"])


def _lost(s: Mapping[str, Any]) -> bool:
    return run_outcome(s) == "unstable"


_bounded = is_bounded


def _x(v: float) -> str:
    return f"{v:.2g}" if v < 100 else f"{v:.0f}"


def _ratios(values: Sequence[float]) -> str:
    lo, hi = _x(min(values)), _x(max(values))
    return lo if lo == hi else f"{lo}–{hi}"


def _ms(values: Sequence[float]) -> str:
    lo, hi = 1e3 * min(values), 1e3 * max(values)
    return f"{lo:.2f} ms" if f"{lo:.2f}" == f"{hi:.2f}" else f"{lo:.2f}–{hi:.2f} ms"


def _rows(ix: Index, setting: str, tables: Sequence[str]) -> list[tuple[str, str]]:
    return [(t, p) for t in tables for p in ix.plants if ix.run(setting, t, p, "nmpc") is not None]


def _against(ix: Index, setting: str, tables: Sequence[str], other: str, what: str) -> str | None:
    """NMPC's worst-channel MSE against ``other``'s on the rows where both stay in the band."""
    pairs = [
        (t, p, ix.run(setting, t, p, "nmpc"), ix.run(setting, t, p, other))
        for t, p in _rows(ix, setting, tables)
    ]
    pairs = [(t, p, a, b) for t, p, a, b in pairs if _bounded(a) and _bounded(b)]
    if not pairs:
        return None
    ratio = {f"{t} {p}": _worst(a) / _worst(b) for t, p, a, b in pairs if _worst(b) > 0}
    lower = {r: v for r, v in ratio.items() if v < 1}
    higher = {r: v for r, v in ratio.items() if v >= 1}
    text = (
        f"{setting}, {what}: where both stay in their band ({len(pairs)} rows) NMPC's "
        f"worst-channel MSE is lower than the {LABELS[other]}'s in {len(lower)}"
    )
    if lower:
        text += f" ({_names(lower)}: {_ratios(list(lower.values()))} times its MSE)"
    text += f" and higher in {len(higher)}"
    if higher:
        text += f" ({_names(higher)}: {_ratios(list(higher.values()))} times)"
    return text + "."


def _winners(ix: Index, setting: str, tables: Sequence[str]) -> str | None:
    """Which controller has the lowest worst-channel MSE on each row with an NMPC run."""
    ctrls = ix.controllers_in(setting)
    by: dict[str, list[str]] = {}
    for t, p in _rows(ix, setting, tables):
        runs = {c: ix.run(setting, t, p, c) for c in ctrls}
        runs = {c: s for c, s in runs.items() if _bounded(s)}
        if not runs:
            by.setdefault("none", []).append(f"{t} {p}")
            continue
        best = min(runs, key=lambda c: _worst(runs[c]))
        by.setdefault(best, []).append(f"{t} {p} ({_worst(runs[best]):.3g})")
    if not by:
        return None
    parts = [f"{LABELS[c]} in {_names(rows)}" for c, rows in by.items() if c != "none"]
    if "none" in by:
        parts.append(f"no controller stays in its band in {_names(by['none'])}")
    where = f"Table {tables[0]}" if len(tables) == 1 else f"Tables {' and '.join(tables)}"
    return (
        f"{setting}, {where}: the lowest worst-channel MSE of the "
        f"{len(ctrls)} controllers is reached by " + "; ".join(parts) + "."
    )


def _robustness(ix: Index, setting: str) -> str | None:
    rows = _rows(ix, setting, MISMATCH)
    if not rows:
        return None
    parts = []
    for c in ix.controllers_in(setting):
        runs = {(t, p): ix.run(setting, t, p, c) for t, p in rows}
        runs = {r: s for r, s in runs.items() if s is not None}
        if not runs:
            continue
        lost = [f"{t} {p} {lost_when(s)}" for (t, p), s in runs.items() if _lost(s)]
        text = f"{LABELS[c]} {len(runs) - len(lost)} of {len(runs)}"
        if lost and c == "nmpc":
            text += f" (leaves it in {_names(lost)})"
        parts.append(text)
    return (
        f"{setting}, Tables 4.2 and 4.3 (the plant differs from the model): rows in which "
        "each controller stays in its band: " + "; ".join(parts) + "."
    )


def _effort(ix: Index, setting: str) -> str | None:
    pairs = [
        (t, p, ix.run(setting, t, p, "nmpc"), ix.run(setting, t, p, "exact"))
        for t, p in _rows(ix, setting, ("4.1", *MISMATCH))
    ]
    pairs = [(t, p, a, b) for t, p, a, b in pairs if _bounded(a) and _bounded(b)]
    if not pairs:
        return None

    def tv(s: Mapping[str, Any]) -> float:
        return sum(m["u_tv"] for m in s["metrics"].values())

    def chatter(s: Mapping[str, Any]) -> float:
        return max(m["chatter"] for m in s["metrics"].values())

    ratio = [tv(a) / tv(b) for *_, a, b in pairs if tv(b) > 0]
    less = sum(r < 1 for r in ratio)
    calmer = sum(chatter(a) < chatter(b) for *_, a, b in pairs)
    return (
        f"{setting}, input activity where both stay in their band ({len(pairs)} rows): NMPC's "
        f"input total variation is {_ratios(ratio)} times the exact-inverse NIMC's (lower in "
        f"{less}), its chatter lower in {calmer} (NMPC up to "
        f"{max(chatter(a) for *_, a, _ in pairs):.3f}, exact-inverse NIMC up to "
        f"{max(chatter(b) for *_, _, b in pairs):.3f})."
    )


def _compute(ix: Index, setting: str) -> str | None:
    runs = [ix.run(setting, t, p, "nmpc") for t, p in _rows(ix, setting, ("4.1", *MISMATCH))]
    solved = [s for s in runs if s is not None and s.get("solver")]
    if not solved:
        return None
    rec = [s["solver"] for s in solved]
    med = [r["solve_time_median"] for r in rec if r["solve_time_median"] is not None]
    top = [r["solve_time_max"] for r in rec if r["solve_time_max"] is not None]
    fails = sum(r["failures"] for r in rec)
    viol = [r["violation_max"] for r in rec if r["violation_max"] is not None]
    samples = sum(r["samples"] for r in rec)
    failed_runs = [
        f"{s['table']} {s['plant']} ({s['solver']['failures']})"
        for s in solved
        if s["solver"]["failures"]
    ]
    text = f"{setting}, NMPC compute ({len(solved)} runs, {samples} samples, solver "
    text += f"{rec[0].get('solver', '?')}): solve time per sample median {_ms(med)}"
    if top:
        text += f", largest {1e3 * max(top):.1f} ms"
    text += f"; {fails} failed solves"
    text += f" ({_names(failed_runs)}), each recorded, none raised" if failed_runs else ""
    if viol:
        text += f"; the largest limit violation of a command is {max(viol):.2g}"
    nimc = [ix.run(setting, s["table"], s["plant"], "exact") for s in solved]
    wall_n = [s["seconds_per_sample"] for s in solved]
    wall_e = [s["seconds_per_sample"] for s in nimc if s is not None]
    text += f"; wall time per sample of the whole run {_ms(wall_n)}"
    if wall_e:
        text += f" against {_ms(wall_e)} for the exact-inverse NIMC (same plant integration)"
    return text + "."


def nmpc_findings(ix: Index, setting: str) -> list[str]:
    """Where the NMPC wins and loses in ``setting``: tracking, robustness, effort, compute.

    Parameters
    ----------
    ix : Index
        The results to read.
    setting : str

    Returns
    -------
    list of str
        One sentence per item (no list marker); empty without NMPC runs.
    """
    if not _rows(ix, setting, ("4.1", *MISMATCH)):
        return []
    out = [
        _against(ix, setting, ("4.1",), "exact", "Table 4.1 (the model is the plant)"),
        _winners(ix, setting, ("4.1",)),
        _winners(ix, setting, MISMATCH),
        _against(ix, setting, MISMATCH, "adaptive", "Tables 4.2 and 4.3"),
        _against(ix, setting, MISMATCH, "exact", "Tables 4.2 and 4.3"),
        _robustness(ix, setting),
        _effort(ix, setting),
        _compute(ix, setting),
    ]
    return [f for f in out if f]
