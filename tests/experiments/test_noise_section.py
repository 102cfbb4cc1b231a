"""The reproduction's noise section (issue 26): its runs, its Markdown and its hook."""

import json

import pytest

from nimc_toolbox.experiments.reproduction import _pipeline
from nimc_toolbox.experiments.reproduction._noise_section import noise_section, noise_study
from nimc_toolbox.experiments.reproduction._reproduction import Reproduction


@pytest.fixture(scope="module")
def rows():
    return noise_study(t_final=3.0, tables=("4.2",), kinds=("exact",), levels=(1e-3,))


def test_the_noise_study_runs_each_controller_clean_default_and_noise_aware(rows):
    assert [(r["settings"], r["noise_sd"]) for r in rows] == [
        ("default", 0.0),
        ("default", 1e-3),
        ("noise_sd", 1e-3),
    ]
    clean, noisy, aware = rows
    assert clean["chatter"] < 0.1 < noisy["chatter"]  # finite differences of the noise
    assert aware["u_tv"] < noisy["u_tv"] / 3  # the Kalman differentiator noise_sd sets
    assert aware["u_peak"] < noisy["u_peak"]
    assert all(r["mse"] is not None and r["mse"] < 1e-3 for r in rows[:2])
    # noise_sd lowers the inner loop for a smoother input: a 13x-off fixed model tracks
    # worse (measured 1.7e-3 against 1.3e-4 over 20 s; docs/sensors.md)
    assert aware["mse"] is not None and aware["mse"] < 1e-2
    json.dumps(rows, allow_nan=False)  # results.json is strict


def test_the_noise_section_tabulates_the_rows(rows):
    lines = noise_section({"noise": rows})
    assert lines[0].startswith("## A real sensor")
    clean, _, aware = rows
    row = next(line for line in lines if line.startswith("| exact | noise_sd |"))
    assert f"{aware['mse']:.2g} / {aware['u_peak']:.3g} / {aware['chatter']:.2f}" in row
    assert f"{clean['mse']:.2g} / {clean['u_peak']:.3g}" in row
    assert noise_section({}) == [] and noise_section({"noise": []}) == []


def test_nimc_reproduce_runs_the_noise_section_on_the_realistic_pendulum(monkeypatch, tmp_path):
    calls = []

    def study(**kw):
        calls.append(kw)
        return [dict(r, table=kw["tables"][0]) for r in CANNED]

    monkeypatch.setattr(_pipeline, "noise_study", study)
    monkeypatch.setattr(_pipeline, "reproduce_runs", lambda **kw: Reproduction())
    monkeypatch.setattr(_pipeline, "write_report", lambda rep, out, **kw: {})
    rep, _ = _pipeline.reproduce(tmp_path / "r", t_final=5.0, progress=False)
    assert calls == [{"t_final": 5.0, "tables": ("4.2", "4.3"), "inverse": None}]
    assert rep.noise and "noise section" in rep.timings
    for subsets in (
        {"plants": ("cylindrical_robot",)},
        {"settings": ("dissertation",)},
        {"tables": ("4.1",)},
    ):
        rep, _ = _pipeline.reproduce(tmp_path / "r", progress=False, **subsets)
        assert rep.noise == []
    rep, _ = _pipeline.reproduce(tmp_path / "r", progress=False, ablations=False)
    assert rep.noise == [] and len(calls) == 1
    rep, _ = _pipeline.reproduce(tmp_path / "r", progress=False, tables=("4.3",))
    assert calls[-1]["tables"] == ["4.3"]


CANNED = [
    {
        "table": "4.2",
        "controller": "exact",
        "settings": "default",
        "noise_sd": 0.0,
        "mse": 1e-4,
        "u_peak": 2.0,
        "u_tv": 18.0,
        "chatter": 0.01,
        "verdict": "tracking",
    }
]


def test_the_noise_section_reuses_the_main_runs_realistic_pendulum_inverse(monkeypatch, tmp_path):
    seen = []
    mine, other = object(), object()

    def runs(**kw):
        rep = Reproduction()
        rep.inverses = {("realistic", "pendulum"): mine, ("realistic", "cylindrical_robot"): other}
        return rep

    monkeypatch.setattr(_pipeline, "noise_study", lambda **kw: seen.append(kw) or list(CANNED))
    monkeypatch.setattr(_pipeline, "reproduce_runs", runs)
    monkeypatch.setattr(_pipeline, "write_report", lambda rep, out, **kw: seen.append(rep) or {})
    rep, _ = _pipeline.reproduce(tmp_path / "r", progress=False)
    assert seen[0]["inverse"] is mine  # not identified a second time
    assert seen[1] is rep and rep.inverses == {}  # none held through the report
