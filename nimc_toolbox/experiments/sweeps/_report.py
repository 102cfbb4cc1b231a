"""A sweep's report: report.md and report.html beside the data, every sentence computed.

Nothing in the report is written by hand: each count, range and comparison is read
off the result table (:func:`findings` returns them as data, :func:`report_markdown`
as text).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt
import numpy as np

from ..._files import write_text_atomic
from ...references import StandardReference
from ...simulation import BOUND_SPANS
from .._reporting import markdown_to_html
from ._plots import plot_sweep, table_marks
from ._stability import stable_mask

if TYPE_CHECKING:
    from ._sweep import SweepResult

__all__ = [
    "controller_summary",
    "findings",
    "report_markdown",
    "stable_ranges",
    "write_sweep_report",
]


def _g(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def _bound_text(bound: float | None) -> str:
    """The stop rule of a sweep's runs, as its report states it."""
    if bound is None:
        return f"an output goes {BOUND_SPANS:g} spans of its operating range beyond it"
    return f"|y| > {bound:g}"


def controller_summary(result: SweepResult, output: str | None = None) -> list[dict[str, Any]]:
    """Per controller: counts of stable, diverged and failed runs and medians of the stable.

    Returns
    -------
    list of dict
        ``controller``, ``runs``, ``stable`` (a bounded verdict), ``tracking`` (of
        those, the ones whose verdict is tracking: not stuck, inaccurate or saturated),
        ``diverged``,
        ``unbounded`` (ran to the end but left the operating region or grew), ``failed``,
        ``mse_median``,
        ``mse_worst`` (stable runs), ``t_diverged_median``, ``u_peak_median``,
        ``chatter_median`` (stable runs, first input), ``outside_input`` (stable runs
        whose input left the plant's ``input_range``, any input), ``outside_share_max``
        (the largest share of samples outside it, NaN if none), ``seconds_total``; for a
        controller with a solver (the NMPC) ``solver_failures`` (over all its runs),
        ``solve_time_median`` (median of the runs' medians) and ``solve_time_max``
        (the largest), NaN otherwise.
    """
    output = output or result.outputs[0]
    inp = result.inputs[0]
    out = []
    t = result.table
    for name in result.controllers:
        sub = t[t["controller"] == name]
        ok = stable_mask(sub)
        good = sub[ok]

        def med(col: str, frame: Any = good) -> float:
            v = frame[col].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            return float(np.median(v)) if v.size else math.nan

        out.append(
            {
                "controller": name,
                "runs": len(sub),
                "stable": int(ok.sum()),
                "tracking": int((good["verdict"] == "tracking").sum()) if "verdict" in good else 0,
                "diverged": int(sub["diverged"].sum()),
                "unbounded": int((~ok & ~sub["diverged"] & ~sub["failed"]).sum()),
                "failed": int(sub["failed"].sum()),
                "mse_median": med(f"mse_{output}"),
                "mse_worst": float(good[f"mse_{output}"].max()) if len(good) else math.nan,
                "t_diverged_median": med("t_diverged", sub[sub["diverged"]]),
                "u_peak_median": med(f"u_peak_{inp}"),
                "chatter_median": med(f"chatter_{inp}"),
                **_outside_summary(good, result.inputs),
                "seconds_total": float(sub["seconds"].sum()),
                **_solver_summary(sub),
            }
        )
    return out


def _outside_summary(good: Any, inputs: Sequence[str]) -> dict[str, float]:
    cols = [f"outside_range_{i}" for i in inputs if f"outside_range_{i}" in good.columns]
    if not cols or not len(good):
        return {"outside_input": 0, "outside_share_max": math.nan}
    share = np.nan_to_num(good[cols].to_numpy(dtype=float), nan=0.0).max(axis=1)
    left = share > 0
    return {
        "outside_input": int(left.sum()),
        "outside_share_max": float(share.max()) if left.any() else math.nan,
    }


