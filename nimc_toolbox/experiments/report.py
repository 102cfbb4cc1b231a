"""Write the reproduction: report.md, report.html (figures embedded), results.json, PNGs."""

from __future__ import annotations

import base64
import html
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from .._files import (
    check_folder_destination,
    discard_stage,
    new_stage,
    publish_directory,
    strict_json,
)
from .._version import __version__
from ..filters import design_filter, filter_report
from ..fuzzy import Gaussian, plot_membership_functions
from ..plants import make_stepper, van_der_pol
from .builders import CONTROLLERS
from .reproduction import Reproduction
from .scenarios import SETTINGS, SITUATIONS, Scenario
from .specs import TABLES, plant_names, plant_spec

__all__ = ["write_report"]

LABELS = {
    "fuzzy": "fuzzy NIMC",
    "adaptive": "adaptive fuzzy NIMC",
    "exact": "exact-inverse NIMC",
    "pidflc": "PID-FLC",
    "pid": "PID",
}
SETTING_TEXT = {
    "dissertation": 'Dissertation setting: eq 3.26 (`formulation="dissertation"`) on the '
    'dissertation\'s discretisation of the plant (`integrator="seed"`, backward '
    "differences), the reproduction setting.",
    "realistic": "Realistic setting: the ZOH-robust formulation under a zero-order hold "
    "with cvodes.",
}


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if math.isnan(v):
            return "-"  # e.g. a step metric where the response never settled
        return "unstable" if not math.isfinite(v) else f"{v:.3g}"
    return str(v)


def _mse_cell(rep: Reproduction, setting: str, table: str, plant: str, ctrl: str) -> str:
    try:
        run = rep.get(setting, table, plant, ctrl)
    except KeyError:
        return "n/a"
    if run.result.diverged:
        return f"unstable at {run.result.t_diverged:.2f} s"
    return " / ".join(f"{m:.3g}" for m in run.mse)


def _seed_cell(value: Any) -> str:
    if isinstance(value, tuple):
        return " / ".join("-" if v is None else f"{v:g}" for v in value)
    return "unstable" if value is None else f"{value:g}"


def _figure(run_adaptive: Any, run_fixed: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig = run_adaptive.result.plot(show_a=True)
    q = run_adaptive.result.y.shape[1]
    for j in range(q):
        ax = fig.axes[2 * j]
        fixed = run_fixed.result
        ax.plot(fixed.t, fixed.y[:, j], ":", color="C3", label="non-adaptive y")
        ax.legend(loc="best", fontsize="x-small")
    fig.suptitle(
        f"{run_adaptive.setting}: {run_adaptive.scenario.name} (adaptive; dotted: non-adaptive)",
        fontsize="medium",
    )
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=70)
    plt.close(fig)


def _static_figures(fig_dir: Path) -> dict[str, str]:
    """Fig. 4.3 (filter), 4.4 (membership functions), 4.6-4.7 (Van der Pol)."""
    import matplotlib.pyplot as plt

    out = {}
    ax = filter_report(design_filter(1.5, 0.9, rule="dissertation"), 1.5, 0.9).plot()
    ax.set_title("Fig. 4.3: step response of 8.778/(s^2 + 5.33 s + 8.778)")
    ax.figure.savefig(fig_dir / "fig_4_3_filter.png", dpi=80)
    plt.close(ax.figure)
    out["Fig. 4.3: the filter's step response"] = "fig_4_3_filter.png"
    terms = {
        lab: Gaussian(c, 3.0)
        for lab, c in zip(["NB", "NS", "ZE", "PS", "PB"], [-6, -3, 0, 3, 6], strict=True)
    }
    ax = plot_membership_functions(
        terms,
        (-6, 6),
        xlabel="normalised domain",
        title="Fig. 4.4: membership functions (sigma = 3)",
    )
    ax.figure.savefig(fig_dir / "fig_4_4_membership.png", dpi=80)
    plt.close(ax.figure)
    out["Fig. 4.4: membership functions on [-6, 6]"] = "fig_4_4_membership.png"
    vdp = van_der_pol(a=1.0, b=1.0, c=1.0)
    Y, X = make_stepper(vdp, 0.01, "cvodes").run(np.zeros((3000, 1)), [0.0, 2.0])
    t = np.arange(3001) * 0.01
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    a1.plot(t, Y[:, 0])
    a1.set(xlabel="time (s)", ylabel="y", title="Fig. 4.6: Van der Pol oscillation")
    a2.plot(X[:, 0], X[:, 1])
    a2.set(xlabel="y", ylabel="y'", title="Fig. 4.7: phase plane")
    for ax in (a1, a2):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(fig_dir / "fig_4_6_4_7_van_der_pol.png", dpi=80)
    plt.close(fig)
    out["Fig. 4.6-4.7: Van der Pol oscillation and phase plane"] = "fig_4_6_4_7_van_der_pol.png"
    return out


