"""What the reproduction reproduces: chapter 4's claims, and every MSE / printed MSE.

The claims are checked run by run, per table, plant and setting.

Chapter 4 makes its claims through Tables 4.1-4.3 and §4.5.1-4.5.3. Each table row
(plant) and setting is checked against those the tables print:

* Tables 4.1 and 4.2 print an MSE for both loops: both stay **bounded**, and the
  adaptive loop has the **smaller MSE** (every channel; where the non-adaptive loop is
  not bounded, a bounded adaptive loop counts as smaller). Table 4.1's robot row prints
  one value per channel (read as the adaptive column), so it makes no comparison.
* Table 4.3 prints the non-adaptive loop as **unstable** ("-", "the control systems are
  not stable", §4.5.3) and an MSE for the adaptive one: it stays **bounded**.

Whether a run is bounded is :func:`~nimc_toolbox.experiments.reproduction._outcome.run_outcome`;
two runs are "bit-identical" only when their trajectory digests are equal
(:func:`~nimc_toolbox.experiments.reproduction._digest.trajectory_digest`). Every sentence is
formatted from the numbers it quotes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ._outcome import is_bounded
from ._report_tables import Index, mse_cell

__all__ = [
    "NUMBER_FACTOR",
    "Claim",
    "MSERatio",
    "check_claims",
    "claims_section",
    "claims_table",
    "headline",
    "mse_ratios",
    "ratio_table",
    "same_run",
]

NUMBER_FACTOR = 2.0
"""A printed MSE counts as reproduced when the run's MSE is within this factor of it."""

KINDS = ("fuzzy", "adaptive")
"""The loops the dissertation prints: non-adaptive and adaptive fuzzy NIMC."""
_COLUMN = {"fuzzy": "non-adaptive", "adaptive": "adaptive"}


def same_run(a: Mapping[str, Any] | None, b: Mapping[str, Any] | None) -> bool:
    """True only for two runs whose trajectory digests are present and equal.

    Parameters
    ----------
    a, b : mapping or None
        Run summaries (entries of ``results.json``).

    Returns
    -------
    bool
        Equal digests: ``t``, ``y``, ``u`` and ``a`` equal bit for bit. A missing run
        or digest is never "the same".
    """
    if a is None or b is None:
        return False
    da, db = a.get("digest"), b.get("digest")
    return da is not None and da == db


def _channels(v: Any) -> list[Any]:
    return list(v) if isinstance(v, list | tuple) else [v]


def _printed(results: Mapping[str, Any], table: str, plant: str) -> tuple[list, list] | None:
    seed = results["plants"][plant]["printed_mse"].get(table)
    if seed is None:
        return None
    return _channels(seed[0]), _channels(seed[1])


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def smaller_everywhere(a: Mapping[str, Any], f: Mapping[str, Any]) -> bool:
    """True when the adaptive run ``a`` beats the non-adaptive ``f``.

    ``a`` is bounded, and either ``f`` is not or ``a``'s MSE is below ``f``'s on every
    channel.
    """
    if not is_bounded(a):
        return False
    if not is_bounded(f):
        return True
    return all(x < y for x, y in zip(a["mse"], f["mse"], strict=True))


@dataclass(frozen=True)
class Claim:
    """One claim of chapter 4 on one table row, checked against one setting's runs.

    Attributes
    ----------
    setting, table, plant : str
    claim : str
        What the dissertation states, with its printed numbers.
    holds : bool
    evidence : str
        The runs' numbers the verdict rests on.
    """

    setting: str
    table: str
    plant: str
    claim: str
    holds: bool
    evidence: str


def _fmt_printed(values: Sequence[Any]) -> str:
    return " / ".join("unstable" if v is None else f"{v:g}" for v in values)


def _comparison(setting: str, table: str, plant: str, ix: Index, printed) -> Claim | None:
    f, a = ix.run(setting, table, plant, "fuzzy"), ix.run(setting, table, plant, "adaptive")
    if f is None or a is None or not all(_is_number(v) for v in printed[0] + printed[1]):
        return None
    claim = (
        f"adaptive MSE below non-adaptive ({_fmt_printed(printed[1])} < {_fmt_printed(printed[0])})"
    )
    if same_run(a, f):
        evidence = f"bit-identical runs ({mse_cell(a)})"
    else:
        evidence = f"adaptive {mse_cell(a)}, non-adaptive {mse_cell(f)}"
    return Claim(setting, table, plant, claim, smaller_everywhere(a, f), evidence)


