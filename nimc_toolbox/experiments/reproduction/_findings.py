"""The report's "What the runs show": every sentence formatted from computed numbers.

Each function reads the results mapping (``results.json``) through
:class:`~nimc_toolbox.experiments.reproduction._report_tables.Index` and returns Markdown list
items.
A sentence is written only when the runs it speaks of were made, and its wording (which
mechanism, bounded or not, earlier or later) is chosen by comparing the numbers it
quotes; nothing states a result the runs did not compute.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ._ablations import ABLATION_TABLES
from ._claims import same_run, smaller_everywhere
from ._nmpc_findings import nmpc_findings
from ._outcome import lost_when, run_outcome
from ._report_tables import KIND_TEXT, Index, mse_cell

__all__ = [
    "comparison_findings",
    "criterion_findings",
    "findings",
    "mechanism_findings",
    "table_findings",
]


def _names(items: Sequence[str]) -> str:
    items = list(items)
    if not items:
        return "none"
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _span(values: Sequence[float], unit: str = " s") -> str:
    lo, hi = min(values), max(values)
    return f"{lo:.2f}{unit}" if abs(hi - lo) < 5e-3 else f"{lo:.2f}–{hi:.2f}{unit}"


def _span3(values: Sequence[float]) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:.3f}" if abs(hi - lo) < 5e-4 else f"{lo:.3f}–{hi:.3f}"


def _count(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


def _row(t: str, p: str) -> str:
    return f"{t} {p}"


def _lost(s: Mapping[str, Any]) -> bool:
    return run_outcome(s) == "unstable"


def comparison_findings(ix: Index, setting: str, table: str) -> list[str]:
    """Tables 4.1 and 4.2: whether the adaptive loop has the smaller error, as printed.

    Parameters
    ----------
    ix : Index
        The results to read.
    setting : str
    table : {"4.1", "4.2"}

    Returns
    -------
    list of str
        One sentence per item (no list marker); empty without runs of both loops.
    """
    res = ix.results
    pairs = [
        (p, ix.run(setting, table, p, "fuzzy"), ix.run(setting, table, p, "adaptive"))
        for p in ix.plants
    ]
    pairs = [(p, f, a) for p, f, a in pairs if f is not None and a is not None]
    if not pairs:
        return []
    out = []
    lost = [p for p, f, _ in pairs if _lost(f)]
    if lost:
        printed_ok = [p for p, _, _ in pairs if res["plants"][p]["printed_mse"].get(table)]
        out.append(
            f"{setting}, Table {table}: the dissertation prints a bounded non-adaptive MSE "
            f"for {_names(printed_ok)}; here the non-adaptive loop leaves its band for "
            + _names([f"{p} ({mse_cell(f)})" for p, f, _ in pairs if p in lost])
            + "."
        )
    better = [p for p, f, a in pairs if smaller_everywhere(a, f)]
    identical = [p for p, f, a in pairs if same_run(a, f)]
    worse = [
        f"{p} ({mse_cell(a)} vs {mse_cell(f)})"
        for p, f, a in pairs
        if p not in better and p not in identical
    ]
    text = (
        f"{setting}, Table {table}: the adaptive loop has the smaller error on every channel "
        f"(or is the only bounded one) for {len(better)} of {len(pairs)} plants"
        + (f" ({_names(better)})" if better else "")
    )
    if identical:
        text += (
            f"; it is bit-identical to the non-adaptive loop for {_names(identical)} "
            f"({_names([mse_cell(a) for p, _, a in pairs if p in identical])})"
        )
    if worse:
        text += "; its error is not the smaller one for " + _names(worse)
    out.append(text + ".")
    return out


def table_findings(ix: Index, setting: str) -> list[str]:
    """Where the runs agree with the dissertation's Tables 4.1-4.3, and where not.

    Parameters
    ----------
    ix : Index
        The results to read.
    setting : str

    Returns
    -------
    list of str
        One sentence per item (no list marker).
    """
    out = comparison_findings(ix, setting, "4.1") + comparison_findings(ix, setting, "4.2")
    rows43 = [
        p
        for p in ix.plants
        if ix.run(setting, "4.3", p, "fuzzy") is not None
        and ix.run(setting, "4.3", p, "adaptive") is not None
    ]
    if rows43:
        as_printed = [
            p
            for p in rows43
            if _lost(ix.run(setting, "4.3", p, "fuzzy"))
            and not _lost(ix.run(setting, "4.3", p, "adaptive"))
        ]
        other = [
            f"{p} (non-adaptive {mse_cell(ix.run(setting, '4.3', p, 'fuzzy'))}, adaptive "
            f"{mse_cell(ix.run(setting, '4.3', p, 'adaptive'))})"
            for p in rows43
            if p not in as_printed
        ]
        out.append(
            f"{setting}, Table 4.3: the dissertation has the non-adaptive loop unstable and "
            f"the adaptive one bounded; here that holds for {len(as_printed)} of "
            f"{len(rows43)} plants ({_names(as_printed)})"
            + ("." if not other else "; not for " + _names(other) + ".")
        )
    exact = {p: ix.run(setting, "4.3", p, "exact") for p in ix.plants}
    exact = {p: s for p, s in exact.items() if s is not None}
    if exact:
        lost = [p for p, s in exact.items() if _lost(s)]
        fuzzy_lost = [
            p
            for p in exact
            if ix.run(setting, "4.3", p, "fuzzy") is not None
            and _lost(ix.run(setting, "4.3", p, "fuzzy"))
        ]
        text = (
            f"{setting}, Table 4.3: the exact inverse of the Table 4.1 plant keeps "
            f"{len(exact) - len(lost)} of {len(exact)} loops in their band"
        )
        if lost:
            text += f" and leaves it for {_names([f'{p} ({mse_cell(exact[p])})' for p in lost])}"
        out.append(
            text + f"; the fuzzy inverse of the same plant leaves it for {len(fuzzy_lost)} of "
            f"{len(exact)} ({_names(fuzzy_lost)})."
        )
    out += _feature_findings(ix, setting)
    return out


def _feature_findings(ix: Index, setting: str) -> list[str]:
    lost = [
        r
        for r in ix.results["runs"]
        if r["setting"] == setting
        and r["controller"] == "fuzzy"
        and _lost(r)
        and r["features"]
        and r["features"]["max_ratio"] is not None
    ]
    if not lost:
        return []
    # a run judged lost by its verdict (growing) without leaving the band has no
    # t_diverged: it was lost at its end, after any time its features left their range
    before = [
        r
        for r in lost
        if r["features"]["first_outside_t"] is not None
        and (r["t_diverged"] is None or r["features"]["first_outside_t"] < r["t_diverged"])
    ]
    leads = [
        r["t_diverged"] - r["features"]["first_outside_t"]
        for r in before
        if r["t_diverged"] is not None
    ]
    ratios = [r["features"]["max_ratio"] for r in lost]
    where = sorted({r["features"]["feature"] for r in lost})
    text = (
        f"{setting}: in {len(before)} of the {len(lost)} non-adaptive runs that leave their "
        "band, the features the fuzzy inverse is asked at left the range of its training "
        "data first"
    )
    if leads:
        text += f", {_span(leads)} before"
    text += (
        f"; by the end they reach {_span(ratios, '')} times the half-range of the training "
        f"data (largest in {_names(where)})."
    )
    kept = [
        r
        for r in ix.results["runs"]
        if r["setting"] == setting
        and r["controller"] == "adaptive"
        and not _lost(r)
        and r["features"]
        and r["features"]["max_ratio"] is not None
    ]
    if kept:
        inside = [r for r in kept if r["features"]["max_ratio"] <= 1.0]
        text += (
            f" In {len(inside)} of the {len(kept)} bounded adaptive runs they stay inside "
            f"(largest excursion {max(r['features']['max_ratio'] for r in kept):.3g})."
        )
    return [text]


def mechanism_findings(ix: Index, setting: str) -> list[str]:
    """Which mechanism of §3.8 acted, first and when, and what each ablation gives.

    Parameters
    ----------
    ix : Index
        The results to read.
    setting : str

    Returns
    -------
    list of str
        One sentence per item (no list marker).
    """
    out = []
    rows = ix.rows(setting, ABLATION_TABLES, ("full",))
    if not rows:
        return out
    full = {(t, p): ix.variant(setting, t, p, "full") for t, p in rows}
    kept = {k: s for k, s in full.items() if not _lost(s)}
    if kept:
        firsts = [s["first_event"] for s in kept.values() if s["first_event"] is not None]
        kinds = sorted({f["kind"] for f in firsts})
        fired = [_row(*k) for k, s in kept.items() if s["events"]["stability"]]
        pcf = {k: s["pcf_max"] for k, s in kept.items() if s["pcf_max"] is not None}
        k0 = ix.results["conventions"]["default_K"]
        text = (
            f"{setting}: in the {len(kept)} bounded runs of the full strategy the first "
            f"mechanism to act is {_names([KIND_TEXT[k] for k in kinds])}"
        )
        if firsts:
            text += f" (at {_span([f['t'] for f in firsts])})"
        text += (
            f"; eq 3.33 fails in {len(fired)} of them"
            + (f" ({_names(fired)})" if fired else "")
            + f" and min a is {min(s['a_min'] for s in kept.values()):.3g}."
        )
        if pcf:
            top = max(pcf, key=pcf.get)
            text += (
                f" Their pcf peaks at {pcf[top]:.3g} ({_row(*top)}), "
                f"{1 / (k0 * pcf[top]):.3g} times below the 1/K = {1 / k0:.3g} of eq 3.33."
            )
        out.append(text)
    lost = [_row(*k) + f" ({mse_cell(s)})" for k, s in full.items() if _lost(s)]
    if lost:
        out.append(f"{setting}: the full strategy leaves the band for {_names(lost)}.")
    out += _ablation_findings(ix, setting, rows)
    return out


def _differs(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Not bit-identical (:func:`~._claims.same_run`): equal rounded MSEs are not enough."""
    return not same_run(a, b)


