"""Every example runs with plotting off and gives the result it claims."""

import importlib.util
from pathlib import Path

import pytest

EXAMPLES = sorted(
    p
    for p in (Path(__file__).parents[1] / "examples").glob("*.py")
    if p.stem not in ("adaptive_tables", "sweep_inverted_pendulum")
)  # adaptive_tables runs on one plant below: all four take minutes; the sweep's 20 x 20
# map takes minutes too (tests/experiments/test_sweep.py runs it on a tiny grid)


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