def _solver_summary(sub: Any) -> dict[str, float]:
    if "solve_time_median" not in sub.columns:
        return dict.fromkeys(("solver_failures", "solve_time_median", "solve_time_max"), math.nan)
    med = sub["solve_time_median"].to_numpy(dtype=float)
    top = sub["solve_time_max"].to_numpy(dtype=float)
    fails = sub["solver_failures"].to_numpy(dtype=float)
    if not np.isfinite(med).any():
        return dict.fromkeys(("solver_failures", "solve_time_median", "solve_time_max"), math.nan)
    return {
        "solver_failures": float(np.nansum(fails)),
        "solve_time_median": float(np.nanmedian(med)),
        "solve_time_max": float(np.nanmax(top)),
    }


def _runs(values: list[float], flags: list[bool]) -> str:
    """The stretches of ``values`` where ``flags`` holds, as text ("all", "none", a-b)."""
    if all(flags):
        return "all"
    if not any(flags):
        return "none"
    parts, start = [], None
    for i, f in enumerate([*flags, False]):
        if f and start is None:
            start = i
        elif not f and start is not None:
            a, b = values[start], values[i - 1]
            parts.append(f"{a:.3g}" if a == b else f"{a:.3g}–{b:.3g}")
            start = None
    return ", ".join(parts)


def stable_ranges(result: SweepResult) -> dict[float, dict[str, str]] | None:
    """For a two-parameter grid: at each value of the first, where each controller is stable.

    Returns
    -------
    dict or None
        First parameter's value -> controller -> the stretches of the second
        parameter's grid values with stable runs ("all", "none" or "a–b, c–d");
        None unless the sweep is a grid of exactly two parameters.
    """
    if result.grid is None or len(result.parameters) != 2:
        return None
    x, y = result.parameters
    t = result.table
    ys = sorted(result.grid[y])
    out: dict[float, dict[str, str]] = {}
    for xv in sorted(result.grid[x]):
        row = {}
        for name in result.controllers:
            sub = t[(t[x] == xv) & (t["controller"] == name)]
            ok = dict(zip(sub[y].tolist(), stable_mask(sub).tolist(), strict=True))
            row[name] = _runs(ys, [bool(ok.get(v, False)) for v in ys])
        out[xv] = row
    return out


def _dominance(result: SweepResult) -> dict[tuple[str, str], int]:
    """(a, b) -> points where a is stable and b is not."""
    t = result.table
    ok = {}
    for name in result.controllers:
        sub = t[t["controller"] == name]
        ok[name] = dict(zip(sub["point"].tolist(), stable_mask(sub).tolist(), strict=True))
    return {
        (a, b): sum(1 for p, s in ok[a].items() if s and not ok[b].get(p, False))
        for a in result.controllers
        for b in result.controllers
        if a != b
    }


def _table_points(result: SweepResult) -> list[dict[str, Any]]:
    """Each dissertation table on the plane: its nearest swept point's runs."""
    marks = table_marks(result)
    if not marks:
        return []
    t = result.table
    pts = t.drop_duplicates("point")
    out = []
    for table, values in marks.items():
        scale = []  # distance in decades on positive axes, in axis spans otherwise
        for a, v in zip(result.parameters, values, strict=True):
            col = pts[a].to_numpy(dtype=float)
            if v > 0 and np.all(col > 0):
                scale.append(np.log10(col) - math.log10(v))
            else:
                scale.append((col - v) / (np.ptp(col) or 1.0))
        dist = np.sqrt(np.sum(np.square(scale), axis=0))
        k = int(np.argmin(dist))
        p = int(pts["point"].iloc[k])
        rows = t[t["point"] == p]
        out.append(
            {
                "table": table,
                "at": dict(zip(result.parameters, values, strict=True)),
                "nearest": {a: float(pts[a].iloc[k]) for a in result.parameters},
                "runs": {r["controller"]: r for r in rows.to_dict("records")},
            }
        )
    return out


