"""The NMPC in every comparison: compare, nimc simulate, nimc reproduce and the sweeps.

Each test is a short run of one integration point; together they check that the NMPC's
rows carry what the issue asks for (MSE, effort, limits, failed solves as events, solve
time per sample) and that the report's NMPC numbers are the runs' numbers.
"""

import json
import re

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.cli import main
from nimc_toolbox.controllers import NIMC, NMPC, ExactInverse, NMPCSettings
from nimc_toolbox.experiments import (
    compare,
    count_runs,
    plant_controllers,
    plant_spec,
    registered_controllers,
    reproduce,
    sweep,
)
from nimc_toolbox.experiments._solver import MAX_EVENTS, solver_record
from nimc_toolbox.experiments.reproduction._findings import findings
from nimc_toolbox.filters import design_filter
from nimc_toolbox.references import square

from ..own_plants import readme_tank as tank

GRID = {"m": [0.1, 3.0], "M": [1.0, 12.0]}


def test_failed_solves_are_events_with_time_and_status_never_a_crash():
    spec = plant_spec("pendulum")
    nmpc = NMPC(spec.filter, spec.plant("4.1"), settings=NMPCSettings(max_iter=0))
    res = simulate(spec.plant("4.2"), nmpc, "square", 0.01, 0.3)
    rec = solver_record(res)
    assert rec["samples"] == 30 and rec["failures"] == len(nmpc.failures) == 30
    assert rec["failure_status"] == {"ITERATION_LIMIT": 30}
    assert rec["failure_events"][0] == {"t": pytest.approx(0.01), "status": "ITERATION_LIMIT"}
    listed = [e["t"] for e in rec["failure_events"]]
    assert listed == pytest.approx([f.t for f in nmpc.failures][:MAX_EVENTS])
    assert rec["solve_time_median"] > 0 and rec["solve_time_max"] >= rec["solve_time_median"]
    assert solver_record(simulate(spec.plant("4.1"), _exact(spec), "square", 0.01, 0.1)) is None


def _exact(spec):
    return NIMC(spec.filter, ExactInverse(spec.plant("4.1")))


def test_compare_runs_the_nmpc_and_counts_inputs_outside_the_plants_range(tmp_path):
    """The tank's inflow cannot be negative: the exact NIMC commands it, the NMPC does not."""
    plant = tank()
    result = compare(
        plant,
        design_filter(2.0, order=1),
        square(0.8, 1.6, 10.0),
        drift={"k": 0.9},
        t_final=7.0,
        controllers=("exact", "nmpc"),
        progress=False,
        out=tmp_path / "report",
    )
    exact, nmpc = result.row("nominal", "exact"), result.row("nominal", "nmpc")
    u = result.runs["nominal", "exact"].u[1:, 0]
    assert exact.violation_fraction == pytest.approx(np.mean(u < 0))
    assert exact.violation == pytest.approx(-u.min()) and exact.violation > 0.5
    assert nmpc.violation == 0.0 and nmpc.violation_fraction == 0.0
    assert exact.solver is None and nmpc.solver["failures"] == 0
    assert nmpc.solver["samples"] == 700 and 0 < nmpc.solver["solve_time_median"] < 0.1
    table = result.table()
    ms = f"{1e3 * nmpc.solver['solve_time_median']:.2f} / {1e3 * nmpc.solver['solve_time_max']:.2f}"
    assert re.search(
        rf"\| nominal \| NMPC \| {nmpc.mse[0]:.3g} \|.*\| 0 \| {re.escape(ms)} \|", table
    )
    text = "\n".join(result.findings())
    assert (
        "On the nominal plant the input leaves the limits in force (u_limit within the plant's "
        f"input_range) under exact-inverse NIMC ({exact.violation_fraction:.1%} of the samples, "
        f"by up to {exact.violation:.3g}); never under NMPC." in text
    )
    assert "NMPC on the nominal plant: 0 failed solves" in text
    assert "NMPC: worst-channel MSE" in text
    saved = json.loads(
        (tmp_path / "report" / "results.json").read_text(), parse_constant=pytest.fail
    )
    row = next(r for r in saved["rows"] if r["controller"] == "nmpc" and r["plant"] == "drifted")
    assert row["solver"]["samples"] == 700 and saved["design"]["nmpc"]["solver"] == "sqp-rti"


