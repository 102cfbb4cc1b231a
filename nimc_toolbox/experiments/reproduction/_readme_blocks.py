"""The README's reproduction figures, written from ``results.json`` between markers.

Every number of the README that a reproduction measures sits between a pair of marker
comments, ``<!-- nimc:NAME -->`` ... ``<!-- /nimc:NAME -->`` (on their own lines for a
block, inside a line for a figure in a sentence). :func:`readme_blocks` renders every
block from a results mapping; :func:`~._markers.fill_marked` puts them in; the test suite renders
them from the snapshot of the run the README quotes (``tests/data``) and fails when
the README drifts from it.

The blocks sit in the README (the figure's caption) and in the docs pages the
measurements moved to (:data:`PAGES`). Refresh them all after a reproduction::

    python -m nimc_toolbox.experiments.reproduction._readme_blocks nimc_results/results.json
        --snapshot tests/data/reproduction_results.json

(one command line; run from the repository root, or give ``--root``).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..._files import strict_json
from ._ablations import ABLATION_TABLES
from ._claims import claims_table, headline, ratio_table, same_run
from ._markers import fill_marked, marked_blocks
from ._outcome import is_bounded, lost_when
from ._report_tables import Index, readme_table

__all__ = ["MARKERS", "PAGES", "fill_marked", "marked_blocks", "readme_blocks", "snapshot"]

PAGES = ("README.md", "docs/reproducing.md", "docs/differences.md")
"""The pages (relative to the repository root) whose marked blocks :func:`main` fills."""

MARKERS = (
    "repro-claims",
    "repro-table",
    "repro-caption",
    "repro-exact-41",
    "repro-fuzzy-41",
    "repro-realistic-exact-41",
    "repro-a-only",
)
"""The README's marked blocks, every one rendered by :func:`readme_blocks`."""

_RUN_FIELDS = (
    "setting",
    "table",
    "plant",
    "controller",
    "mse",
    "diverged",
    "t_diverged",
    "digest",
    "verdict",  # what run_outcome reads once the runs carry a verdict (None before)
)
_VARIANT_FIELDS = (*_RUN_FIELDS, "variant", "events")


def _mse_values(ix: Index, setting: str, table: str, kind: str) -> list[float]:
    out: list[float] = []
    for p in ix.plants:
        s = ix.run(setting, table, p, kind)
        if is_bounded(s):
            out += [m for m in s["mse"] if m is not None]
    return out


def _printed_values(
    results: Mapping[str, Any], table: str, columns: tuple[int, ...] = (0, 1)
) -> list[float]:
    out: list[float] = []
    for info in results["plants"].values():
        seed = info["printed_mse"].get(table) or ()
        for col in [seed[i] for i in columns if i < len(seed)]:
            for v in col if isinstance(col, list | tuple) else [col]:
                if isinstance(v, int | float) and math.isfinite(v):
                    out.append(float(v))
    return out


def _range(values: Sequence[float]) -> str:
    return "n/a" if not values else f"{min(values):.2g} … {max(values):.2g}"


def _below(values: Sequence[float], printed: Sequence[float], joiner: str = ", ") -> str:
    """'lo … hi{joiner}a–b orders of magnitude below the printed p–q' (orders rounded)."""
    if not values or not printed:
        return "n/a"
    lo = round(math.log10(min(printed) / max(values)))
    hi = round(math.log10(max(printed) / min(values)))
    orders = f"{lo}" if lo == hi else f"{lo}–{hi}"
    return (
        f"{_range(values)}{joiner}{orders} orders of magnitude below the printed "
        f"{min(printed):g}–{max(printed):g}"
    )


def _caption(ix: Index) -> str:
    fixed = ix.run("realistic", "4.3", "inverted_pendulum", "fuzzy")
    adaptive = ix.run("realistic", "4.3", "inverted_pendulum", "adaptive")
    if fixed is None or adaptive is None:
        return "n/a"
    first = (
        f"it falls over {lost_when(fixed)} (dotted)"
        if not is_bounded(fixed)
        else f"it stays up with MSE {fixed['mse'][0]:.3g} (dotted)"
    )
    second = (
        f"tracks y_d to MSE {adaptive['mse'][0]:.3g}"
        if is_bounded(adaptive)
        else f"falls over {lost_when(adaptive)}"
    )
    return f"Without adaptation {first}; with the adaptive strategy it {second}."


