"""The report's numbers are the runs' numbers: parsed back from report.md and checked.

One quick reproduction (the pendulum in the dissertation setting, 7 s, with the
ablations and the criterion study) is written; the tests read its report.md and
results.json with their own parsing and compare them with each other and with the runs.
"""

import json
import re

import numpy as np
import pytest

from nimc_toolbox.experiments import reproduce
from nimc_toolbox.experiments.reproduction._ablations import (
    ABLATION_VARIANTS,
    VARIANTS,
)
from nimc_toolbox.experiments.reproduction._findings import findings
from nimc_toolbox.experiments.reproduction._report_tables import readme_table

QUICK = {
    "settings": ("dissertation",),
    "plants": ("pendulum",),
    "controllers": ("fuzzy", "adaptive", "exact"),
}


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick") / "report"
    rep, paths = reproduce(out, t_final=7.0, progress=False, figures=False, **QUICK)
    results = json.loads(paths["json"].read_text())
    return rep, results, paths["markdown"].read_text()


def table_after(md, heading):
    """The rows (lists of cell strings) of the first Markdown table after ``heading``."""
    lines = md[md.index(heading) :].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows[0], rows[2:]


def expected_cell(summary):
    """How a run must appear in a table: its own MSE digits, or when it left its band."""
    if summary["diverged"]:
        return f"unstable at {summary['t_diverged']:.2f} s"
    return " / ".join(f"{m:.3g}" for m in summary["mse"])


def parse_cell(cell):
    """('unstable', t) or ('mse', [values]) from a table cell."""
    m = re.fullmatch(r"unstable at ([0-9.]+) s", cell)
    if m:
        return "unstable", float(m[1])
    return "mse", [float(x) for x in cell.split(" / ")]


def test_results_json_holds_the_runs_numbers(quick):
    rep, results, _ = quick
    by_key = {(r["table"], r["controller"]): r for r in results["runs"]}
    for run in rep.runs:
        res = run.result
        s = by_key[run.scenario.table, run.controller]
        mse = np.mean((res.y[1:] - res.y_d[1:]) ** 2, axis=0)
        np.testing.assert_allclose(s["mse_until"], mse, rtol=1e-12)
        assert s["diverged"] == res.diverged
        if not res.diverged:
            np.testing.assert_allclose(s["mse"], mse, rtol=1e-12)
            assert max(s["band_excursion"]) <= 1.0
        else:
            assert s["mse"] == [None] and s["t_diverged"] == pytest.approx(res.t[-1])
            assert max(s["band_excursion"]) > 1.0  # the last sample is the one outside


@pytest.mark.parametrize("table", ["4.1", "4.2", "4.3"])
def test_report_mse_tables_are_the_results_json_numbers(quick, table):
    _, results, md = quick
    header, rows = table_after(md, f"### Table {table}:")
    assert header[:4] == ["plant", "parameters", "seed: non-adaptive", "seed: adaptive"]
    columns = dict(zip(header[4:], ["fuzzy", "adaptive", "exact"], strict=True))
    by_key = {(r["table"], r["plant"], r["controller"]): r for r in results["runs"]}
    assert [r[0] for r in rows] == ["pendulum"]
    for row in rows:
        for head, cell in zip(header[4:], row[4:], strict=True):
            s = by_key[table, row[0], columns[head]]
            assert cell == expected_cell(s), (table, head)
            kind, value = parse_cell(cell)
            if kind == "unstable":
                assert s["diverged"] and value == pytest.approx(s["t_diverged"], abs=5e-3)
            else:
                np.testing.assert_allclose(value, s["mse"], rtol=5e-3)


def test_readme_table_is_rendered_from_results_json_and_matches_the_report(quick):
    _, results, md = quick
    rendered = readme_table(results)
    assert rendered.strip() in md  # the report's summary is this very table
    header, rows = table_after(rendered, "| setting")
    assert header[2:] == [
        "Table 4.1 fixed → adaptive (exact)",
        "Table 4.2 fixed → adaptive",
        "Table 4.3 fixed → adaptive",
    ]
    by_key = {(r["table"], r["controller"]): r for r in results["runs"]}
    (row,) = rows
    fuzzy41, adaptive41, exact41 = re.fullmatch(r"(.*) → (.*) \(exact (.*)\)", row[2]).groups()
    assert fuzzy41 == expected_cell(by_key["4.1", "fuzzy"])
    assert adaptive41 == expected_cell(by_key["4.1", "adaptive"])
    assert exact41 == expected_cell(by_key["4.1", "exact"])
    for table, cell in (("4.2", row[3]), ("4.3", row[4])):
        fixed, adaptive = cell.split(" → ")
        assert fixed == expected_cell(by_key[table, "fuzzy"])
        assert adaptive == expected_cell(by_key[table, "adaptive"])


