"""Every example runs with plotting off and gives the result it claims."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

LONG = {"adaptive_tables", "compare_own_plants", "new_user_plants", "sweep_inverted_pendulum"}
"""Examples that take minutes: run on a subset below (the sweep in tests/experiments)."""
EXAMPLES = sorted(
    p for p in (Path(__file__).parents[1] / "examples").glob("*.py") if p.stem not in LONG
)


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_there_are_examples():
    assert EXAMPLES


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_example_runs_without_plots(path):
    result = load(path).main(plot=False)
    assert isinstance(result, dict) and result


def test_fbf_identification_learns_the_inverse():
    result = load(Path(__file__).parents[1] / "examples" / "fbf_identification.py").main(plot=False)
    assert result["rms"] < 0.1 * result["u_std"]
    assert result["rms_rls"] < result["rms"]


def test_filter_design_example_meets_the_spec_the_seed_misses():
    result = load(Path(__file__).parents[1] / "examples" / "filter_design.py").main(plot=False)
    assert result["seed_settling"] > 1.5 * 1.05
    assert abs(result["exact_settling"] - 1.5) < 1.5e-3
    assert abs(result["v_final"] - 1.0) < 0.02


def test_user_plant_example_inverts_both_plants():
    result = load(Path(__file__).parents[1] / "examples" / "user_plant.py").main(plot=False)
    assert result["duffing"] < 1e-4
    assert result["cubic_actuator"] < 1e-4


def test_nimc_exact_inverse_example_shows_both_formulations():
    r = load(Path(__file__).parents[1] / "examples" / "nimc_exact_inverse.py").main(plot=False)
    assert r["seed formulation, seed discretisation"] < 1e-20
    assert r["robust formulation, cvodes (ZOH)"] < 1e-6
    assert (
        r["seed formulation, cvodes (ZOH) max|u|"]
        > 100 * r["robust formulation, cvodes (ZOH) max|u|"]
    )


def test_adaptive_tables_example_on_the_pendulum():
    module = load(Path(__file__).parents[1] / "examples" / "adaptive_tables.py")
    out = module.main(plants=["pendulum"])
    assert (
        out["dissertation pendulum 4.3"].startswith("diverged")
        and "->" in out["dissertation pendulum 4.3"]
    )
    assert not out["dissertation pendulum 4.3"].split(" -> ")[1].startswith("diverged")


def test_walkthrough_on_an_own_plant():
    r = load(Path(__file__).parents[1] / "examples" / "walkthrough_own_plant.py").main(plot=False)
    assert r["fuzzy NIMC"] < 10 * r["exact-inverse NIMC"]
    assert r["stiff adaptive"] < r["stiff fixed"]


def check_own_plant(res, controllers):
    """The issue's bar for a user's own plant, on one Comparison."""
    exact = max(res.row("nominal", "exact").mse)
    assert exact < 1e-6
    assert max(res.row("nominal", "fuzzy").mse) < 10 * exact
    assert max(res.row("drifted", "adaptive").mse) < max(res.row("drifted", "fuzzy").mse)
    for row in res.rows:
        if row.controller in ("exact", "fuzzy", "adaptive"):
            assert max(row.chatter) <= 0.1, (row.plant, row.controller, row.chatter)
        assert not row.diverged and all(map(np.isfinite, row.mse)), (row.plant, row.controller)
    assert {r.controller for r in res.rows} == set(controllers)


def test_own_plants_example_on_the_nimc_controllers():
    module = load(Path(__file__).parents[1] / "examples" / "compare_own_plants.py")
    nimc = ("exact", "fuzzy", "adaptive")
    results = module.main(plot=False, t_final=10.0, controllers=nimc)
    for res in results.values():
        check_own_plant(res, nimc)


@pytest.mark.slow
def test_own_plants_example_with_every_controller(tmp_path):
    module = load(Path(__file__).parents[1] / "examples" / "compare_own_plants.py")
    results = module.main(plot=False, out=tmp_path)
    for name, res in results.items():
        check_own_plant(res, ("exact", "fuzzy", "adaptive", "pidflc", "pid", "nmpc"))
        assert (tmp_path / name / "report.md").exists()


def test_the_adaptive_nimc_in_c_example_gives_the_python_inputs():
    import shutil

    if shutil.which("gcc") is None and shutil.which("cc") is None:
        pytest.skip("no C compiler: the example runs the Python path only")
    r = load(Path(__file__).parents[1] / "examples" / "adaptive_nimc_in_c.py").main(
        plot=False, t_final=5.0
    )
    assert r["events"] >= 4  # the RLS acted on the mismatched plant
    assert r["max_du"] < 1e-9 and r["max_dy"] < 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hours", "saturating", "si_small"])
def test_new_user_plants_meet_issue_25(name):
    """compare's defaults: fuzzy within 10x the exact inverse (or < 1e-4); adaptive at or
    below fixed on the drifted plant; nothing diverges."""
    module = load(Path(__file__).parents[1] / "examples" / "new_user_plants.py")
    nmse = module.run(name)["nmse"]
    assert all(np.isfinite(v) for v in nmse.values())
    assert nmse["nominal", "fuzzy"] <= max(10 * nmse["nominal", "exact"], 1e-4)
    assert nmse["drifted", "adaptive"] <= nmse["drifted", "fuzzy"]


def test_noisy_micro_stage_adaptive_as_good_as_fixed_under_noise_sd():
    r = load(Path(__file__).parents[1] / "examples" / "noisy_micro_stage.py").main(plot=False)
    aware, fixed = r["mse adaptive, noise_sd=0.0001"], r["mse fixed, noise_sd=0.0001"]
    assert aware <= 1.5 * fixed
    assert aware < r["mse adaptive, noise_sd=None"] / 100