def _outcome_claim(
    setting: str, table: str, plant: str, ix: Index, kind: str, bounded: bool
) -> Claim | None:
    s = ix.run(setting, table, plant, kind)
    if s is None:
        return None
    what = "bounded" if bounded else "unstable"
    return Claim(
        setting,
        table,
        plant,
        f"{_COLUMN[kind]} loop {what}",
        is_bounded(s) == bounded,
        mse_cell(s),
    )


def check_claims(results: Mapping[str, Any]) -> list[Claim]:
    """Every checkable claim of Tables 4.1-4.3, per setting, table and plant.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.

    Returns
    -------
    list of Claim
        In the order setting, table, plant; a claim whose runs were not made is left out.
    """
    ix = Index(results)
    out: list[Claim] = []
    for setting in ix.settings:
        for table in ("4.1", "4.2", "4.3"):
            for plant in ix.plants:
                printed = _printed(results, table, plant)
                if printed is None:
                    continue
                found: list[Claim | None] = []
                if table == "4.3":
                    found.append(_outcome_claim(setting, table, plant, ix, "fuzzy", False))
                    found.append(_outcome_claim(setting, table, plant, ix, "adaptive", True))
                else:
                    for kind, values in zip(KINDS, printed, strict=True):
                        if all(_is_number(v) for v in values):
                            found.append(_outcome_claim(setting, table, plant, ix, kind, True))
                    found.append(_comparison(setting, table, plant, ix, printed))
                out += [c for c in found if c is not None]
    return out


@dataclass(frozen=True)
class MSERatio:
    """One run's MSE on one channel against the printed one.

    Attributes
    ----------
    setting, table, plant, kind : str
        ``kind`` is "fuzzy" (non-adaptive) or "adaptive".
    channel : int
    printed : float
    mse : float or None
        None: the run is not bounded.
    """

    setting: str
    table: str
    plant: str
    kind: str
    channel: int
    printed: float
    mse: float | None

    @property
    def ratio(self) -> float | None:
        """MSE / printed MSE (None where the run is not bounded)."""
        return None if self.mse is None else self.mse / self.printed


def mse_ratios(results: Mapping[str, Any]) -> list[MSERatio]:
    """The ratio of every MSE to the printed one, wherever the dissertation prints one.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.

    Returns
    -------
    list of MSERatio
        One per setting, table, plant, loop and channel with a printed number and a run.
    """
    ix = Index(results)
    out = []
    for setting in ix.settings:
        for table in ("4.1", "4.2", "4.3"):
            for plant in ix.plants:
                printed = _printed(results, table, plant)
                if printed is None:
                    continue
                for kind, values in zip(KINDS, printed, strict=True):
                    s = ix.run(setting, table, plant, kind)
                    if s is None:
                        continue
                    for ch, p in enumerate(values):
                        if not _is_number(p):
                            continue
                        mse = s["mse"][ch] if is_bounded(s) else None
                        out.append(MSERatio(setting, table, plant, kind, ch, float(p), mse))
    return out


def _names(items: Sequence[str]) -> str:
    items = list(items)
    if not items:
        return "none"
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def headline(results: Mapping[str, Any]) -> list[str]:
    """The plain statement of what is and is not reproduced, with its counts.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.

    Returns
    -------
    list of str
        Markdown paragraphs.
    """
    claims = check_claims(results)
    ratios = mse_ratios(results)
    ix = Index(results)
    held = [c for c in claims if c.holds]
    bounded = [r for r in ratios if r.ratio is not None]
    near = [r for r in bounded if 1 / NUMBER_FACTOR <= r.ratio <= NUMBER_FACTOR]
    ten = [r for r in bounded if 0.1 <= r.ratio <= 10]
    if claims and len(held) == len(claims):
        what = "the qualitative claims of chapter 4"
    elif held:
        what = f"{len(held)} of the {len(claims)} qualitative claims of chapter 4 checked"
    else:
        what = f"none of the {len(claims)} qualitative claims of chapter 4 checked"
    if ratios and not near:
        what += ", not the printed numbers"
    elif near:
        what += f", and {len(near)} of the {len(ratios)} printed MSEs"
    per = "; ".join(
        f"{s} setting {sum(c.holds for c in claims if c.setting == s)} of "
        f"{sum(c.setting == s for c in claims)}"
        for s in ix.settings
    )
    text = [f"**What this run reproduces: {what}.**", ""]
    tables = "; ".join(
        f"Table {t} {sum(c.holds for c in claims if c.table == t)} of "
        f"{sum(c.table == t for c in claims)}"
        for t in dict.fromkeys(c.table for c in claims)
    )
    body = (
        f"Claims checked per table, plant and setting: {len(held)} of {len(claims)} hold "
        f"({per}; {tables})."
    )
    if ratios:
        body += (
            f" Of the {len(ratios)} printed MSEs with a run to compare, {len(bounded)} have "
            f"a bounded run; {len(near)} of these are within a factor of "
            f"{NUMBER_FACTOR:g} of the printed value and {len(ten)} within a factor of 10"
        )
        if bounded:
            lo, hi = min(r.ratio for r in bounded), max(r.ratio for r in bounded)
            body += f"; the ratio MSE / printed runs from {lo:.2g} to {hi:.2g}"
        body += "."
    text.append(body)
    failed = [c for c in claims if not c.holds]
    if failed:
        text += [
            "",
            "Claims that do not hold here: "
            + "; ".join(
                f"{c.setting} {c.table} {c.plant}: {c.claim} — {c.evidence}" for c in failed
            )
            + ".",
        ]
    return [*text, ""]