def _a_only(ix: Index) -> str:
    rows = [
        (s, t, p)
        for s in ix.settings
        for t, p in ix.rows(s, ABLATION_TABLES, ("a_only",))
        if ix.variant(s, t, p, "none") is not None
    ]
    if not rows:
        return "n/a"
    same = [r for r in rows if same_run(ix.variant(*r, "a_only"), ix.variant(*r, "none"))]
    other = [r for r in rows if r not in same]
    text = f"it is bit-identical to the non-adaptive run in {len(same)} of {len(rows)} rows"
    if other:
        fired = [r for r in other if ix.variant(*r, "a_only")["events"]["stability"]]
        text += f"; in the other {len(other)} eq 3.33 fails in {len(fired)}"
    return text


def readme_blocks(results: Mapping[str, Any]) -> dict[str, str]:
    """Every marked block of the README, rendered from ``results``.

    Parameters
    ----------
    results : mapping
        The content of ``results.json`` (or its :func:`snapshot`).

    Returns
    -------
    dict of str to str
        One entry per name of :data:`MARKERS`.
    """
    ix = Index(results)
    printed41 = _printed_values(results, "4.1")
    fixed41 = _printed_values(results, "4.1", (0,))
    exact = _mse_values(ix, "dissertation", "4.1", "exact")
    fuzzy = _mse_values(ix, "dissertation", "4.1", "fuzzy")
    real = _mse_values(ix, "realistic", "4.1", "exact")
    claims = [
        f"What the last full `nimc reproduce` shows (nimc_toolbox {results['version']}), "
        "written from its `results.json` by `python -m "
        "nimc_toolbox.experiments.reproduction._readme_blocks`; the tests check this text "
        "against that run's numbers.",
        "",
        *headline(results),
        "Each claim of Tables 4.1–4.3 on each row ('bit-identical': equal trajectory digests):",
        "",
        *claims_table(results),
        "Every MSE against the printed one (MSE / printed; robot θ / r):",
        "",
        *ratio_table(results),
    ]
    return {
        "repro-claims": "\n" + "\n".join(claims).strip("\n") + "\n",
        "repro-table": "\n" + readme_table(results),
        "repro-caption": _caption(ix),
        "repro-exact-41": _range(exact),
        "repro-fuzzy-41": _below(fuzzy, fixed41),
        "repro-realistic-exact-41": _below(real, printed41, " with the exact inverse) is "),
        "repro-a-only": _a_only(ix),
    }


def snapshot(results: Mapping[str, Any]) -> dict[str, Any]:
    """The part of ``results`` the README's blocks are rendered from (the main runs).

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.

    Returns
    -------
    dict
        ``version``, ``conventions``, ``plants``, the main ``runs`` and the
        ``a_only`` and ``none`` ``variants``, with only their outcome fields.
    """
    return {
        "version": results["version"],
        "conventions": results["conventions"],
        "plants": results["plants"],
        "runs": [{k: r.get(k) for k in _RUN_FIELDS} for r in results["runs"]],
        "variants": [
            {k: r.get(k) for k in _VARIANT_FIELDS}
            for r in results["variants"]
            if r["variant"] in ("a_only", "none")
        ],
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Write the pages' blocks from a ``results.json`` (and, optionally, its snapshot)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="a results.json written by nimc reproduce")
    parser.add_argument("--root", default=".", help="the repository root (default: here)")
    parser.add_argument(
        "--readme", action="append", help="a page to fill instead of PAGES (repeatable)"
    )
    parser.add_argument("--snapshot", help="also write the snapshot the tests check against")
    args = parser.parse_args(argv)
    results = json.loads(Path(args.results).read_text())
    blocks = readme_blocks(results)
    for page in args.readme or [Path(args.root) / p for p in PAGES]:
        path = Path(page)
        path.write_text(fill_marked(path.read_text(), blocks))
    if args.snapshot:
        Path(args.snapshot).write_text(strict_json(snapshot(results), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
