import pytest

from nimc_toolbox import __version__
from nimc_toolbox.cli import main


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert __version__ in capsys.readouterr().out


def test_no_command_prints_help(capsys):
    assert main([]) == 0
    assert "usage: nimc" in capsys.readouterr().out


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
    assert "15 runs in" in out
    assert (tmp_path / "report.md").read_text().startswith("# nimc_toolbox: reproduction")
    assert (tmp_path / "figures" / "dissertation_4_3_pendulum.png").exists()