def write_report(
    rep: Reproduction,
    out_dir: str | os.PathLike[str],
    *,
    figures: bool = True,
    command: str = "nimc reproduce",
) -> dict[str, Path]:
    """Write the report into the folder ``out_dir``, as a whole; returns its files by kind.

    The folder is written beside ``out_dir`` first and moved onto it only when every
    file is complete (:func:`~nimc_toolbox._files.publish_directory`): an error or Ctrl-C
    meanwhile leaves the previous report as it was. A folder with files the package
    did not write is refused before anything is written.
    """
    import matplotlib

    matplotlib.use("Agg")
    target = check_folder_destination(out_dir)
    stage = new_stage(target)
    try:
        paths = _write(rep, stage, figures, command)
        publish_directory(stage, target)
    except BaseException:
        discard_stage(stage)
        raise
    return {kind: target / path.relative_to(stage) for kind, path in paths.items()}


def _write(rep: Reproduction, out: Path, figures: bool, command: str) -> dict[str, Path]:
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    settings = sorted({r.setting for r in rep.runs}, key=list(SETTINGS).index)
    plants = [p for p in plant_names() if any(r.scenario.plant_name == p for r in rep.runs)]
    tables = [t for t in TABLES if any(r.scenario.table == t for r in rep.runs)]
    ctrls = [c for c in CONTROLLERS if any(r.controller == c for r in rep.runs)]
    static = _static_figures(fig_dir) if figures else {}
    lines = [
        "# nimc_toolbox: reproduction of chapter 4",
        "",
        f"Generated by `{command}` (nimc_toolbox {__version__}); {len(rep.runs)} runs in "
        f"{rep.seconds:.1f} s. Every run: Δt = 0.01 s, the plant's standard square-wave "
        "reference, the seed's filters (eq 4.3, §4.4). The controllers are designed on the "
        "Table 4.1 plant. MSE is the mean of (y − y_d)² per channel (robot: θ / r). "
        '"unstable at t": |y| left 1.5 (or the integrator failed) at t, for every controller '
        "alike. Numbers are in `results.json`.",
        "",
    ]
    for setting in settings:
        lines += [f"## {setting.capitalize()} setting", "", SETTING_TEXT[setting], ""]
        ident = {
            k.split("/")[1]: v for k, v in rep.identification.items() if k.startswith(setting + "/")
        }
        if ident:
            lines += [
                "Identification (one recipe for all plants, `IdentificationRecipe()`):",
                "",
                "| plant | samples | rules | relative fit RMS | cond(PᵀP) |",
                "| --- | ---: | --- | --- | --- |",
            ]
            for p in plants:
                if p in ident:
                    i = ident[p]
                    lines.append(
                        f"| {p} | {i['samples']} | {i['rules']} | "
                        f"{', '.join(f'{x:.2g}' for x in i['relative_fit_rms'])} | "
                        f"{', '.join(_fmt(c) for c in i['cond'])} |"
                    )
            lines.append("")
        for table in tables:
            lines += [
                f"### Table {table}: {SITUATIONS[table]}",
                "",
                "| plant | parameters | seed: non-adaptive | seed: adaptive | "
                + " | ".join(LABELS[c] for c in ctrls)
                + " |",
                "| --- | --- | --- | --- | " + " | ".join("---" for _ in ctrls) + " |",
            ]
            for p in plants:
                if table not in plant_spec(p).tables:
                    continue
                seed = plant_spec(p).printed_mse.get(table)
                printed = ["n/a", "n/a"] if seed is None else [_seed_cell(v) for v in seed]
                params = ", ".join(f"{k}={v:g}" for k, v in Scenario(p, table).parameters.items())
                cells = [_mse_cell(rep, setting, table, p, c) for c in ctrls]
                lines.append(
                    f"| {p} | {params} | {printed[0]} | {printed[1]} | " + " | ".join(cells) + " |"
                )
            lines += [
                "",
                "Settling time (s) / overshoot (%) / RMS input on the first step:",
                "",
                "| plant | " + " | ".join(LABELS[c] for c in ctrls) + " |",
                "| --- | " + " | ".join("---" for _ in ctrls) + " |",
            ]
            for p in plants:
                cells = []
                for c in ctrls:
                    try:
                        run = rep.get(setting, table, p, c)
                    except KeyError:
                        cells.append("n/a")
                        continue
                    if run.result.diverged:
                        cells.append("unstable")
                        continue
                    m = next(iter(run.result.metrics().values()))
                    cells.append(
                        f"{_fmt(m['settling_time'])} / {_fmt(m['overshoot'])} / "
                        f"{_fmt(m['effort_rms'])}"
                    )
                lines.append(f"| {p} | " + " | ".join(cells) + " |")
            lines.append("")
            if table == "4.2" and "fuzzy" in ctrls:
                lines += [
                    "§4.5.2 transient deviation of y from y_d (percent of the reference "
                    "amplitude), non-adaptive fuzzy NIMC:",
                    "",
                    "| plant | seed | ours | ours, adaptive |",
                    "| --- | ---: | ---: | ---: |",
                ]
                for p in plants:
                    if table not in plant_spec(p).tables:
                        continue
                    fx = rep.get(setting, table, p, "fuzzy")
                    ad = rep.get(setting, table, p, "adaptive") if "adaptive" in ctrls else None
                    dev_fx = None if fx.result.diverged else fx.transient_percent
                    dev_ad = None if ad is None or ad.result.diverged else ad.transient_percent
                    printed = plant_spec(p).printed_transient
                    lines.append(f"| {p} | {_fmt(printed)} | {_fmt(dev_fx)} | {_fmt(dev_ad)} |")
                lines.append("")
            if figures and {"fuzzy", "adaptive"} <= set(ctrls):
                for p in plants:
                    if table not in plant_spec(p).tables:
                        continue
                    name = f"{setting}_{table.replace('.', '_')}_{p}.png"
                    _figure(
                        rep.get(setting, table, p, "adaptive"),
                        rep.get(setting, table, p, "fuzzy"),
                        fig_dir / name,
                    )
                    lines.append(f"![{setting} {table} {p}](figures/{name})")
                lines.append("")
    lines += _findings(rep, settings, plants)
    if static:
        lines += ["## Figures of chapter 4", ""]
        for title, name in static.items():
            lines += [f"{title}:", "", f"![{title}](figures/{name})", ""]
    md = "\n".join(lines) + "\n"
    paths = {
        "markdown": out / "report.md",
        "html": out / "report.html",
        "json": out / "results.json",
    }
    paths["markdown"].write_text(md)
    paths["html"].write_text(_html(md, out))
    results = {
        "version": __version__,
        "command": command,
        "seconds": rep.seconds,
        "identification": rep.identification,
        "seed_values": {
            f"{t}/{p}": v for p in plants for t, v in plant_spec(p).printed_mse.items()
        },
        "runs": [r.summary() for r in rep.runs],
    }
    paths["json"].write_text(strict_json(results, indent=1))
    return paths


