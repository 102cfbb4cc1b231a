"""Write the reproduction: report.md, report.html (figures embedded), results.json, PNGs.

The Markdown is rendered from the results mapping (:func:`build_results`, the content
of ``results.json``): the tables by :mod:`~nimc_toolbox.experiments.reproduction._report_tables`,
the
findings by :mod:`~nimc_toolbox.experiments.reproduction._findings`; only the figures need the runs.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ..._files import (
    check_folder_destination,
    discard_stage,
    new_stage,
    publish_directory,
    strict_json,
)
from ..._version import __version__
from ...references import PERIOD
from .._reporting import markdown_to_html
from ._ablations import (
    ABLATION_VARIANTS,
    DEFAULT_K,
    STUDY_CONDITIONS,
    STUDY_K,
    VARIANTS,
)
from ._claims import claims_section
from ._divergence import BAND_SPANS, band
from ._findings import findings
from ._magnitude_search import load_search, search_section
from ._noise_section import noise_section
from ._report_figures import criterion_figure, run_figure, run_figure_pairs, static_figures
from ._report_tables import (
    Index,
    ablation_events_table,
    ablation_table,
    identification_table,
    mse_table,
    nmpc_table,
    readme_table,
    step_table,
    study_table,
    transient_table,
)
from ._reproduction import Reproduction
from ._scenarios import SITUATIONS, Scenario
from ._specs import TABLES, plant_names, plant_spec

__all__ = ["REPORT_FILES", "build_results", "render_markdown", "write_report"]

SETTING_TEXT = {
    "dissertation": 'Dissertation setting: eq 3.26 (`formulation="dissertation"`) on this '
    "toolbox's reading of the dissertation's discretisation of the plant "
    '(`integrator="backward_difference"`; the dissertation does not say how it '
    "simulated). Under it the exact inverse is exact by construction.",
    "realistic": "Realistic setting: the ZOH-robust formulation under a zero-order hold "
    "with cvodes (the runs on RK4 whose substeps each run checks against cvodes, "
    '`integrator="rk_checked"`, which compiles).',
}


def _jsonable(v: Any) -> Any:
    if isinstance(v, tuple | list):
        return [_jsonable(x) for x in v]
    return v


def build_results(rep: Reproduction, command: str = "nimc reproduce") -> dict[str, Any]:
    """The content of ``results.json``: conventions, plants, identification and every run.

    Parameters
    ----------
    rep : Reproduction
    command : str
        The command that made it (recorded).

    Returns
    -------
    dict
        ``version``, ``command``, ``seconds``, ``conventions`` (dt, horizon, reference,
        band, the K values), ``plants`` (outputs, tables run, parameters, printed
        values, band), ``identification``, ``seed_values``, ``runs`` (the main table's
        summaries) and ``variants`` (ablation and criterion-study summaries, each with
        its ``variant``).
    """
    everything = rep.runs + list(rep.variants.values())
    names = [p for p in plant_names() if any(r.scenario.plant_name == p for r in everything)]
    plants = {}
    for p in names:
        spec = plant_spec(p)
        run_tables = [
            t
            for t in TABLES
            if any(r.scenario.plant_name == p and r.scenario.table == t for r in everything)
        ]
        b = band(spec.plant(spec.tables[0]))
        plants[p] = {
            "outputs": list(b.outputs),
            "tables": run_tables,
            "parameters": {t: Scenario(p, t).parameters for t in run_tables},
            "printed_mse": {t: _jsonable(v) for t, v in spec.printed_mse.items()},
            "printed_transient": spec.printed_transient,
            "band": {"middle": b.middle.tolist(), "half_width": b.half_width.tolist()},
        }
    first = (
        everything[0].scenario if everything else Scenario(names[0] if names else "pendulum", "4.1")
    )
    return {
        "version": __version__,
        "command": command,
        "seconds": rep.seconds,
        "timings": {part: round(sec, 2) for part, sec in rep.timings.items()},
        **({"processes": len(lanes)} if len(lanes := getattr(rep, "lanes", [])) > 1 else {}),
        "conventions": {
            "dt": first.dt,
            "t_final": first.t_final,
            "reference": first.reference,
            "period": PERIOD,
            "band_spans": BAND_SPANS,
            "default_K": DEFAULT_K,
            "study_K": STUDY_K,
        },
        "plants": plants,
        "identification": rep.identification,
        "seed_values": {
            f"{t}/{p}": _jsonable(v) for p in names for t, v in plant_spec(p).printed_mse.items()
        },
        "runs": [r.summary() for r in rep.runs],
        "variants": [{**run.summary(), "variant": key[3]} for key, run in rep.variants.items()],
        "noise": rep.noise,
    }


REPORT_FILES = ("report.md", "report.html", "results.json", "figures")
"""The top-level names a report folder holds (a file of yours with one is never replaced)."""


def write_report(
    rep: Reproduction,
    out_dir: str | os.PathLike[str],
    *,
    figures: bool = True,
    command: str = "nimc reproduce",
    overwrite: bool = False,
) -> dict[str, Path]:
    """Write the report into the folder ``out_dir``, as a whole; returns its files by kind.

    The folder is written beside ``out_dir`` first and moved onto it only when every
    file is complete (:func:`~nimc_toolbox._files.publish_directory`): an error or Ctrl-C
    meanwhile leaves the previous report as it was. A folder with files the package
    did not write (not listed in its manifest) is refused before anything is written,
    unless ``overwrite``: those files are then kept, untouched.

    Parameters
    ----------
    rep : Reproduction
    out_dir : path-like
    figures : bool, default True
        Write the PNG figures (and embed them in the HTML).
    command : str, default "nimc reproduce"
        Recorded in the report.
    overwrite : bool, default False
        Write beside files of yours in ``out_dir`` (keeping them).

    Returns
    -------
    dict of str to pathlib.Path
        ``markdown``, ``html``, ``json``.
    """
    import matplotlib

    matplotlib.use("Agg")
    names = REPORT_FILES if figures else tuple(n for n in REPORT_FILES if n != "figures")
    target = check_folder_destination(out_dir, overwrite=overwrite, names=names)
    stage = new_stage(target)
    try:
        paths = _write(rep, stage, figures, command)
        publish_directory(stage, target, overwrite=overwrite)
    except BaseException:
        discard_stage(stage)
        raise
    return {kind: target / path.relative_to(stage) for kind, path in paths.items()}


def _timings_text(results: dict[str, Any]) -> str:
    """The measured parts as " (wall time: identification 12.3 s, ...)", or ""."""
    parts = results.get("timings") or {}
    if not parts:
        return ""
    n = results.get("processes", 1)
    head = "wall time" if n == 1 else f"time by part, summed over its {n} processes"
    return f" ({head}: " + ", ".join(f"{k} {v:.1f} s" for k, v in parts.items()) + ")"


def _intro(results: dict[str, Any]) -> list[str]:
    conv = results["conventions"]
    n_var = len({(v["setting"], v["table"], v["plant"], v["variant"]) for v in results["variants"]})
    bands = []
    for p, info in results["plants"].items():
        b = info["band"]
        bands.append(
            f"{p} "
            + ", ".join(
                f"{o} in [{m - w:.3g}, {m + w:.3g}]"
                for o, m, w in zip(info["outputs"], b["middle"], b["half_width"], strict=True)
            )
        )
    return [
        "# nimc_toolbox: reproduction of chapter 4",
        "",
        f"Generated by `{results['command']}` (nimc_toolbox {results['version']}); "
        f"{len(results['runs'])} runs of the main tables and {n_var} of the ablations and "
        f"the criterion study in {results['seconds']:.1f} s{_timings_text(results)}.",
        "",
        *claims_section(results),
        f"Every run: Δt = {conv['dt']:g} s, {conv['t_final']:g} s of the plant's standard "
        f"{conv['reference']} reference (between the ends of the plant's operating range, "
        f"period {conv['period']:g} s: the toolbox's choice, the dissertation gives none), "
        "the seed's "
        "filters (eq 4.3, §4.4). The controllers are designed on the Table 4.1 plant. MSE "
        "is the mean of (y − y_d)² per channel (robot: θ / r). 'unstable at t': at t an "
        f"output left its band, {conv['band_spans']:g} spans of its operating range about "
        "the range's middle (or the integrator failed), for every controller alike: "
        + "; ".join(bands)
        + ". Numbers are in `results.json`.",
        "",
        "## Summary (the README's table)",
        "",
        readme_table(results).rstrip("\n"),
        "",
    ]


def _nmpc_section(results: dict[str, Any], setting: str) -> list[str]:
    table = nmpc_table(results, setting)
    if not table:
        return []
    runs = [r for r in results["runs"] if r["setting"] == setting and r["controller"] == "nmpc"]
    grids = sorted(
        {
            (r["plant"], r["solver"].get("horizon"), r["solver"].get("multiple"))
            for r in runs
            if r["solver"]
        }
    )
    solvers = sorted({str(r["solver"].get("solver")) for r in runs if r["solver"]})
    dt = results["conventions"]["dt"]
    grid = "; ".join(f"{p} N = {n}, h = {m} × {dt:g} s" for p, n, m in grids if n is not None)
    return [
        f"### NMPC beside the NIMC ({setting})",
        "",
        "Nonlinear MPC with the Table 4.1 plant as its prediction model, the same filter "
        "and target y_d; horizon, grid and weights by the fairness rule "
        f"(`NMPCWeights.rule`, `prediction_multiple`: {grid}), solver "
        f"{', '.join(solvers)}. Limit violation: how far a command left the input limits "
        "before the final clip. Failed solves apply the shifted plan and are recorded "
        "(`solver_ok`), never raised. Wall time per sample is the whole run's (plant "
        "integration included) over its samples.",
        "",
        *table,
    ]


def _variant_legend(names: tuple[str, ...]) -> list[str]:
    return [f"- {VARIANTS[n].label}: {VARIANTS[n].description}" for n in names] + [""]


def render_markdown(
    results: dict[str, Any],
    run_figures: dict[tuple[str, str], list[str]] | None = None,
    criterion_figures: dict[str, tuple[str, str]] | None = None,
    static: dict[str, str] | None = None,
    search: dict[str, Any] | None = None,
) -> str:
    """The report's Markdown from ``results`` (and the names of the figures written).

    Parameters
    ----------
    results : dict
        As :func:`build_results` returns it (or ``results.json`` loaded).
    run_figures : dict, optional
        (setting, table) -> figure file names (under ``figures/``).
    criterion_figures : dict, optional
        setting -> (caption, file name).
    static : dict, optional
        caption -> file name of the chapter-4 figures.
    search : dict, optional
        The settings search of :mod:`~nimc_toolbox.experiments.reproduction._magnitude_search`
        (its section is left out without it).

    Returns
    -------
    str
    """
    ix = Index(results)
    run_figures = run_figures or {}
    criterion_figures = criterion_figures or {}
    lines = _intro(results)
    tables = [t for t in TABLES if any(t in info["tables"] for info in results["plants"].values())]
    for setting in ix.settings:
        lines += [f"## {setting.capitalize()} setting", "", SETTING_TEXT[setting], ""]
        lines += identification_table(results, setting)
        for table in tables:
            if not any(r["setting"] == setting and r["table"] == table for r in results["runs"]):
                continue
            lines += [f"### Table {table}: {SITUATIONS[table]}", ""]
            lines += mse_table(results, setting, table)
            lines += step_table(results, setting, table)
            if table == "4.2":
                lines += transient_table(results, setting)
            for name in run_figures.get((setting, table), []):
                lines.append(f"![{setting} {table}](figures/{name})")
            if run_figures.get((setting, table)):
                lines.append("")
        lines += _nmpc_section(results, setting)
        abl = ablation_table(results, setting)
        if abl:
            lines += [
                f"### Ablations ({setting}): which mechanism of §3.8 does the work",
                "",
                "MSE, or when the run left its band:",
                "",
            ]
            lines += _variant_legend(ABLATION_VARIANTS) + abl
            lines += ["What acted in the full strategy:", ""]
            lines += ablation_events_table(results, setting)
        study = study_table(results, setting)
        if study:
            lines += [
                f"### The stability criterion ({setting}): Table 4.3",
                "",
                "Monitor-only columns: the unadapted loop's pcf, and when it first reaches "
                "1/K (when eq 3.33 would fail with that K). Then each reaction: MSE or when "
                "the run left its band, and when eq 3.33 first failed with the lowest a.",
                "",
            ]
            lines += _variant_legend(STUDY_CONDITIONS) + study
            if setting in criterion_figures:
                caption, name = criterion_figures[setting]
                lines += [f"{caption}:", "", f"![{caption}](figures/{name})", ""]
    lines += noise_section(results)
    lines += findings(results)
    lines += search_section(search)
    if static:
        lines += ["## Figures of chapter 4", ""]
        for title, name in static.items():
            lines += [f"{title}:", "", f"![{title}](figures/{name})", ""]
    return "\n".join(lines) + "\n"


def _criterion_row(rep: Reproduction, setting: str) -> tuple[str, str] | None:
    """The Table 4.3 row whose eq 3.33 (K = STUDY_K, no large-error RLS) acts best."""
    rows = [k for k in rep.variants if k[0] == setting and k[3] == "criterion_rls_K5"]

    def score(k):
        res = rep.variants[k].result
        fired = bool((res.signals["event_kind"] == 1).any())
        return (fired, not res.diverged)

    rows = [k for k in rows if score(k)[0]]
    if not rows:
        return None
    best = max(rows, key=score)
    return best[1], best[2]


def _write(rep: Reproduction, out: Path, figures: bool, command: str) -> dict[str, Path]:
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    results = build_results(rep, command)
    run_figs: dict[tuple[str, str], list[str]] = {}
    crit_figs: dict[str, tuple[str, str]] = {}
    static: dict[str, str] = {}
    if figures:
        # those a lane rendered already (:mod:`._lanes`) are written as they are
        static = static_figures(fig_dir, rep.identification, rep.figures)
        for run, fixed, name in run_figure_pairs(rep):
            png = rep.figures.get(name)  # rendered already by a lane (:mod:`._lanes`)
            if png is None:
                run_figure(run, fixed, fig_dir / name)
            else:
                (fig_dir / name).write_bytes(png)
            run_figs.setdefault((run.setting, run.scenario.table), []).append(name)
        for setting in {k[0] for k in rep.variants}:
            row = _criterion_row(rep, setting)
            if row is None:
                continue
            table, plant = row
            names = ("monitor", "a_only_K5", "criterion_rls_K5", "a_zero")
            runs = {
                v: rep.variants[setting, table, plant, v]
                for v in names
                if (setting, table, plant, v) in rep.variants
            }
            name = f"criterion_{setting}_{table.replace('.', '_')}_{plant}.png"
            criterion_figure(
                runs, {v: VARIANTS[v].label for v in runs}, (DEFAULT_K, STUDY_K), fig_dir / name
            )
            crit_figs[setting] = (f"Eq 3.33 at work: Table {table}, {plant}", name)
    md = render_markdown(results, run_figs, crit_figs, static, load_search())
    paths = {
        "markdown": out / "report.md",
        "html": out / "report.html",
        "json": out / "results.json",
    }
    paths["markdown"].write_text(md)
    paths["html"].write_text(markdown_to_html(md, out, "nimc_toolbox reproduction"))
    paths["json"].write_text(strict_json(results, indent=1))
    return paths
