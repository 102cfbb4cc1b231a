"""The report's tables, rendered from the ``results.json`` content alone.

Every function takes the results mapping
:func:`~nimc_toolbox.experiments.reproduction._report.build_results`
returns (and ``results.json`` holds), so the tables can be regenerated from the file:
:func:`readme_table` renders the README's summary table that way
(``readme_table(json.load(open("nimc_results/results.json")))``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ._ablations import ABLATION_TABLES, ABLATION_VARIANTS, STUDY_CONDITIONS, VARIANTS
from ._outcome import run_outcome

__all__ = [
    "LABELS",
    "Index",
    "ablation_events_table",
    "ablation_table",
    "fmt",
    "identification_table",
    "mse_cell",
    "mse_table",
    "nmpc_table",
    "readme_table",
    "step_table",
    "study_table",
    "transient_table",
]

LABELS = {
    "fuzzy": "fuzzy NIMC",
    "adaptive": "adaptive fuzzy NIMC",
    "exact": "exact-inverse NIMC",
    "pidflc": "PID-FLC",
    "pid": "PID",
    "nmpc": "NMPC",
}
KIND_TEXT = {"stability": "eq 3.33", "large_error": "large error", "episode_end": "episode end"}

Summary = Mapping[str, Any]


def fmt(v: Any) -> str:
    """A number with 3 significant digits; '-' for None/NaN, 'unstable' for inf.

    Parameters
    ----------
    v : object

    Returns
    -------
    str
    """
    if v is None:
        return "-"
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        return "unstable" if not math.isfinite(v) else f"{v:.3g}"
    return str(v)


def mse_cell(s: Summary | None) -> str:
    """'n/a' (not run), 'unstable at t s', or the MSE per channel joined by ' / '.

    A run lost by its verdict alone (inside the band) gets its MSE and the verdict:
    ``"0.216 (growing)"``.

    Parameters
    ----------
    s : mapping or None
        A run's summary (an entry of ``results.json``).

    Returns
    -------
    str
    """
    if s is None:
        return "n/a"
    if s["diverged"]:
        return f"unstable at {s['t_diverged']:.2f} s"
    cell = " / ".join(f"{m:.3g}" for m in s["mse"])
    if run_outcome(s) == "unstable":
        cell += f" ({s['verdict']['kind']})"
    return cell


def _t(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f} s"


class Index:
    """Look-ups into a results mapping by (setting, table, plant, controller or variant)."""

    def __init__(self, results: Mapping[str, Any]) -> None:
        self.results = results
        self.runs = {
            (r["setting"], r["table"], r["plant"], r["controller"]): r for r in results["runs"]
        }
        self.variants = {
            (r["setting"], r["table"], r["plant"], r["variant"]): r for r in results["variants"]
        }
        self.plants = list(results["plants"])
        order = ["dissertation", "realistic"]
        found = {r["setting"] for r in results["runs"]} | {
            r["setting"] for r in results["variants"]
        }
        self.settings = [s for s in order if s in found]
        self.controllers = [c for c in LABELS if any(r["controller"] == c for r in results["runs"])]

    def controllers_in(self, setting: str) -> list[str]:
        """The main controllers with a run in ``setting``, in the tables' order."""
        return [
            c
            for c in self.controllers
            if any(r["controller"] == c and r["setting"] == setting for r in self.results["runs"])
        ]

    def run(self, setting: str, table: str, plant: str, ctrl: str) -> Summary | None:
        """The main run's summary, or None."""
        return self.runs.get((setting, table, plant, ctrl))

    def variant(self, setting: str, table: str, plant: str, name: str) -> Summary | None:
        """A variant's summary, or None."""
        return self.variants.get((setting, table, plant, name))

    def rows(self, setting: str, tables: tuple[str, ...], names: tuple[str, ...]) -> list[tuple]:
        """(table, plant) rows of ``tables`` that have a run of any of ``names``."""
        return [
            (t, p)
            for t in tables
            for p in self.plants
            if any(self.variant(setting, t, p, n) is not None for n in names)
        ]