def findings(result: SweepResult) -> dict[str, Any]:
    """Everything the report says, as data: summary, stable ranges, comparisons, tables."""
    return {
        "summary": controller_summary(result),
        "stable_ranges": stable_ranges(result),
        "dominance": _dominance(result),
        "tables": _table_points(result),
    }


def _reference_name(reference: Any, unit: str) -> str:
    if isinstance(reference, str):
        return reference
    if isinstance(reference, StandardReference):
        return f"{reference.name}, period {reference.period:g} {unit}"
    return "custom"


def _run_text(r: dict[str, Any], output: str, unit: str) -> str:
    if r["failed"]:
        return "failed"
    if r["diverged"]:
        return f"diverged at {r['t_diverged']:.3g} {unit}"
    return f"MSE {r[f'mse_{output}']:.2g}"


def report_markdown(result: SweepResult, figure: str | None = None) -> str:
    """The report as Markdown (``figure``: the map's file name beside it)."""
    f = findings(result)
    s = result.settings
    output = result.outputs[0]
    n_points = int(result.table["point"].nunique())
    axes = ", ".join(result.parameters)
    kind = (
        f"a {' x '.join(str(len(result.grid[p])) for p in result.parameters)} grid"
        if result.grid is not None
        else f"{n_points} sampled points"
    )
    fixed = {k: v for k, v in result.nominal.items() if k not in result.parameters}
    n_failed = int(result.table["failed"].sum())
    lines = [
        f"# Robustness map: {result.plant}",
        "",
        *(
            [
                f"**{n_failed} of {len(result.table)} runs raised instead of running** "
                "(their causes under Failed runs): the counts below cover only the runs "
                "that ran.",
                "",
            ]
            if n_failed
            else []
        ),
        f"{n_points} points of ({axes}) on {kind}, x {len(result.controllers)} controllers "
        f"= {len(result.table)} runs; {result.ran} ran in this call and {result.reused} were "
        f"taken from earlier parts; the runs took {result.seconds:.1f} s wall time on "
        f"{result.workers} worker(s) ({result.table['seconds'].sum():.1f} s of run time).",
        "",
        f"Every run: reference `{_reference_name(s.reference, result.time_unit)}`, "
        f"dt = {s.dt:g} {result.time_unit} over {s.t_final:g} {result.time_unit}, integrator "
        f"`{s.integrator}`, diverged when {_bound_text(s.bound)}; the other parameters at "
        "their nominal values "
        f"({', '.join(f'{k} = {v:g}' for k, v in fixed.items()) or 'none'}).",
        "",
    ]
    if figure:
        lines += [f"![log10 MSE of {output} per controller]({figure})", ""]
    lines += [
        "## Stability",
        "",
        f"| controller | stable | of which tracking | diverged | unbounded | failed | "
        f"median MSE ({output}) | "
        f"worst stable MSE | median time to diverge ({result.time_unit}) | median peak input | "
        "median chatter |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in f["summary"]:
        lines.append(
            f"| {r['controller']} | {r['stable']}/{r['runs']} | {r['tracking']} | {r['diverged']} "
            f"| {r['unbounded']} | {r['failed']} "
            f"| {_g(r['mse_median'])} | {_g(r['mse_worst'])} | {_g(r['t_diverged_median'])} "
            f"| {_g(r['u_peak_median'])} | {_g(r['chatter_median'])} |"
        )
    lines.append("")
    solved = [r for r in f["summary"] if math.isfinite(r["solve_time_median"])]
    for r in solved:
        lines.append(
            f"- {r['controller']}: {r['solver_failures']:.0f} failed solves over its "
            f"{r['runs']} runs (each recorded, none raised); solve time per sample: median "
            f"of the runs' medians {1e3 * r['solve_time_median']:.2f} ms, largest "
            f"{1e3 * r['solve_time_max']:.1f} ms."
        )
    if solved:
        lines.append("")
    t = result.table
    if "unaware" in t.columns and t["unaware"].fillna(False).astype(bool).any():
        for name in result.controllers:
            n = int(t.loc[t["controller"] == name, "unaware"].fillna(False).astype(bool).sum())
            if n:
                lines.append(
                    f"- {name}: {n} runs through the noisy or quantised sensor without "
                    "noise_sd (the sensor axis changes the measurement only); "
                    "NIMC(..., noise_sd=...) (`nimc sweep --noise-sd SD`) sets its "
                    "estimator, inner loop and dead zones for the noise."
                )
        lines.append("")
    outside = [r for r in f["summary"] if r["outside_input"]]
    for r in outside:
        lines.append(
            f"- {r['controller']}: {r['outside_input']} of its {r['stable']} stable runs "
            f"commanded an input outside the plant's input_range (at up to "
            f"{r['outside_share_max']:.1%} of the samples): the plant was given inputs its "
            "actuator cannot give; give the controller a u_limit."
        )
    if outside:
        lines.append("")
    if f["stable_ranges"] is not None:
        x, y = result.parameters
        lines += [
            f"## Where each controller is stable: the {y} values with stable runs, per {x}",
            "",
            f"| {x} | " + " | ".join(result.controllers) + " |",
            "| ---: | " + " | ".join("---" for _ in result.controllers) + " |",
        ]
        for xv, row in f["stable_ranges"].items():
            lines.append(f"| {xv:.3g} | " + " | ".join(row[c] for c in result.controllers) + " |")
        lines.append("")
    if len(result.controllers) > 1:
        lines += ["## Compared", ""]
        for (a, b), n in f["dominance"].items():
            if n:
                lines.append(f"- {a} is stable at {n} of {n_points} points where {b} is not.")
        if not any(f["dominance"].values()):
            if any(r["stable"] for r in f["summary"]):
                lines.append("- Every controller is stable at the same points.")
            else:
                lines.append("- No controller is stable at any point.")
        lines.append("")
    if f["tables"]:
        lines += [
            "## The dissertation's tables on this map",
            "",
            "| table | point | nearest swept point | " + " | ".join(result.controllers) + " |",
            "| --- | --- | --- | " + " | ".join("---" for _ in result.controllers) + " |",
        ]
        for tp in f["tables"]:
            at = ", ".join(f"{k} = {v:g}" for k, v in tp["at"].items())
            near = ", ".join(f"{k} = {v:.3g}" for k, v in tp["nearest"].items())
            cells = [_run_text(tp["runs"][c], output, result.time_unit) for c in result.controllers]
            lines.append(f"| {tp['table']} | {at} | {near} | " + " | ".join(cells) + " |")
        lines.append("")
    causes = result.table.loc[result.table["failed"], "cause"].value_counts()
    if len(causes):
        lines += ["## Failed runs", ""]
        lines += [f"- {n} x {c}" for c, n in causes.items()]
        lines.append("")
    return "\n".join(lines)


def write_sweep_report(
    result: SweepResult, folder: Path, *, figures: bool = True
) -> dict[str, Path]:
    """Write ``map.png`` (with ``figures``), ``report.md`` and ``report.html`` into ``folder``.

    Returns
    -------
    dict of str to pathlib.Path
        ``"map"`` (with figures), ``"report"``, ``"html"``.
    """
    folder = Path(folder)
    paths: dict[str, Path] = {}
    figure = None
    if figures:
        paths["map"] = folder / "map.png"
        fig = plot_sweep(result, path=paths["map"])
        plt.close(fig)
        figure = paths["map"].name
    md = report_markdown(result, figure)
    paths["report"] = write_text_atomic(folder / "report.md", md + "\n", overwrite=True)
    paths["html"] = write_text_atomic(
        folder / "report.html", markdown_to_html(md, folder, "nimc_toolbox sweep"), overwrite=True
    )
    return paths