def claims_table(results: Mapping[str, Any]) -> list[str]:
    """One row per table, plant and claim; one column per setting ("holds" or "no: ...").

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.

    Returns
    -------
    list of str
        Markdown lines (empty without claims).
    """
    claims = check_claims(results)
    if not claims:
        return []
    settings = Index(results).settings
    rows: dict[tuple[str, str, str], dict[str, Claim]] = {}
    for c in claims:
        rows.setdefault((c.table, c.plant, c.claim), {})[c.setting] = c
    lines = [
        "| table | plant | the dissertation | "
        + " | ".join(f"{s} setting" for s in settings)
        + " |",
        "| --- | --- | --- | " + " | ".join("---" for _ in settings) + " |",
    ]
    for (table, plant, claim), by in sorted(rows.items(), key=lambda kv: kv[0][0]):
        cells = []
        for s in settings:
            c = by.get(s)
            if c is None:
                cells.append("n/a")
            else:
                cells.append(f"{'holds' if c.holds else '**no**'}: {c.evidence}")
        lines.append(f"| {table} | {plant} | {claim} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _ratio_cell(items: list[MSERatio], s: Mapping[str, Any] | None) -> str:
    if not items:
        return "-"
    if items[0].mse is None:
        return f"{mse_cell(s)} (printed {' / '.join(f'{r.printed:g}' for r in items)})"
    return " / ".join(f"{r.ratio:.2g}" for r in items)


def ratio_table(results: Mapping[str, Any]) -> list[str]:
    """MSE / printed MSE for every row (robot: θ / r), non-adaptive and adaptive.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.

    Returns
    -------
    list of str
        Markdown lines (empty when nothing is printed).
    """
    ratios = mse_ratios(results)
    if not ratios:
        return []
    ix = Index(results)
    keys = sorted(
        {(r.setting, r.table, r.plant) for r in ratios},
        key=lambda k: (ix.settings.index(k[0]), k[1], ix.plants.index(k[2])),
    )
    lines = [
        "| setting | table | plant | non-adaptive: MSE / printed | adaptive: MSE / printed |",
        "| --- | --- | --- | --- | --- |",
    ]
    for setting, table, plant in keys:
        cells = [
            _ratio_cell(
                [
                    r
                    for r in ratios
                    if (r.setting, r.table, r.plant, r.kind) == (setting, table, plant, kind)
                ],
                ix.run(setting, table, plant, kind),
            )
            for kind in KINDS
        ]
        lines.append(f"| {setting} | {table} | {plant} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def claims_section(results: Mapping[str, Any]) -> list[str]:
    """The report's first section: the headline, the claims table and the ratio table.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.

    Returns
    -------
    list of str
        Markdown lines.
    """
    lines = ["## What is reproduced", ""]
    lines += headline(results)
    table = claims_table(results)
    if table:
        lines += [
            "Each claim of Tables 4.1–4.3 (§4.5.1–4.5.3) on each row, checked against this "
            "run ('bit-identical': equal trajectory digests):",
            "",
            *table,
        ]
    ratios = ratio_table(results)
    if ratios:
        lines += [
            "Every MSE against the one the dissertation prints (MSE / printed; robot θ / r):",
            "",
            *ratios,
        ]
    return lines
