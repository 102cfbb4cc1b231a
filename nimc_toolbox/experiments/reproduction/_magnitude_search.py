"""A search for the settings that would bring the printed MSE magnitudes back.

The reproduction's MSEs are orders of magnitude below the printed ones (Tables 4.1 and
4.2 print 1e-4 to 2.5e-2). This search changes one setting at a time away from the
reproduction's dissertation setting (eq 3.26 on the backward-difference plant, Δt =
0.01 s, 1000 identification samples, input noise 0.5 of the clean input's spread, the
filter of eq 4.3 by the rule wn = 4/(ζ ts), discretised by backward differences,
eq 3.31) and measures what each change does to the non-adaptive and adaptive MSE of
Tables 4.1 and 4.2 on one or two plants:

* the dissertation's 300 identification samples (§4.2.1);
* the filter rule (the exact 2 % settling time instead of wn = 4/(ζ ts)) and the
  filter's discretisation (zero-order hold or Tustin instead of eq 3.31);
* the training noise (none, or four times the default);
* the integration step Δt of identification and runs (0.001 s, 0.05 s);
* the plant's discretisation (a zero-order hold with cvodes, eq 3.26 kept) and the
  realistic setting (the robust formulation under a zero-order hold) for reference.

Run it with ``python -m nimc_toolbox.experiments.reproduction._magnitude_search``
(about a minute per plant on a quiet 2-core machine); it writes
``magnitude_search.json`` beside this module
(the report's section "Can other settings bring the printed magnitudes back?" is
rendered from that file); ``--docs docs/magnitudes.md`` fills that page's table.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import control
import numpy as np

from ..._files import strict_json
from ..._threads import one_blas_thread
from ...controllers import NIMC, Adaptation
from ...design import IdentificationRecipe, identify
from ...exceptions import InvalidParameterError, RLSWindupWarning
from ...filters import design_filter
from ._markers import fill_marked
from ._outcome import is_bounded, lost_when
from ._reproduction import run_scenario
from ._scenarios import SETTINGS, Scenario
from ._specs import plant_spec

__all__ = [
    "CASES",
    "SearchCase",
    "docs_blocks",
    "load_search",
    "magnitude_search",
    "search_findings",
    "search_section",
    "search_table",
]

SEARCH_FILE = "magnitude_search.json"
TABLES = ("4.1", "4.2")
PLANTS = ("pendulum", "inverted_pendulum")


@dataclass(frozen=True)
class SearchCase:
    """One setting changed away from the reproduction's dissertation setting.

    Attributes
    ----------
    name : str
    change : str
        What differs, in words.
    recipe : mapping
        Overrides of :class:`~nimc_toolbox.design.IdentificationRecipe`.
    dt : float, optional
        Sampling (and integration) step of identification and runs (s).
    discretization : str, optional
        The NIMC's filter discretisation in the runs.
    filter_rule : str, optional
        The :func:`~nimc_toolbox.filters.design_filter` rule, same ts and ζ.
    setting : str, default "dissertation"
        Formulation and plant integrator (:data:`~nimc_toolbox.experiments.SETTINGS`).
    integrator : str, optional
        Overrides the setting's plant integrator (identification and runs).
    """

    name: str
    change: str
    recipe: Mapping[str, Any] = field(default_factory=dict)
    dt: float | None = None
    discretization: str | None = None
    filter_rule: str | None = None
    setting: str = "dissertation"
    integrator: str | None = None


CASES = (
    SearchCase("baseline", "the reproduction's dissertation setting"),
    SearchCase("samples_300", "300 identification samples (§4.2.1)", {"n_samples": 300}),
    SearchCase(
        "filter_exact",
        "filter meeting its 2 % settling time (rule 'exact') instead of wn = 4/(ζ ts)",
        filter_rule="exact",
    ),
    SearchCase("filter_zoh", "filter discretised by ZOH instead of eq 3.31", discretization="zoh"),
    SearchCase(
        "filter_tustin", "filter discretised by Tustin instead of eq 3.31", discretization="tustin"
    ),
    SearchCase("noise_0", "no training noise (0 instead of 0.5)", {"noise_ratio": 0.0}),
    SearchCase(
        "noise_2", "training noise 2.0 instead of 0.5 (of the input spread)", {"noise_ratio": 2.0}
    ),
    SearchCase("dt_0.001", "Δt = 0.001 s instead of 0.01 s (1000 samples: 1 s of data)", dt=0.001),
    SearchCase(
        "dt_0.001_10s",
        "Δt = 0.001 s with 10000 samples (10 s of data, as the baseline)",
        {"n_samples": 10000},
        dt=0.001,
    ),
    SearchCase("dt_0.05", "Δt = 0.05 s instead of 0.01 s (1000 samples: 50 s of data)", dt=0.05),
    SearchCase(
        "plant_zoh", "plant under a zero-order hold (cvodes), eq 3.26 kept", integrator="cvodes"
    ),
    SearchCase(
        "realistic", "the realistic setting (robust formulation, ZOH, cvodes)", setting="realistic"
    ),
)
"""The search: the baseline, then one change each."""


def _exact_rule_filter(tf: control.TransferFunction) -> control.TransferFunction:
    """The same ts and ζ as a wn = 4/(ζ ts) second-order filter, by the exact rule."""
    den = np.asarray(tf.den[0][0], dtype=float)
    den = den / den[0]
    if den.size != 3:
        raise InvalidParameterError(
            f"filter_rule needs a second-order filter, got order {den.size - 1}"
        )
    wn = math.sqrt(den[2])
    zeta = den[1] / (2 * wn)
    return design_filter(4 / (zeta * wn), zeta, rule="exact")


def _case_runs(case: SearchCase, plant: str, t_final: float) -> dict[str, Any]:
    spec = plant_spec(plant)
    form, integ = SETTINGS[case.setting]
    integ = case.integrator or integ
    dt = case.dt or Scenario(plant, "4.1").dt
    F = spec.filter if case.filter_rule is None else _exact_rule_filter(spec.filter)
    recipe = IdentificationRecipe(formulation=form, integrator=integ, dt=dt, **case.recipe)
    out: dict[str, Any] = {"case": case.name, "plant": plant, "runs": {}}
    with one_blas_thread(), warnings.catch_warnings():
        warnings.simplefilter("ignore", RLSWindupWarning)
        try:
            ident = identify(spec.plant(spec.tables[0]), F, recipe, structure=spec.structure)
        except InvalidParameterError as err:  # the identification run itself diverged
            out["identification_error"] = str(err).split(";")[0]
            return out
        out["samples"] = int(ident.targets.shape[0])
        out["relative_fit_rms"] = [float(x) for x in ident.relative_fit_rms]
        extra = {} if case.discretization is None else {"discretization": case.discretization}
        for table in TABLES:
            sc = Scenario(plant, table, dt=dt, t_final=t_final)
            for kind in ("fuzzy", "adaptive"):
                ctrl = NIMC(
                    F,
                    copy.deepcopy(ident.inverse),
                    formulation=form,
                    adaptation=Adaptation() if kind == "adaptive" else None,
                    **extra,
                )
                res = run_scenario(sc.plant, ctrl, sc, integ)
                out["runs"][f"{table}/{kind}"] = {
                    "diverged": bool(res.diverged),
                    "t_diverged": res.t_diverged,
                    "mse": [None if not math.isfinite(m) else float(m) for m in res.mse],
                }
    return out


def magnitude_search(
    plants: Sequence[str] = PLANTS,
    cases: Sequence[SearchCase] = CASES,
    *,
    t_final: float = 20.0,
) -> dict[str, Any]:
    """Run every case on every plant (Tables 4.1 and 4.2, non-adaptive and adaptive).

    Parameters
    ----------
    plants : sequence of str
        Registered single-output plants (default the pendulum and the inverted pendulum).
    cases : sequence of SearchCase
        The first is the baseline the others are compared with.
    t_final : float, default 20.0
        Horizon of every run (s), as in the reproduction.

    Returns
    -------
    dict
        ``cases`` (their settings), ``printed`` (plant -> table -> [non-adaptive,
        adaptive]), ``results`` (one entry per case and plant: ``runs`` keyed
        ``"<table>/<fuzzy|adaptive>"`` with ``mse``, ``diverged``, ``t_diverged``;
        ``samples``, ``relative_fit_rms``, or ``identification_error``), ``seconds``.
    """
    t0 = time.perf_counter()
    results = [_case_runs(c, p, t_final) for p in plants for c in cases]
    return {
        "command": "python -m nimc_toolbox.experiments.reproduction._magnitude_search",
        "t_final": t_final,
        "cases": [asdict(c) for c in cases],
        "printed": {p: {t: list(plant_spec(p).printed_mse[t]) for t in TABLES} for p in plants},
        "results": results,
        "seconds": round(time.perf_counter() - t0, 1),
    }


def load_search(path: str | Path | None = None) -> dict[str, Any] | None:
    """The shipped search results (or those at ``path``); None when there are none."""
    if path is not None:
        return json.loads(Path(path).read_text())
    f = resources.files(__package__).joinpath(SEARCH_FILE)
    return json.loads(f.read_text()) if f.is_file() else None


def _run_cell(run: Mapping[str, Any] | None, printed: float, base: Mapping[str, Any] | None) -> str:
    if run is None:
        return "n/a"
    if not is_bounded(run):
        return f"unstable {lost_when(run)}"
    mse = run["mse"][0]
    cell = f"{mse:.2g} ({mse / printed:.1e})"
    if base is not None and is_bounded(base) and case_differs(run, base):
        cell += f", ×{mse / base['mse'][0]:.2g}"
    return cell


def case_differs(run: Mapping[str, Any], base: Mapping[str, Any]) -> bool:
    """The run's MSE is not the baseline's (compared as stored)."""
    return run["mse"] != base["mse"]


def _columns(search: Mapping[str, Any]) -> list[tuple[str, str, str]]:
    plants = list(dict.fromkeys(r["plant"] for r in search["results"]))
    return [(p, t, k) for p in plants for t in TABLES for k in ("fuzzy", "adaptive")]


def search_table(search: Mapping[str, Any]) -> list[str]:
    """One row per case: each MSE, its ratio to the printed one and to the baseline's.

    Parameters
    ----------
    search : mapping
        As :func:`magnitude_search` returns it.

    Returns
    -------
    list of str
        Markdown lines.
    """
    cases = search["cases"]
    by = {(r["case"], r["plant"]): r for r in search["results"]}
    cols = _columns(search)
    short = {"fuzzy": "fixed", "adaptive": "adaptive"}
    lines = [
        "| change | " + " | ".join(f"{p} {t} {short[k]}" for p, t, k in cols) + " |",
        "| --- | " + " | ".join("---" for _ in cols) + " |",
    ]
    base = cases[0]["name"]
    printed_row = []
    for p, t, k in cols:
        printed_row.append(f"{search['printed'][p][t][0 if k == 'fuzzy' else 1]:g}")
    lines.append("| *printed (dissertation)* | " + " | ".join(printed_row) + " |")
    for c in cases:
        cells = []
        for p, t, k in cols:
            r = by.get((c["name"], p))
            if r is None:
                cells.append("n/a")
                continue
            if "identification_error" in r:
                cells.append("identification diverged")
                continue
            b = by.get((base, p), {}).get("runs", {}).get(f"{t}/{k}") if c["name"] != base else None
            printed = search["printed"][p][t][0 if k == "fuzzy" else 1]
            cells.append(_run_cell(r["runs"].get(f"{t}/{k}"), printed, b))
        lines.append(f"| {c['change']} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _moves(search: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Per case: its runs, those in their band, MSE / printed and MSE / baseline MSE."""
    cases = search["cases"]
    base = cases[0]["name"]
    by = {(r["case"], r["plant"]): r for r in search["results"]}
    out = []
    for c in cases:
        runs, kept, factors, ratios = 0, 0, [], []
        failed_ident = []
        for p, t, k in _columns(search):
            r = by.get((c["name"], p))
            if r is None:
                continue
            runs += 1
            if "identification_error" in r:
                if p not in failed_ident:
                    failed_ident.append(p)
                continue
            run = r["runs"].get(f"{t}/{k}")
            if run is None or not is_bounded(run):
                continue
            kept += 1
            printed = search["printed"][p][t][0 if k == "fuzzy" else 1]
            ratios.append(run["mse"][0] / printed)
            b = by.get((base, p), {}).get("runs", {}).get(f"{t}/{k}")
            if b is not None and is_bounded(b):
                factors.append(run["mse"][0] / b["mse"][0])
        out.append(
            {
                "name": c["name"],
                "change": c["change"],
                "runs": runs,
                "kept": kept,
                "factors": factors,
                "ratios": ratios,
                "failed_identification": failed_ident,
            }
        )
    return out