def test_cli_simulate_nmpc_prints_and_saves_the_solver_figures(tmp_path, capsys):
    out = tmp_path / "run.json"
    args = ["simulate", "pendulum", "--scenario", "4.2", "--controller", "nmpc"]
    rc = main([*args, "--t-final", "2", "--no-progress", "--json", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    data = json.loads(out.read_text(), parse_constant=pytest.fail)
    assert "4.2/pendulum nmpc [sqp-rti, cvodes]: MSE" in text
    s = data["solver"]
    assert s["samples"] == 200 and s["failures"] == 0
    assert (
        f"solver: 0 failed solves; solve time per sample median "
        f"{1e3 * s['solve_time_median']:.2f} ms, max {1e3 * s['solve_time_max']:.2f} ms" in text
    )
    assert data["input_violation"] == {"max": 0.0, "fraction": 0.0}
    assert main([*args, "--adaptive", "--no-progress"]) == 2
    assert "--adaptive is for the NIMC" in capsys.readouterr().err
    assert main(["simulate", "pendulum", "--controller", "exact", "--solver", "ipopt"]) == 2


def test_reproduce_has_an_nmpc_column_where_asked_and_its_numbers_are_the_runs(tmp_path):
    subsets = {
        "settings": ("dissertation", "realistic"),
        "plants": ("pendulum",),
        "controllers": ("exact", "nmpc"),
    }
    rep, paths = reproduce(
        tmp_path / "r", t_final=2.0, progress=False, figures=False, ablations=False, **subsets
    )
    assert len(rep.runs) == count_runs(ablations=False, **subsets) == 3 + 6
    assert {r.setting for r in rep.runs if r.controller == "nmpc"} == {"realistic"}
    results = json.loads(paths["json"].read_text(), parse_constant=pytest.fail)
    md = paths["markdown"].read_text()
    dis, real = md.split("## Realistic setting")
    head = re.search(r"### Table 4\.1.*?\n\n(\|.*?)\n", real, re.S)[1]
    assert head.endswith("| exact-inverse NIMC | NMPC |")
    assert "| NMPC |" not in re.search(r"### Table 4\.1.*?\n\n(\|.*?)\n", dis, re.S)[1]
    by = {(r["setting"], r["table"], r["controller"]): r for r in results["runs"]}
    for table in ("4.1", "4.2", "4.3"):
        s = by["realistic", table, "nmpc"]
        run = rep.get("realistic", table, "pendulum", "nmpc")
        assert s["solver"]["samples"] == len(run.result.t) - 1
        assert s["solver"]["solve_time_median"] == pytest.approx(
            float(np.median(run.result.signals["solve_time"]))
        )
        assert s["solver"]["multiple"] == 9 and s["solver"]["horizon"] == 20
        cell = (
            f"unstable at {s['t_diverged']:.2f} s"
            if s["diverged"]
            else " / ".join(f"{m:.3g}" for m in s["mse"])
        )
        sv = s["solver"]
        ms = f"{1e3 * sv['solve_time_median']:.2f} / {1e3 * sv['solve_time_max']:.2f}"
        assert f"| {table} | pendulum | {cell} |" in real
        assert re.search(
            rf"\| {table} \| pendulum \| {re.escape(cell)} \|.*\| {re.escape(ms)} \|", real
        )
    text = "\n".join(findings(results))
    assert "### NMPC beside the NIMC and the FLCs" in text and text in md
    first = re.search(r"realistic, NMPC compute \(3 runs, (\d+) samples", text)
    assert int(first[1]) == sum(
        by["realistic", t, "nmpc"]["solver"]["samples"] for t in "4.1 4.2 4.3".split()
    )
    edited = json.loads(json.dumps(results))
    for r in edited["runs"]:
        if r["controller"] == "nmpc" and r["table"] == "4.2":
            r["solver"]["failures"] = 2
            r["solver"]["failure_events"] = [{"t": 0.5, "status": "INFEASIBLE"}]
    assert "2 failed solves (4.2 pendulum (2)), each recorded" in "\n".join(findings(edited))


def test_sweeps_take_an_nmpc_factory_and_record_its_solver(tmp_path):
    spec = plant_spec("inverted_pendulum")
    nominal = spec.plant("4.1")
    ctrls = registered_controllers("inverted_pendulum", ("exact", "nmpc"))
    ctrls["own"] = plant_controllers(nominal, spec.filter, ("nmpc",))["nmpc"]
    res = sweep(
        nominal,
        ctrls,
        GRID,
        client="serial",
        t_final=1.0,
        dt=0.02,
        progress=False,
        out=tmp_path / "s",
    )
    t = res.table
    mpc = t[t["controller"].isin(["nmpc", "own"])]
    assert not mpc["failed"].any(), mpc["cause"].tolist()
    assert (mpc["solver_failures"] == 0).all()
    assert (mpc["solve_time_median"] > 0).all() and (
        mpc["solve_time_max"] >= mpc["solve_time_median"]
    ).all()
    assert t.loc[t["controller"] == "exact", "solve_time_median"].isna().all()
    a = mpc[mpc["controller"] == "nmpc"].drop(columns=["controller", "task", "index", "seconds"])
    b = mpc[mpc["controller"] == "own"].drop(columns=["controller", "task", "index", "seconds"])
    cols = ["mse_theta", "u_tv_u", "diverged"]
    np.testing.assert_array_equal(a[cols].to_numpy(), b[cols].to_numpy())  # the same design
    report = (tmp_path / "s" / "report.md").read_text()
    assert re.search(r"- nmpc: 0 failed solves over its 4 runs .*solve time per sample", report)