def _ablation_findings(ix: Index, setting: str, rows: list[tuple[str, str]]) -> list[str]:
    out = []
    get = {
        (t, p, v): ix.variant(setting, t, p, v)
        for t, p in rows
        for v in ("full", "a_only", "rls_only", "seed_literal", "none")
    }
    trio = [(t, p) for t, p in rows if get[t, p, "a_only"] and get[t, p, "none"]]
    if trio:
        lost = [(t, p) for t, p in trio if _lost(get[t, p, "none"])]
        saved = [_row(t, p) for t, p in lost if not _lost(get[t, p, "a_only"])]
        same = [_row(t, p) for t, p in trio if not _differs(get[t, p, "a_only"], get[t, p, "none"])]
        fired = [_row(t, p) for t, p in trio if get[t, p, "a_only"]["events"]["stability"]]
        text = (
            f"{setting}, a only (`learn=False`): eq 3.33 fails in {len(fired)} of "
            f"{len(trio)} rows ({_names(fired)}); of the {_count(len(lost), 'row', 'rows')} "
            f"where the non-adaptive loop leaves its band, reducing a keeps {len(saved)} in "
            f"it ({_names(saved)})"
        )
        later = [
            f"{_row(t, p)} {get[t, p, 'none']['t_diverged']:.2f} → "
            f"{get[t, p, 'a_only']['t_diverged']:.2f} s"
            for t, p in lost
            if _lost(get[t, p, "a_only"])
            and get[t, p, "a_only"]["t_diverged"] is not None
            and get[t, p, "none"]["t_diverged"] is not None
            and get[t, p, "a_only"]["t_diverged"] > get[t, p, "none"]["t_diverged"] + 1e-9
        ]
        if later:
            text += f" and delays the exit in {len(later)} ({_names(later)})"
        text += (
            f"; in {_count(len(same), 'row', 'rows')} a only is bit-identical to the non-adaptive "
            "run."
        )
        out.append(text)
        differs = [
            _row(t, p)
            for t, p in trio
            if get[t, p, "full"] and _differs(get[t, p, "a_only"], get[t, p, "full"])
        ]
        out.append(
            f"{setting}: a only is not bit-identical to the full strategy in {len(differs)} of "
            f"{len(trio)} rows ({_names(differs)})."
        )
    pairs = [(t, p) for t, p in rows if get[t, p, "rls_only"] and get[t, p, "full"]]
    if pairs:
        same = [
            _row(t, p) for t, p in pairs if not _differs(get[t, p, "rls_only"], get[t, p, "full"])
        ]
        diff = [
            f"{_row(t, p)} (RLS only {mse_cell(get[t, p, 'rls_only'])}, full "
            f"{mse_cell(get[t, p, 'full'])})"
            for t, p in pairs
            if _differs(get[t, p, "rls_only"], get[t, p, "full"])
        ]
        out.append(
            f"{setting}, RLS only (`reduce_a=False`): bit-identical to the full strategy in "
            f"{len(same)} of {len(pairs)} rows"
            + ("." if not diff else f"; different in {_names(diff)}.")
        )
    lit = [(t, p) for t, p in rows if get[t, p, "seed_literal"]]
    if lit:
        lost = [_row(t, p) for t, p in lit if _lost(get[t, p, "seed_literal"])]
        worse = [
            _row(t, p)
            for t, p in lit
            if not _lost(get[t, p, "seed_literal"])
            and get[t, p, "full"] is not None
            and not _lost(get[t, p, "full"])
            and max(get[t, p, "seed_literal"]["mse"]) > max(get[t, p, "full"]["mse"])
        ]
        out.append(
            f"{setting}, the seed's settings taken literally: the loop leaves its band in "
            f"{len(lost)} of {len(lit)} rows ({_names(lost)}); where it stays in, its MSE "
            f"is larger than the full strategy's in {_count(len(worse), 'row', 'rows')}."
        )
    return out