def test_ablation_table_and_the_a_only_finding_are_the_runs(quick):
    """'a only' is not bit-identical to 'full' exactly where the report says so."""
    rep, results, md = quick
    header, rows = table_after(md, "### Ablations (dissertation)")
    assert header[2:] == [VARIANTS[v].label for v in ABLATION_VARIANTS]
    by_key = {(r["table"], r["plant"], r["variant"]): r for r in results["variants"]}
    listed = re.search(
        r"a only is not bit-identical to the full strategy in (\d+) of (\d+) rows \((.*?)\)\.",
        md,
    )
    assert listed, "the report states where a only differs from full"
    said = set() if listed[3] == "none" else set(re.split(r", | and ", listed[3]))
    for table, plant, *cells in rows:
        for v, cell in zip(ABLATION_VARIANTS, cells, strict=True):
            assert cell == expected_cell(by_key[table, plant, v]), (table, v)
        full = rep.variant("dissertation", table, plant, "full").result
        a_only = rep.variant("dissertation", table, plant, "a_only").result
        differs = any(
            getattr(full, k).shape != getattr(a_only, k).shape
            or not np.array_equal(getattr(full, k), getattr(a_only, k))
            for k in ("t", "y", "u", "a")
        )
        assert differs == (f"{table} {plant}" in said), (table, plant)
    assert int(listed[1]) == len(said) and int(listed[2]) == len(rows)
    assert "4.3 pendulum" in said  # the full strategy holds the loop; reducing a does not


def test_the_full_strategy_runs_are_the_main_adaptive_runs(quick):
    rep, _, _ = quick
    for table in ("4.2", "4.3"):
        assert rep.variant("dissertation", table, "pendulum", "full") is rep.get(
            "dissertation", table, "pendulum", "adaptive"
        )
        none = rep.variant("dissertation", table, "pendulum", "none").result
        monitor = rep.variant("dissertation", "4.3", "pendulum", "monitor").result
        if table == "4.3":  # the monitor watches, nothing acts: the non-adaptive trajectory
            np.testing.assert_array_equal(none.y, monitor.y)


def test_findings_follow_the_numbers(quick):
    """Change a number in results.json and the sentence that quotes it changes with it."""
    _, results, md = quick
    text = "\n".join(findings(results))
    assert text in md
    full43 = next(r for r in results["variants"] if r["variant"] == "full" and r["table"] == "4.3")
    assert full43["events"]["stability"] == 0
    assert "eq 3.33 fails in 0 of them" in text
    edited = json.loads(json.dumps(results))
    for r in edited["variants"]:
        if r["variant"] == "full" and r["table"] == "4.3":
            r["events"]["stability"] = 2
            r["a_min"] = 0.5
    text2 = "\n".join(findings(edited))
    assert "eq 3.33 fails in 1 of them (4.3 pendulum) and min a is 0.5" in text2
    mon = next(r for r in results["variants"] if r["variant"] == "monitor")
    k5 = mon["pcf_crossing"]["5"]
    assert k5 is not None and k5 < mon["t_diverged"]
    lead = mon["t_diverged"] - k5
    assert f"first in 1, {lead:.2f} s before the exit" in text


def test_the_criterion_study_shows_eq_3_33_acting(quick):
    """With K = 5 eq 3.33 fails before the loop leaves its band; a then goes down."""
    rep, results, md = quick
    a5 = rep.variant("dissertation", "4.3", "pendulum", "a_only_K5").result
    kinds, times = a5.signals["event_kind"], a5.signals["event_time"]
    assert (kinds == 1).any() and times[kinds == 1][0] < a5.t_diverged
    assert a5.a.min() < 0.5
    header, rows = table_after(md, "### The stability criterion (dissertation)")
    (row,) = rows
    cells = dict(zip(header, row, strict=True))
    s = next(r for r in results["variants"] if r["variant"] == "a_only_K5")
    assert cells["a only, K = 5"] == (
        f"{expected_cell(s)}; eq 3.33 at {s['first_stability_t']:.2f} s, min a {s['a_min']:.2f}"
    )


def test_the_summary_table_row_of_the_dissertation_pendulum_is_what_a_run_gives():
    """The summary table (docs/reproducing.md) is pasted from a full run; one row, rerun."""
    from pathlib import Path

    from nimc_toolbox.experiments import reproduce_runs
    from nimc_toolbox.experiments.reproduction._report import build_results

    rep = reproduce_runs(
        settings=("dissertation",),
        plants=("pendulum",),
        controllers=("fuzzy", "adaptive", "exact"),
        ablations=False,
    )
    rendered = readme_table(build_results(rep))
    (row,) = [line for line in rendered.splitlines() if "| pendulum |" in line]
    readme = (Path(__file__).parents[2] / "docs" / "reproducing.md").read_text()
    cells = row.split("|")[2:]
    assert any(line.split("|")[2:] == cells for line in readme.splitlines()), row
