"""``nimc identify`` from a logged CSV, and ``nimc simulate --inverse`` with its result."""

from __future__ import annotations

import json

import numpy as np

from nimc_toolbox.cli import main
from nimc_toolbox.design import excitation

PLANT = """
import casadi as ca
from nimc_toolbox.plants import Plant

plant = Plant(
    lambda d, u, p: d[1] + d[0] - u[0] * (1 + 0.3 * ca.tanh(u[0])),
    order=1, outputs=["h"], inputs=["q"], parameters={}, operating_range=[(-0.5, 0.5)],
)
"""


def _write_log(path, n=2000, dt=0.05):
    ex = excitation([(-1.0, 1.0)], dt=dt, settling_time=4.0, order=1, n_samples=n, seed=2,
                    rate_limit=2.5)  # fmt: skip
    u = ex.signal[:, 0]
    y = np.zeros(n)
    for k in range(1, n):
        y[k] = y[k - 1] * np.exp(-dt) + (1 - np.exp(-dt)) * u[k] * (1 + 0.3 * np.tanh(u[k]))
    y += 0.005 * np.random.default_rng(1).standard_normal(n)
    np.savetxt(path, np.column_stack([ex.t, u, y]), delimiter=",", header="t,q,h", comments="")


def test_identify_then_simulate_with_the_saved_inverse(tmp_path, capsys):
    log = tmp_path / "log.csv"
    _write_log(log)
    out = tmp_path / "inv.npz"
    rc = main(["identify", str(log), "--input", "q", "--output", "h", "--filter-ts", "2",
               "--order", "1", "--out", str(out), "--json", str(tmp_path / "id.json")])  # fmt: skip
    assert rc == 0
    report = json.loads((tmp_path / "id.json").read_text())
    # 0.13: the open-loop log's h' spans +-1 and the filter asks to +-5, so the default
    # domain (reach 2) spreads the grid past the log (0.056 with reach=None, ridge=None)
    assert report["order"] == 1 and report["validation_rms"][0] < 0.15
    assert out.exists()
    plant = tmp_path / "tank.py"
    plant.write_text(PLANT)
    rc = main(["simulate", f"{plant}:plant", "--ts", "2", "--inverse", str(out),
               "--reference", "square:-0.3:0.3:8", "--t-final", "8", "--dt", "0.05",
               "--integrator", "rk", "--json", str(tmp_path / "sim.json")])  # fmt: skip
    assert rc == 0
    sim = json.loads((tmp_path / "sim.json").read_text())
    assert "mse" in json.dumps(sim)


def test_identify_refuses_a_constant_input_with_the_reason(tmp_path, capsys):
    log = tmp_path / "flat.csv"
    t = np.arange(200) * 0.1
    np.savetxt(log, np.column_stack([t, np.ones_like(t), np.sin(t)]), delimiter=",",
               header="t,u,y", comments="")  # fmt: skip
    rc = main(["identify", str(log), "--filter-ts", "2", "--out", str(tmp_path / "i.npz")])
    assert rc == 2
    assert "does not move" in capsys.readouterr().err


def _saved_inverse(tmp_path, order="1"):
    log = tmp_path / "log.csv"
    _write_log(log)
    out = tmp_path / f"inv{order}.npz"
    rc = main(["identify", str(log), "--input", "q", "--output", "h", "--filter-ts", "2",
               "--order", order, "--out", str(out)])  # fmt: skip
    assert rc == 0
    plant = tmp_path / "tank.py"
    plant.write_text(PLANT)
    return out, f"{plant}:plant"


def test_compare_and_export_take_the_saved_inverse(tmp_path, capsys):
    from nimc_toolbox.controllers import FuzzyInverse

    inv, plant = _saved_inverse(tmp_path)
    rules = FuzzyInverse.load(inv).n_rules
    rc = main(["compare", plant, "--ts", "2", "--inverse", str(inv), "--controllers",
               "exact,fuzzy", "--reference", "square:-0.3:0.3:8", "--t-final", "8",
               "--dt", "0.05", "--integrator", "rk", "--no-progress",
               "--json", str(tmp_path / "cmp.json")])  # fmt: skip
    assert rc == 0
    report = json.loads((tmp_path / "cmp.json").read_text())
    assert report["design"]["identification"] == {"given": True, "rules": rules}
    assert {r["controller"] for r in report["rows"]} == {"exact", "fuzzy"}
    capsys.readouterr()
    rc = main(["export", plant, "--ts", "2", "--controller", "fuzzy", "--inverse", str(inv),
               "--dt", "0.05", "--out", str(tmp_path / "c")])  # fmt: skip
    assert rc == 0
    out = capsys.readouterr().out
    assert f"loaded from {inv}" in out and (tmp_path / "c" / "fuzzy.c").is_file()