def criterion_findings(ix: Index, setting: str) -> list[str]:
    """Eq 3.33 at work: when it fails on the unadapted loop, and what reducing a does.

    Parameters
    ----------
    ix : Index
        The results to read.
    setting : str

    Returns
    -------
    list of str
        One sentence per item (no list marker).
    """
    conv = ix.results["conventions"]
    k0, k1 = conv["default_K"], conv["study_K"]
    rows = [(t, p) for t, p in ix.rows(setting, ("4.3",), ("monitor",))]
    mon = {k: ix.variant(setting, *k, "monitor") for k in rows}
    lost = [k for k, s in mon.items() if _lost(s)]
    if not lost:
        return []
    out = []
    for k in (k0, k1):
        key = f"{k:g}"
        # a run lost by its verdict alone (no t_diverged) was lost at its end
        first = [
            r
            for r in lost
            if mon[r]["pcf_crossing"][key] is not None
            and (mon[r]["t_diverged"] is None or mon[r]["pcf_crossing"][key] < mon[r]["t_diverged"])
        ]
        early = [
            (r, mon[r]["t_diverged"] - mon[r]["pcf_crossing"][key])
            for r in first
            if mon[r]["t_diverged"] is not None
        ]
        never = [r for r in lost if r not in first]
        text = (
            f"{setting}, eq 3.33 with K = {k:g} on the unadapted loop (monitor only): of the "
            f"{len(lost)} Table 4.3 rows that leave their band, pcf reaches 1/K = "
            f"{1 / k:.3g} first in {len(first)}"
        )
        if early:
            text += f", {_span([e[1] for e in early])} before the exit"
        if never:
            text += (
                "; in "
                + _names([f"{p} (max pcf {mon[(t, p)]['pcf_max']:.3g})" for t, p in never])
                + " it never does"
            )
        out.append(text + ".")
    a0 = {r: ix.variant(setting, *r, "a_zero") for r in lost}
    a0 = {r: s for r, s in a0.items() if s is not None}
    if a0:
        gone = [r for r, s in a0.items() if _lost(s)]
        held = [r for r in a0 if r not in gone]
        text = (
            f"{setting}: with a fixed at 0 from the start (the most any a-reduction can do) "
            f"{len(gone)} of these {len(a0)} loops still leave their band"
        )
        if gone:
            text += " (" + _names([f"{p} {lost_when(a0[(t, p)])}" for t, p in gone]) + ")"
        if held:
            text += "; " + _names([f"{p} stays in ({mse_cell(a0[(t, p)])})" for t, p in held])
        out.append(text + ".")
    for name, what in (
        ("a_only", f"a only (K = {k0:g})"),
        ("a_only_recheck", f"a only, re-evaluated during the hold (K = {k0:g})"),
        ("a_only_K5", f"a only (K = {k1:g})"),
        ("criterion_rls", f"the large-error criterion off (eq 3.33 starts RLS, K = {k0:g})"),
        ("criterion_rls_K5", f"the large-error criterion off (K = {k1:g})"),
    ):
        runs = {r: ix.variant(setting, *r, name) for r in lost}
        runs = {r: s for r, s in runs.items() if s is not None}
        if not runs:
            continue
        fired = {r: s for r, s in runs.items() if s["first_stability_t"] is not None}
        kept = [r for r, s in runs.items() if not _lost(s)]
        text = f"{setting}, {what}: eq 3.33 fails in {len(fired)} of {len(runs)} rows"
        if fired:
            text += (
                f" (first at {_span([s['first_stability_t'] for s in fired.values()])}, "
                f"min a {_span3([s['a_min'] for s in fired.values()])})"
            )
        if fired:
            text += (
                "; at its first failure eq 3.34 sets a to "
                f"{_span3([s['a_first_stability'] for s in fired.values()])}"
            )
        text += f"; {_count(len(kept), 'stays', 'stay')} in the band" + (
            f" ({_names([f'{p}, {mse_cell(runs[(t, p)])}' for t, p in kept])})" if kept else ""
        )
        if name.startswith("criterion_rls") and kept:
            a_name = "a_only" if name == "criterion_rls" else "a_only_K5"
            by_rls = [
                r for r in kept if _lost(ix.variant(setting, *r, a_name) or {"diverged": False})
            ]
            if by_rls:
                text += (
                    f"; in {_names([p for _, p in by_rls])} a only with the same K leaves the "
                    f"band while here min a is {_span3([runs[r]['a_min'] for r in by_rls])}"
                )
        out.append(text + ".")
    return out


def findings(results: Mapping[str, Any]) -> list[str]:
    """Every finding, as Markdown list items, setting by setting.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.

    Returns
    -------
    list of str
        Markdown lines ("## What the runs show" and its items).
    """
    ix = Index(results)
    lines = ["## What the runs show", ""]
    for setting in ix.settings:
        for f in table_findings(ix, setting) + mechanism_findings(ix, setting):
            lines.append(f"- {f}")
    lines.append("")
    crit = [f for s in ix.settings for f in criterion_findings(ix, s)]
    if crit:
        lines += ["### The stability criterion (eq 3.33/3.34) at work", ""]
        lines += [f"- {f}" for f in crit] + [""]
    mpc = [f for s in ix.settings for f in nmpc_findings(ix, s)]
    if mpc:
        lines += ["### NMPC beside the NIMC and the FLCs", ""]
        lines += [f"- {f}" for f in mpc] + [""]
    return lines