def _findings(rep: Reproduction, settings: list[str], plants: list[str]) -> list[str]:
    """Plain statements of where the runs agree or disagree with the dissertation."""
    lines = ["## What the runs show", ""]

    def run(setting: str, table: str, p: str, c: str) -> Any:
        try:
            return rep.get(setting, table, p, c)
        except KeyError:
            return None

    for setting in settings:
        for p in plants:
            fx2, ad2 = run(setting, "4.2", p, "fuzzy"), run(setting, "4.2", p, "adaptive")
            if fx2 is not None and fx2.result.diverged:
                lines.append(
                    f"- {setting}, Table 4.2, {p}: the dissertation reports the "
                    "non-adaptive loop stable with a larger error; here it is "
                    f"{_mse_cell(rep, setting, '4.2', p, 'fuzzy')}."
                )
            if (
                fx2 is not None
                and ad2 is not None
                and (
                    ad2.result.diverged
                    or (not fx2.result.diverged and max(ad2.result.mse) >= max(fx2.result.mse))
                )
            ):
                lines.append(
                    f"- {setting}, Table 4.2, {p}: adaptive is not better than "
                    f"non-adaptive ({_mse_cell(rep, setting, '4.2', p, 'adaptive')} vs "
                    f"{_mse_cell(rep, setting, '4.2', p, 'fuzzy')})."
                )
            fx3, ad3 = run(setting, "4.3", p, "fuzzy"), run(setting, "4.3", p, "adaptive")
            if (
                fx3 is not None
                and ad3 is not None
                and not (fx3.result.diverged and not ad3.result.diverged)
            ):
                lines.append(
                    f"- {setting}, Table 4.3, {p}: the dissertation says non-adaptive "
                    "unstable, adaptive bounded; measured non-adaptive "
                    f"{_mse_cell(rep, setting, '4.3', p, 'fuzzy')}, adaptive "
                    f"{_mse_cell(rep, setting, '4.3', p, 'adaptive')}."
                )
        exact = [run(setting, "4.3", p, "exact") for p in plants]
        lost = [e.scenario.plant_name for e in exact if e is not None and e.result.diverged]
        if any(e is not None for e in exact):
            if lost:
                lines.append(
                    f"- {setting}: the exact inverse of the Table 4.1 plant also "
                    f"loses Table 4.3's {', '.join(lost)}; there the mismatch alone "
                    "destabilises the loop."
                )
            else:
                lines.append(
                    f"- {setting}: the exact inverse of the Table 4.1 plant keeps every "
                    "Table 4.3 loop stable, so the instabilities of the fuzzy loop come "
                    "from the fuzzy controller: the plant needs far more (or less) input "
                    "than the model gives, d grows, and the features the controller is "
                    "asked at leave the region it was trained on, where the FBF output "
                    "is flat."
                )
    if len(lines) == 2:
        lines.append("- Every Table 4.2 and 4.3 row behaves as the dissertation says.")
    lines += [
        "- Where an adaptive Table 4.3 run survives, the on-line RLS started by the large-error "
        "criterion saved it (see the `stability_events` / `large_error_events` counts in "
        "`results.json`); reducing `a` alone does not (tested in "
        "`tests/controllers/test_fuzzy_nimc.py`).",
        "",
    ]
    return lines