def identification_table(results: Mapping[str, Any], setting: str) -> list[str]:
    """Samples, rules, fit and conditioning of each identified inverse.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.
    setting : str

    Returns
    -------
    list of str
        Markdown lines (empty when there is nothing to show).
    """
    ident = {
        k.split("/")[1]: v
        for k, v in results["identification"].items()
        if k.startswith(setting + "/")
    }
    if not ident:
        return []
    lines = [
        "Identification (one recipe for all plants, `IdentificationRecipe()`):",
        "",
        "| plant | samples | rules | relative fit RMS | cond(PᵀP) |",
        "| --- | ---: | --- | --- | --- |",
    ]
    for p in results["plants"]:
        if p in ident:
            i = ident[p]
            lines.append(
                f"| {p} | {i['samples']} | {i['rules']} | "
                f"{', '.join(f'{x:.2g}' for x in i['relative_fit_rms'])} | "
                f"{', '.join(fmt(c) for c in i['cond'])} |"
            )
    return [*lines, ""]


def _seed_cell(value: Any) -> str:
    if isinstance(value, list | tuple):
        return " / ".join("-" if v is None else f"{v:g}" for v in value)
    return "unstable" if value is None else f"{value:g}"


def mse_table(results: Mapping[str, Any], setting: str, table: str) -> list[str]:
    """One row per plant: parameters, the seed's printed MSE, each controller's MSE.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.
    setting : str
    table : str

    Returns
    -------
    list of str
        Markdown lines (empty when there is nothing to show).
    """
    ix = Index(results)
    ctrls = ix.controllers_in(setting)
    lines = [
        "| plant | parameters | seed: non-adaptive | seed: adaptive | "
        + " | ".join(LABELS[c] for c in ctrls)
        + " |",
        "| --- | --- | --- | --- | " + " | ".join("---" for _ in ctrls) + " |",
    ]
    for p, info in results["plants"].items():
        if table not in info["tables"]:
            continue
        seed = info["printed_mse"].get(table)
        printed = ["n/a", "n/a"] if seed is None else [_seed_cell(v) for v in seed]
        params = ", ".join(f"{k}={v:g}" for k, v in info["parameters"][table].items())
        cells = [mse_cell(ix.run(setting, table, p, c)) for c in ctrls]
        lines.append(
            f"| {p} | {params} | {printed[0]} | {printed[1]} | " + " | ".join(cells) + " |"
        )
    return [*lines, ""]


def step_table(results: Mapping[str, Any], setting: str, table: str) -> list[str]:
    """Settling time, overshoot and RMS input on the first step, per plant and controller.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.
    setting : str
    table : str

    Returns
    -------
    list of str
        Markdown lines (empty when there is nothing to show).
    """
    ix = Index(results)
    ctrls = ix.controllers_in(setting)
    lines = [
        "Settling time (s) / overshoot (%) / RMS input on the first step (first channel):",
        "",
        "| plant | " + " | ".join(LABELS[c] for c in ctrls) + " |",
        "| --- | " + " | ".join("---" for _ in ctrls) + " |",
    ]
    for p, info in results["plants"].items():
        if table not in info["tables"]:
            continue
        cells = []
        for c in ctrls:
            s = ix.run(setting, table, p, c)
            if s is None:
                cells.append("n/a")
            elif s["diverged"]:
                cells.append("unstable")
            else:
                m = next(iter(s["metrics"].values()))
                cells.append(
                    f"{fmt(m['settling_time'])} / {fmt(m['overshoot'])} / {fmt(m['effort_rms'])}"
                )
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def transient_table(results: Mapping[str, Any], setting: str) -> list[str]:
    """§4.5.2's transient deviation of the Table 4.2 runs, printed and measured.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.
    setting : str

    Returns
    -------
    list of str
        Markdown lines (empty when there is nothing to show).
    """
    ix = Index(results)
    if "fuzzy" not in ix.controllers:
        return []
    lines = [
        "§4.5.2 transient deviation of y from y_d (percent of the reference amplitude):",
        "",
        "| plant | seed | fuzzy NIMC | adaptive fuzzy NIMC |",
        "| --- | ---: | ---: | ---: |",
    ]
    for p, info in results["plants"].items():
        if "4.2" not in info["tables"]:
            continue
        fx, ad = ix.run(setting, "4.2", p, "fuzzy"), ix.run(setting, "4.2", p, "adaptive")
        lines.append(
            f"| {p} | {fmt(info['printed_transient'])} | "
            f"{fmt(fx['transient_percent']) if fx else 'n/a'} | "
            f"{fmt(ad['transient_percent']) if ad else 'n/a'} |"
        )
    return [*lines, ""]