def test_commands_refuse_an_inverse_of_another_order(tmp_path, capsys):
    inv, plant = _saved_inverse(tmp_path, order="2")
    for cmd in (
        ["compare", plant, "--ts", "2", "--controllers", "fuzzy", "--no-progress"],
        ["export", plant, "--ts", "2", "--controller", "fuzzy", "--out", str(tmp_path / "c")],
        ["simulate", plant, "--ts", "2"],
    ):
        capsys.readouterr()
        assert main([*cmd, "--inverse", str(inv)]) == 2
        err = capsys.readouterr().err
        assert "has order 2, the plant 1" in err and "--order 1" in err


def test_compare_refuses_an_inverse_that_is_not_a_fuzzy_inverse_of_the_plant():
    import casadi as ca
    import pytest

    from nimc_toolbox.controllers import ExactInverse
    from nimc_toolbox.exceptions import InvalidParameterError
    from nimc_toolbox.experiments import compare
    from nimc_toolbox.filters import design_filter
    from nimc_toolbox.plants import Plant

    plant = Plant(
        lambda d, u, p: d[1] + d[0] - u[0] * (1 + 0.3 * ca.tanh(u[0])), order=1,
        outputs=["h"], inputs=["q"], parameters={}, operating_range=[(-0.5, 0.5)],
    )  # fmt: skip
    F = design_filter(2.0, None, order=1)
    with pytest.raises(InvalidParameterError, match="inverse must be a FuzzyInverse, got Exact"):
        compare(plant, F, "square", inverse=ExactInverse(plant), progress=False)


def test_identify_chooses_window_and_terms_by_the_loop_when_asked(tmp_path, capsys, monkeypatch):
    import nimc_toolbox.cli._identify as cli_identify

    seen = {}
    real = cli_identify.identify_from_data

    def spy(*args, **kw):
        seen.update(kw)
        return real(*args, **kw)

    monkeypatch.setattr(cli_identify, "identify_from_data", spy)
    log = tmp_path / "log.csv"
    _write_log(log)
    rc = main(["identify", str(log), "--input", "q", "--output", "h", "--filter-ts", "2",
               "--order", "1", "--select", "loop", "--out", str(tmp_path / "i.npz")])  # fmt: skip
    assert rc == 0 and seen["select"] == "loop" and seen["n_mf"] == "auto"
    assert main(["identify", str(log), "--input", "q", "--output", "h", "--filter-ts", "2",
                 "--n-mf", "x", "--out", str(tmp_path / "j.npz")]) == 2  # fmt: skip
    assert "--n-mf must be a whole number or auto" in capsys.readouterr().err


def test_identify_flags_a_log_short_of_the_region_given(tmp_path, capsys):
    log = tmp_path / "log.csv"
    _write_log(log)
    h = np.loadtxt(log, delimiter=",", skiprows=1)[:, 2]
    lo, hi = np.percentile(h, [1, 99])
    wide = f"{lo - (hi - lo):.6g}:{hi + (hi - lo):.6g}"  # three times the logged span
    rc = main(["identify", str(log), "--input", "q", "--output", "h", "--filter-ts", "2",
               "--order", "1", f"--region={wide}", "--out", str(tmp_path / "i.npz"),
               "--json", str(tmp_path / "id.json")])  # fmt: skip
    assert rc == 0
    report = json.loads((tmp_path / "id.json").read_text())
    assert 0.25 < report["region_span_share"][0] < 0.4
    assert "of the region for 'h'" in capsys.readouterr().out
    assert main(["identify", str(log), "--filter-ts", "2", "--region", "1:0",
                 "--out", str(tmp_path / "j.npz")]) == 2  # fmt: skip


def test_identify_refuses_an_existing_out_before_any_work(tmp_path, capsys, monkeypatch):
    import nimc_toolbox.cli._identify as cli_identify

    def never(*args, **kwargs):
        raise AssertionError("identified before checking --out")

    monkeypatch.setattr(cli_identify, "identify_from_data", never)
    log = tmp_path / "log.csv"
    _write_log(log, n=300)
    mine = tmp_path / "mine.npz"
    mine.write_bytes(b"the user's own file")
    rc = main(["identify", str(log), "--input", "q", "--output", "h", "--filter-ts", "2",
               "--order", "1", "--out", str(mine)])  # fmt: skip
    assert rc == 2
    err = capsys.readouterr().err
    assert "--out" in err and "already exists" in err and "--overwrite" in err
    assert mine.read_bytes() == b"the user's own file"