def _html(md: str, base: Path) -> str:
    """A small Markdown-to-HTML conversion (headings, tables, images, lists, paragraphs)."""
    body: list[str] = []
    rows: list[str] = []

    def flush_table() -> None:
        if rows:
            cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]
            head, data = cells[0], cells[2:]
            body.append(
                "<table><tr>"
                + "".join(f"<th>{_inline(c)}</th>" for c in head)
                + "</tr>"
                + "".join(
                    "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in data
                )
                + "</table>"
            )
            rows.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            rows.append(line)
            continue
        flush_table()
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line[level:].strip())}</h{level}>")
        elif m := re.match(r"!\[(.*)\]\((.*)\)", line):
            data = base64.b64encode((base / m[2]).read_bytes()).decode()
            body.append(
                f'<p><img alt="{html.escape(m[1])}" src="data:image/png;base64,{data}"></p>'
            )
        elif line.startswith("- "):
            body.append(f"<ul><li>{_inline(line[2:])}</li></ul>")
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    flush_table()
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:"
        "collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 6px;font-size:90%}"
        "img{max-width:100%}"
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>nimc_toolbox reproduction"
        f"</title><style>{style}</style></head><body>{''.join(body)}</body></html>"
    )


def _inline(text: str) -> str:
    text = html.escape(text)
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