def ablation_table(results: Mapping[str, Any], setting: str) -> list[str]:
    """MSE (or when unstable) of every ablation variant, one row per Table 4.2/4.3 plant.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.
    setting : str

    Returns
    -------
    list of str
        Markdown lines (empty when there is nothing to show).
    """
    ix = Index(results)
    rows = ix.rows(setting, ABLATION_TABLES, ABLATION_VARIANTS)
    if not rows:
        return []
    lines = [
        "| table | plant | " + " | ".join(VARIANTS[v].label for v in ABLATION_VARIANTS) + " |",
        "| --- | --- | " + " | ".join("---" for _ in ABLATION_VARIANTS) + " |",
    ]
    for t, p in rows:
        cells = [mse_cell(ix.variant(setting, t, p, v)) for v in ABLATION_VARIANTS]
        lines.append(f"| {t} | {p} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _channels(values: list[Any], spec: str = ".3g") -> str:
    return " / ".join("-" if v is None else format(v, spec) for v in values)


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{1e3 * v:.2f}"


def nmpc_table(results: Mapping[str, Any], setting: str) -> list[str]:
    """Every NMPC run of ``setting``: tracking, effort, limits, solver and compute per sample.

    One row per (table, plant) with an NMPC run: its MSE beside the exact-inverse and
    the adaptive fuzzy NIMC's, what its input did (peak, RMS, total variation,
    chatter, per input), the largest limit violation of its commands before the final
    clip, its failed solves (each one recorded, none raised), its solve time per sample
    (median / max), its whole step per sample (median), the time it took to build its
    problem, and the wall time per sample of the NMPC and the exact-inverse NIMC runs
    (plant integration included in both, the NMPC's build too).

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.
    setting : str

    Returns
    -------
    list of str
        Markdown lines (empty when ``setting`` has no NMPC run).
    """
    ix = Index(results)
    rows = [
        (t, p)
        for t in ("4.1", "4.2", "4.3")
        for p in ix.plants
        if ix.run(setting, t, p, "nmpc") is not None
    ]
    if not rows:
        return []
    lines = [
        "| table | plant | NMPC | exact-inverse NIMC | adaptive fuzzy NIMC | u peak | u rms | "
        "u TV | chatter | limit violation | solver failures | solve median / max (ms) | "
        "step median (ms) | build (s) | wall per sample, NMPC / exact NIMC (ms) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | ---: | ---: | --- | ---: | ---: "
        "| --- |",
    ]
    for t, p in rows:
        s = ix.run(setting, t, p, "nmpc")
        exact, adaptive = ix.run(setting, t, p, "exact"), ix.run(setting, t, p, "adaptive")
        m = list(s["metrics"].values())
        solver = s["solver"] or {}
        fails = solver.get("failures")
        if fails:
            first = solver["failure_events"][0]
            fails = f"{fails} (first at {first['t']:.2f} s, {first['status']})"
        wall = (
            _ms(s["seconds_per_sample"])
            + " / "
            + ("n/a" if exact is None else _ms(exact["seconds_per_sample"]))
        )
        lines.append(
            f"| {t} | {p} | {mse_cell(s)} | {mse_cell(exact)} | {mse_cell(adaptive)} | "
            f"{_channels([c['u_peak'] for c in m])} | {_channels([c['u_rms'] for c in m])} | "
            f"{_channels([c['u_tv'] for c in m])} | "
            f"{_channels([c['chatter'] for c in m], '.3f')} | "
            f"{fmt(solver.get('violation_max'))} | {fmt(fails)} | "
            f"{_ms(solver.get('solve_time_median'))} / {_ms(solver.get('solve_time_max'))} | "
            f"{_ms(solver.get('step_time_median'))} | {fmt(solver.get('build_time'))} | {wall} |"
        )
    return [*lines, ""]


def _first_event(s: Summary) -> str:
    first = s["first_event"]
    return "-" if first is None else f"{KIND_TEXT[first['kind']]} at {first['t']:.2f} s"


def ablation_events_table(results: Mapping[str, Any], setting: str) -> list[str]:
    """What acted in the full strategy: first event, counts, lowest a, largest pcf.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.
    setting : str

    Returns
    -------
    list of str
        Markdown lines (empty when there is nothing to show).
    """
    ix = Index(results)
    rows = ix.rows(setting, ABLATION_TABLES, ("full",))
    if not rows:
        return []
    lines = [
        "| table | plant | first event | large-error episodes | eq 3.33 failures | min a | "
        "max pcf (at) | a only: eq 3.33 failures, min a |",
        "| --- | --- | --- | ---: | ---: | ---: | --- | --- |",
    ]
    for t, p in rows:
        s = ix.variant(setting, t, p, "full")
        ao = ix.variant(setting, t, p, "a_only")
        a_only = "n/a" if ao is None else f"{ao['events']['stability']}, {ao['a_min']:.3f}"
        lines.append(
            f"| {t} | {p} | {_first_event(s)} | {s['events']['large_error']} | "
            f"{s['events']['stability']} | {s['a_min']:.3f} | "
            f"{fmt(s['pcf_max'])} ({_t(s['pcf_max_t'])}) | {a_only} |"
        )
    return [*lines, ""]


def _study_cell(s: Summary | None) -> str:
    if s is None:
        return "n/a"
    out = mse_cell(s)
    fired = s["first_stability_t"]
    if fired is not None:
        out += f"; eq 3.33 at {fired:.2f} s, min a {s['a_min']:.2f}"
    return out


def study_table(results: Mapping[str, Any], setting: str) -> list[str]:
    """The criterion study: when eq 3.33 would fail, and what each reaction gives.

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.
    setting : str

    Returns
    -------
    list of str
        Markdown lines (empty when there is nothing to show).
    """
    ix = Index(results)
    rows = ix.rows(setting, ("4.3",), STUDY_CONDITIONS)
    if not rows:
        return []
    k0, k1 = results["conventions"]["default_K"], results["conventions"]["study_K"]
    acting = [c for c in STUDY_CONDITIONS if c != "monitor"]
    lines = [
        f"| plant | non-adaptive | max pcf (at) | pcf ≥ 1/{k0:g} at | pcf ≥ 1/{k1:g} at | "
        + " | ".join(VARIANTS[c].label for c in acting)
        + " |",
        "| --- | --- | --- | --- | --- | " + " | ".join("---" for _ in acting) + " |",
    ]
    for t, p in rows:
        mon = ix.variant(setting, t, p, "monitor")
        if mon is None:
            continue
        cross = mon["pcf_crossing"]
        lines.append(
            f"| {p} | {mse_cell(mon)} | {fmt(mon['pcf_max'])} ({_t(mon['pcf_max_t'])}) | "
            f"{_t(cross[f'{k0:g}'])} | {_t(cross[f'{k1:g}'])} | "
            + " | ".join(_study_cell(ix.variant(setting, t, p, c)) for c in acting)
            + " |"
        )
    return [*lines, ""]


README_SETTING = {
    "dissertation": "dissertation (eq 3.26, backward differences)",
    "realistic": "realistic (robust, cvodes)",
}


def readme_table(results: Mapping[str, Any]) -> str:
    """The README's summary table (MSE, Tables 4.1-4.3), rendered from ``results``.

    Columns: setting, plant, Table 4.1 fixed → adaptive (exact), Table 4.2 fixed → adaptive,
    Table 4.3 fixed → adaptive; cells as in the report ("unstable at t s").

    Parameters
    ----------
    results : mapping
        The content of ``results.json``.

    Returns
    -------
    str
        The Markdown table, ending with a newline.
    """
    ix = Index(results)
    lines = [
        "| setting | plant | Table 4.1 fixed → adaptive (exact) | Table 4.2 fixed → adaptive | "
        "Table 4.3 fixed → adaptive |",
        "| --- | --- | --- | --- | --- |",
    ]
    for setting in ix.settings:
        first = True
        for p in ix.plants:
            if not any(ix.run(setting, t, p, "fuzzy") for t in ("4.1", "4.2", "4.3")):
                continue
            cells = [
                f"{mse_cell(ix.run(setting, '4.1', p, 'fuzzy'))} → "
                f"{mse_cell(ix.run(setting, '4.1', p, 'adaptive'))} "
                f"(exact {mse_cell(ix.run(setting, '4.1', p, 'exact'))})"
            ]
            for t in ("4.2", "4.3"):
                cells.append(
                    f"{mse_cell(ix.run(setting, t, p, 'fuzzy'))} → "
                    f"{mse_cell(ix.run(setting, t, p, 'adaptive'))}"
                )
            name = README_SETTING.get(setting, setting) if first else ""
            first = False
            lines.append(f"| {name} | {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
