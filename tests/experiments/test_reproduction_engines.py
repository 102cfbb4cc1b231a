"""Which engine each reproduction run takes (run_engine) and why."""

import numpy as np
from threadpoolctl import threadpool_limits

from nimc_toolbox.experiments import SETTINGS, Scenario, build_controller, identify_for, plant_spec
from nimc_toolbox.experiments.reproduction import trajectory_digest
from nimc_toolbox.experiments.reproduction._reproduction import (
    PYTHON_PATH_KINDS,
    _RunTask,
    run_engine,
    run_integrator,
    run_scenario,
)


def test_run_engine_choices():
    assert PYTHON_PATH_KINDS == ("fuzzy", "adaptive")
    assert run_engine("fuzzy") == run_engine("adaptive") == "numpy"
    for kind in ("exact", "pid", "pidflc", "nmpc"):
        assert run_engine(kind) == "auto"
    assert run_engine("fuzzy", "seed_literal", 125) == "auto"  # ablation variants compile
    assert run_engine("fuzzy", "seed_literal", 3125) == "numpy"  # but not the robot's RLS
    # nor those whose digests the findings compare with the main runs
    for v in ("a_only", "rls_only", "monitor"):
        assert run_engine("fuzzy", v, 125) == "numpy", v


def test_a_row_where_adaptation_never_acts_stays_bit_identical():
    # Table 4.1 (nominal plant): the adaptive loop never adapts, and the claims call it
    # the same run as the non-adaptive one only on equal digests
    setting, sc = "dissertation", Scenario("pendulum", "4.1", t_final=6.0)
    with threadpool_limits(limits=1):
        ident = identify_for(plant_spec("pendulum"), setting)
        res = {}
        for kind in ("fuzzy", "adaptive", "exact"):
            c = build_controller(kind, sc, setting, ident)
            res[kind] = run_scenario(sc.plant, c, sc, SETTINGS[setting][1], run_engine(kind))
    assert res["adaptive"].events() == []
    assert trajectory_digest(res["fuzzy"]) == trajectory_digest(res["adaptive"])
    assert res["fuzzy"].meta["engine"] == "python"
    assert res["exact"].meta["engine"].startswith("casadi")  # compiled
    assert res["exact"].meta["newton_check"]["ran_on"] == "compiled"
    assert res["exact"].mse[0] < 1e-20  # the exact inverse: round-off
    # an ablation variant through the reproduction's own task: compiled (125 rules)
    task = _RunTask(plant_spec("pendulum"), setting, "4.2", 3.0, "fuzzy", "seed_literal")
    with threadpool_limits(limits=1):
        variant = task(ident)
    assert max(ident.inverse.n_rules) == 125
    assert variant.result.meta["engine"] == "casadi-c-loop"
    # "a only" against the non-adaptive run (Table 4.2, where eq 3.33 never fails): the
    # findings count the rows where the two are bit-identical
    spec = plant_spec("pendulum")
    with threadpool_limits(limits=1):
        a_only = _RunTask(spec, setting, "4.2", 3.0, "fuzzy", "a_only")(ident).result
        none = _RunTask(spec, setting, "4.2", 3.0, "fuzzy", "")(ident).result
    assert all(kind != "stability" for _, kind in a_only.events())
    assert trajectory_digest(a_only) == trajectory_digest(none)


def test_realistic_runs_go_on_rk_checked_and_print_the_cvodes_figures():
    assert run_integrator("dissertation") == "backward_difference"
    assert run_integrator("realistic") == "rk_checked"
    assert SETTINGS["realistic"][1] == "cvodes"  # the identification's integrator
    sc = Scenario("pendulum", "4.2", t_final=5.0)
    runs = {}
    for integ in ("cvodes", run_integrator("realistic")):
        c = build_controller("exact", sc, "realistic")
        runs[integ] = run_scenario(sc.plant, c, sc, integ, run_engine("exact"))
    rk, cv = runs["rk_checked"], runs["cvodes"]
    assert rk.meta["engine"].startswith("casadi") and cv.meta["engine"] == "python"
    assert rk.meta["integrator_check"]["ran_on"] == "rk"
    np.testing.assert_allclose(rk.mse, cv.mse, rtol=1e-6)
    np.testing.assert_allclose(rk.y, cv.y, rtol=0, atol=1e-7)