def search_findings(search: Mapping[str, Any]) -> list[str]:
    """What each change does to the MSE, against the printed values (table and sentences).

    Per change: how many of its runs stay in their band, the median and the range of
    MSE / the baseline's MSE over them, and the largest MSE / printed MSE; then which
    runs, if any, come within a factor of 10 of the printed value.

    Parameters
    ----------
    search : mapping
        As :func:`magnitude_search` returns it.

    Returns
    -------
    list of str
        Markdown lines.
    """
    moves = _moves(search)
    lines = [
        "| change | runs in their band | MSE / baseline MSE: median (range) "
        "| largest MSE / printed |",
        "| --- | ---: | --- | --- |",
    ]
    for m in moves:
        f, r = m["factors"], m["ratios"]
        spread = "-" if not f else f"{np.median(f):.3g} ({min(f):.3g}–{max(f):.3g})"
        kept = f"{m['kept']} of {m['runs']}"
        if m["failed_identification"]:
            kept += f" (identification diverged: {', '.join(m['failed_identification'])})"
        lines.append(f"| {m['change']} | {kept} | {spread} | {'-' if not r else f'{max(r):.2g}'} |")
    lines.append("")
    near = [(ratio, m["change"]) for m in moves for ratio in m["ratios"] if 0.1 <= ratio <= 10]
    every = [ratio for m in moves for ratio in m["ratios"]]
    if not every:
        lines.append("No run of the search stays in its band.")
    elif not near:
        lines.append(
            f"No run of the search comes within a factor of 10 of its printed MSE: the "
            f"largest MSE / printed is {max(every):.2g}."
        )
    else:
        own = [x for m in moves if m["name"] != "realistic" for x in m["ratios"]]
        lines.append(
            f"{len(near)} of the {len(every)} runs in their band come within a factor of 10 "
            "of the printed MSE: "
            + "; ".join(f"{change} ({ratio:.2g})" for ratio, change in sorted(near))
            + f". The largest MSE / printed of the dissertation setting's own changes is "
            f"{max(own, default=0.0):.2g}."
        )
    return [*lines, ""]


