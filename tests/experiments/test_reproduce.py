import json

import numpy as np
import pytest

from nimc_toolbox.cli import main
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.experiments import (
    plant_names,
    plant_spec,
    reproduce,
    reproduce_runs,
    scenario,
    scenario_names,
)


def test_scenarios_by_name():
    sc = scenario("4.3/inverted_pendulum")
    assert sc.parameters == {"m": 3.0, "M": 10.0, "l": 0.25}
    assert sc.identification_plant.values["m"] == 0.1
    assert len(scenario_names()) == 12
    printed = {(t, p) for p in plant_names() for t in plant_spec(p).printed_mse}
    assert printed == {tuple(n.split("/")) for n in scenario_names()}
    with pytest.raises(InvalidParameterError, match="unknown table"):
        scenario("4.4/pendulum")
    with pytest.raises(InvalidParameterError, match="look like"):
        scenario("pendulum")


def test_reduced_reproduction_writes_files_and_is_deterministic(tmp_path):
    subsets = {"settings": ("dissertation",), "plants": ("pendulum",)}
    rep, paths = reproduce(tmp_path / "a", t_final=4.0, progress=False, ablations=False, **subsets)
    assert len(rep.runs) == 3 * 5  # tables x controllers
    assert rep.variants == {}  # no ablations asked for
    for kind in ("markdown", "html", "json"):
        assert paths[kind].exists()
    md = paths["markdown"].read_text()
    assert md.count("### Table") == 3 and "### Ablations" not in md
    table_41 = md.split("### Table 4.1")[1].split("\n\n")[1].splitlines()
    assert table_41[0].count("|") == 10  # plant, params, 2 seed columns, 5 controllers
    assert table_41[2].startswith("| pendulum | m=0.3, l=0.25, k=0.01 | 0.00095 | 0.00023 |")
    assert len(table_41) == 3  # header, rule, one plant
    assert "data:image/png;base64," in paths["html"].read_text()
    results = json.loads(paths["json"].read_text())
    assert len(results["runs"]) == 15 and results["variants"] == []
    again = reproduce_runs(t_final=4.0, ablations=False, **subsets)
    assert list(again.inverses) == [("dissertation", "pendulum")]  # the inverse the runs used
    assert rep.inverses == {}  # reproduce drops them before the report
    for r1, r2 in zip(rep.runs, again.runs, strict=True):
        np.testing.assert_array_equal(r1.result.y, r2.result.y)
        assert r1.mse == r2.mse


def test_cli_simulate_writes_plot_and_json(tmp_path, capsys):
    png, js = tmp_path / "run.png", tmp_path / "run.json"
    rc = main(
        [
            "simulate",
            "pendulum",
            "--scenario",
            "4.2",
            "--controller",
            "exact",
            "--t-final",
            "3",
            "--plot",
            str(png),
            "--json",
            str(js),
            "--no-progress",
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "4.2/pendulum exact [robust, cvodes]: MSE" in out
    data = json.loads(js.read_text())
    assert data["diverged"] is False and data["mse"][0] < 1e-2
    assert png.stat().st_size > 10_000


@pytest.mark.slow
def test_full_reproduction(tmp_path):
    rep, paths = reproduce(tmp_path, progress=False)
    assert len(rep.runs) == 2 * 4 * 3 * 5 + 4 * 3  # the NMPC in the realistic setting only
    # ablations: 5 variants x 2 tables x 4 plants; the study: 7 conditions on Table 4.3,
    # one shared with the ablations; per setting
    assert len(rep.variants) == 2 * (5 * 2 * 4 + 6 * 4)
    results = json.loads(paths["json"].read_text())
    kinds = {r["controller"] for r in results["runs"]}
    assert kinds == {"fuzzy", "adaptive", "exact", "pidflc", "pid", "nmpc"}
    md = paths["markdown"].read_text()
    assert md.count("### Ablations") == 2 and md.count("): Table 4.3") == 2
    assert md.count("### NMPC beside the NIMC (") == 1


def test_an_interrupted_report_leaves_the_previous_one_whole(tmp_path, monkeypatch):
    from nimc_toolbox.experiments import write_report
    from nimc_toolbox.experiments.reproduction import _report as report

    out = tmp_path / "results"
    subsets = {"settings": ("dissertation",), "plants": ("pendulum",), "tables": ("4.1",)}
    rep, _ = reproduce(out, t_final=1.0, progress=False, figures=False, **subsets)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert ".nimc_report" in before and "report.md" in before

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "static_figures", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_report(rep, out, figures=True)
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before  # the old report, untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # no stage left behind
    monkeypatch.undo()
    write_report(rep, out, figures=False)  # a complete new one replaces it as a whole
    results = json.loads((out / "results.json").read_text(), parse_constant=pytest.fail)
    assert len(results["runs"]) == 5


def test_a_reproduction_on_a_two_worker_cluster_equals_the_serial_one_bit_for_bit():
    from nimc_toolbox.experiments import reproduce_runs

    kw = {
        "settings": ("realistic",),
        "plants": ("pendulum",),
        "tables": ("4.1", "4.3"),
        "t_final": 2.0,
        "controllers": ("exact", "fuzzy", "adaptive"),
        "ablations": True,
    }
    serial = reproduce_runs(**kw)
    parallel = reproduce_runs(**kw, workers=2)
    assert [(r.scenario.name, r.controller) for r in parallel.runs] == [
        (r.scenario.name, r.controller) for r in serial.runs
    ]
    assert list(parallel.variants) == list(serial.variants) and serial.variants
    pairs = list(zip(serial.runs, parallel.runs, strict=True)) + [
        (serial.variants[k], parallel.variants[k]) for k in serial.variants
    ]
    for a, b in pairs:
        np.testing.assert_array_equal(a.result.u, b.result.u)
        np.testing.assert_array_equal(a.result.y, b.result.y)
        assert a.result.diverged == b.result.diverged
    assert parallel.identification.keys() == serial.identification.keys()


def test_a_rerun_keeps_the_users_files(tmp_path):
    """Failed before: rerunning into D removed D/my_notes.txt and D/figures/my_fig.txt."""
    from nimc_toolbox.exceptions import InvalidParameterError
    from nimc_toolbox.experiments import write_report

    out = tmp_path / "D"
    subsets = {"settings": ("dissertation",), "plants": ("pendulum",), "tables": ("4.1",)}
    rep, _ = reproduce(out, t_final=1.0, progress=False, figures=False, **subsets)
    (out / "my_notes.txt").write_text("notes")
    (out / "figures").mkdir(exist_ok=True)
    (out / "figures" / "my_fig.txt").write_text("fig")
    with pytest.raises(InvalidParameterError, match=r"my_notes\.txt"):
        write_report(rep, out, figures=False)
    write_report(rep, out, figures=False, overwrite=True)
    assert (out / "my_notes.txt").read_text() == "notes"
    assert (out / "figures" / "my_fig.txt").read_text() == "fig"
    assert json.loads((out / "results.json").read_text())["runs"]
