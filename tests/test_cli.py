import json
import re

import pytest

from nimc_toolbox import __version__
from nimc_toolbox.cli import main


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert __version__ in capsys.readouterr().out


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "usage: nimc" in capsys.readouterr().err


def test_filter_prints_the_seed_filter_and_its_metrics(capsys, tmp_path):
    png = tmp_path / "step.png"
    rc = main(
        [
            "filter",
            "--ts",
            "1.5",
            "--zeta",
            "0.9",
            "--rule",
            "dissertation",
            "--dt",
            "0.01",
            "--plot",
            str(png),
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0
    assert "8.77915 / (s^2 + 5.33333 s + 8.77915)" in out
    assert "MISSES the spec" in out and "1.586 s" in out
    assert "backward_diff" in out and "-1.9477" in out
    assert png.stat().st_size > 10_000


def test_filter_exact_rule_meets_the_spec(capsys):
    assert main(["filter", "--ts", "1.0", "--overshoot", "5"]) == 0
    assert "meets the spec" in capsys.readouterr().out


def test_filter_bad_input_is_a_one_line_error(capsys):
    assert main(["filter", "--ts", "1.0", "--dt", "1.0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nimc filter: error: dt = 1.0 is too coarse")


def test_reproduce_quick_run_writes_the_report(tmp_path, capsys):
    rc = main(["reproduce", "--out", str(tmp_path), "--quick", "--t-final", "2", "--no-progress"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "15 runs and 16 ablation runs in" in out  # regression figure of the quick run
    assert (tmp_path / "report.md").read_text().startswith("# nimc_toolbox: reproduction")
    # the wall time by part, printed at the end and recorded in the report
    parts = ("identification", "main runs", "NMPC", "variants and ablations")
    printed = re.search(r"wall time by part: (.*)", out).group(1)
    assert [p.rsplit(" ", 2)[0] for p in printed.split(", ")] == [*parts, "report and figures"]
    results = json.loads((tmp_path / "results.json").read_text())
    assert list(results["timings"]) == list(parts)
    assert results["timings"]["identification"] > 0 and results["timings"]["main runs"] > 0
    assert results["timings"]["variants and ablations"] > 0  # the quick run has ablations
    assert sum(results["timings"].values()) <= results["seconds"] + 0.05
    assert "(wall time: identification " in (tmp_path / "report.md").read_text()
    rc = main(
        [
            "reproduce",
            "--out",
            str(tmp_path),
            "--quick",
            "--t-final",
            "2",
            "--no-progress",
            "--no-ablations",
        ]
    )
    assert rc == 0 and "15 runs in" in capsys.readouterr().out
    assert (tmp_path / "figures" / "dissertation_4_3_pendulum.png").exists()


TANK = """
import casadi as ca
import numpy as np
from nimc_toolbox.plants import Plant

def tank():
    return Plant(
        lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u,
        order=1, outputs=["h"], inputs=["q"], parameters={"k": 0.5},
        operating_range=[(0.8, 1.6)], input_range=[(0.0, np.inf)], name="tank",
    )
"""


def test_simulate_a_plant_file_writes_strict_json(tmp_path, capsys):
    plant_file = tmp_path / "tank.py"
    plant_file.write_text(TANK)
    out = tmp_path / "run.json"
    args = ["simulate", f"{plant_file}:tank", "--ts", "2", "--reference", "square:0.8:1.6:10"]
    rc = main([*args, "--controller", "exact", "--no-progress", "--json", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    data = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert data["diverged"] is False and data["mse"][0] < 1e-6
    # per output, by name and formatted (not a list "MSE [1.2e-07]")
    assert f"tank exact: MSE h {data['mse'][0]:.4g};" in text
    assert data["metrics"]["h"]["overshoot"] is None or data["metrics"]["h"]["overshoot"] >= 0
    # an existing output is refused before anything runs, with the CLI's own words
    assert main([*args, "--controller", "exact", "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--json" in err and "--overwrite" in err


def test_cli_errors_are_one_line_with_exit_codes(tmp_path, capsys, monkeypatch):
    assert main(["simulate", "nofile.py:x", "--ts", "1"]) == 2
    assert capsys.readouterr().err.startswith("nimc simulate: error: plant 'nofile.py:x'")
    assert main(["filter", "--ts", "-1"]) == 2
    assert "ts" in capsys.readouterr().err

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("nimc_toolbox.cli._simulate.simulate", interrupted)
    assert main(["simulate", "pendulum", "--controller", "exact", "--no-progress"]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_reproduce_refuses_a_foreign_folder_before_running(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["reproduce", "--out", str(tmp_path), "--quick", "--no-progress"]) == 2
    assert "did not write" in capsys.readouterr().err
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_compare_a_plant_file_prints_the_table_and_writes_the_report(tmp_path, capsys):
    plant_file = tmp_path / "tank.py"
    plant_file.write_text(TANK)
    out = tmp_path / "report"
    rc = main(
        [
            "compare",
            f"{plant_file}:tank",
            "--ts",
            "2",
            "--reference",
            "square:0.8:1.6:10",
            "--drift",
            "k=0.9",
            "--controllers",
            "exact",
            "--t-final",
            "4",
            "--no-progress",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "| nominal | exact-inverse NIMC |" in text and "| drifted | exact-inverse NIMC |" in text
    results = json.loads((out / "results.json").read_text(), parse_constant=pytest.fail)
    assert [r["plant"] for r in results["rows"]] == ["nominal", "drifted"]
    assert (out / "report.md").read_text().startswith("# Controller comparison on tank")
    assert main(["compare", f"{plant_file}:tank", "--ts", "2", "--controllers", "nmpcx"]) == 2


def test_reproduce_sums_up_its_warnings_at_the_end(tmp_path, capsys, monkeypatch):
    import warnings

    from nimc_toolbox.cli import _reproduce
    from nimc_toolbox.exceptions import IllConditionedWarning

    class Rep:
        runs, variants, seconds, timings = [], [], 1.0, {}

    def fake(*args, **kwargs):
        for rank in (2903, 3034):
            text = f"fit: rank {rank} of 3125 rules " + "x" * 200
            warnings.warn(text, IllConditionedWarning, stacklevel=2)
        warnings.warn("other", UserWarning, stacklevel=2)
        return Rep(), {}

    monkeypatch.setattr(_reproduce, "reproduce", fake)
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--no-progress"]) == 0
    out = capsys.readouterr()
    assert "warnings during the runs (3, by kind):" in out.out
    lines = [line for line in out.out.splitlines() if "IllConditionedWarning x1: fit: rank" in line]
    head = len("  IllConditionedWarning x1: ")
    assert len(lines) == 2 and all(len(line) == head + _reproduce.WARNING_WIDTH for line in lines)
    assert "UserWarning x1: other" in out.out
    assert "IllConditionedWarning" not in out.err  # not also printed in full


def test_a_negative_low_end_may_follow_its_option_with_a_space():
    from nimc_toolbox.cli import _joined_negative_pairs, build_parser

    argv = ["identify", "log.csv", "--filter-ts", "2", "--region", "-0.02:0.02,-1e-3:5",
            "--out", "i.npz"]  # fmt: skip
    joined = _joined_negative_pairs(argv)
    assert joined[4] == "--region=-0.02:0.02,-1e-3:5" and argv[4] == "--region"
    args = build_parser(only="identify").parse_args(joined)
    assert args.region == "-0.02:0.02,-1e-3:5"
    # a plain negative number, a value already joined and a positional stay as they are
    same = ["simulate", "x.py:p", "--dt", "-0.5", "--u-limit=-1:1", "-1:1"]
    assert _joined_negative_pairs(same[:5]) == same[:5]
    assert _joined_negative_pairs(["-1:1"]) == ["-1:1"]
    compare = build_parser(only="compare").parse_args(
        _joined_negative_pairs(["compare", "plant.py:p", "--ts", "2", "--u-limit", "-1:1"])
    )
    assert compare.u_limit == "-1:1"


def test_simulate_adaptive_says_what_the_adaptation_did_and_why_not(tmp_path, capsys):
    """`nimc simulate --adaptive` on an inverse the strategy cannot adapt ran the fixed
    inverse without a word (trial 11, a state-space plant); the line and the JSON say it."""
    out = tmp_path / "a.json"
    argv = ["simulate", "pendulum", "--controller", "exact", "--adaptive", "--t-final", "1"]
    assert main([*argv, "--no-progress", "--json", str(out)]) == 0
    line = [s for s in capsys.readouterr().out.splitlines() if "adaptation:" in s]
    assert line == [
        "  adaptation: 0 RLS steps, 0 stability and 0 large-error events (ExactInverse has "
        "no update(): AdaptiveStrategy cannot adapt it, the inverse stays the one it was given)"
    ]
    assert json.loads(out.read_text())["adaptation"]["rls_updates"] == 0


def test_simulate_prints_an_unsettled_overshoot_as_compare_does(capsys):
    """A run too short to settle: overshoot "-" (compare's table), not "nan %"."""
    argv = ["simulate", "pendulum", "--controller", "exact", "--t-final", "0.3"]
    assert main([*argv, "--no-progress"]) == 0
    (line,) = [s for s in capsys.readouterr().out.splitlines() if "settling" in s]
    assert "settling inf s, overshoot -," in line and "nan" not in line