def search_section(search: Mapping[str, Any] | None) -> list[str]:
    """The report's section on the search (empty without search results).

    Parameters
    ----------
    search : mapping or None
        As :func:`magnitude_search` returns it (:func:`load_search`).

    Returns
    -------
    list of str
        Markdown lines.
    """
    if not search:
        return []
    plants = sorted({r["plant"] for r in search["results"]})
    return [
        "## Can other settings bring the printed magnitudes back?",
        "",
        f"One setting changed at a time away from the dissertation setting, on "
        f"{', '.join(plants)}, Tables 4.1 and 4.2, {search['t_final']:g} s "
        f"(measured by `{search['command']}` in {search['seconds']:.0f} s, not by this "
        "run). Each cell: MSE (MSE / printed), ×(MSE / the baseline's MSE) where it "
        "differs.",
        "",
        *search_table(search),
        "What each change does:",
        "",
        *search_findings(search),
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the search and write its JSON (and, with ``--docs``, the docs page's table)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", nargs="+", default=list(PLANTS))
    parser.add_argument("--out", default=str(Path(__file__).with_name(SEARCH_FILE)))
    parser.add_argument("--t-final", type=float, default=20.0)
    parser.add_argument("--docs", help="a Markdown page whose search block to fill")
    parser.add_argument("--from-json", help="render an earlier search instead of running one")
    args = parser.parse_args(argv)
    if args.from_json:
        search = load_search(args.from_json)
    else:
        search = magnitude_search(args.plants, t_final=args.t_final)
        Path(args.out).write_text(strict_json(search, indent=1) + "\n")
    if args.docs:
        page = Path(args.docs)
        page.write_text(fill_marked(page.read_text(), docs_blocks(search)))
    print("\n".join(search_section(search)))
    return 0


def docs_blocks(search: Mapping[str, Any]) -> dict[str, str]:
    """The docs page's marked blocks (``magnitude-search``) from ``search``."""
    body = search_section(search)[2:]  # without the report's heading
    return {"magnitude-search": "\n" + "\n".join(body).strip("\n") + "\n"}


if __name__ == "__main__":
    raise SystemExit(main())
