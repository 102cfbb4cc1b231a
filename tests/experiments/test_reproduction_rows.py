"""One full Table 4.2/4.3 row per plant, rerun, against the run the README quotes.

``tests/data/reproduction_results.json`` is the snapshot of the full ``nimc reproduce``
whose numbers the README and docs print (``test_readme_figures.py`` checks that they
print it). Here one whole row per plant, every controller of the reproduction but the
NMPC, 20 s as in the reproduction, is rerun in the dissertation setting and must give
the snapshot's outcome and MSEs: a change of the code that moves the README's numbers
fails here, in the default run.

The cheapest faithful way: the dissertation setting (its plant step costs a fraction of
cvodes'), and for the robot the fuzzy inverse identified once and kept in
``tests/data/robot_inverse_dissertation.npz`` (its two 3125-rule least-squares fits are
most of a minute; the slow test checks the file against a fresh identification). The
file keeps the fitted FBF parameters, not the fit's 3125 × 3125 RLS covariances: the
runs never read them (the non-adaptive loop does not learn; ``Adaptation()`` resets the
covariance to 1000 I at the start of a run). Regenerate it with
``python tests/experiments/test_reproduction_rows.py --write``.
"""

import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from nimc_toolbox.controllers import FuzzyInverse
from nimc_toolbox.experiments import (
    SETTINGS,
    Scenario,
    build_controller,
    identify_for,
    plant_spec,
)
from nimc_toolbox.experiments.reproduction._reproduction import run_engine, run_scenario
from nimc_toolbox.fuzzy import FBFRegressor

DATA = Path(__file__).parents[1] / "data"
SNAPSHOT = json.loads((DATA / "reproduction_results.json").read_text())
ROBOT = DATA / "robot_inverse_dissertation.npz"
ROWS = {  # plant -> the row rerun (dissertation setting)
    "inverted_pendulum": "4.3",
    "pendulum": "4.2",
    "van_der_pol": "4.3",
    "cylindrical_robot": "4.2",
}
CONTROLLERS = ("fuzzy", "adaptive", "exact", "pidflc", "pid")
COVARIANCE = 1000.0


def write_robot_inverse(path=ROBOT):
    """Identify the robot's inverse as the reproduction does and keep its FBF parameters."""
    with threadpool_limits(limits=1):
        ident = identify_for(plant_spec("cylindrical_robot"), "dissertation")
    inv = ident.inverse
    arrays = {}
    metas = []
    for k, model in enumerate(inv.models):
        meta, state = model.get_state()
        metas.append(meta)
        for name, value in state.items():
            if name != "Q_":
                arrays[f"{name}{k}"] = value
    arrays["meta"] = np.array(json.dumps({"models": metas, "structure": inv.structure}))
    np.savez_compressed(path, **arrays)


def load_robot_inverse(path=ROBOT):
    """The kept robot inverse as a FuzzyInverse (RLS covariances set to 1000 I)."""
    data = np.load(path)
    models = []
    meta_all = json.loads(str(data["meta"]))
    for k, meta in enumerate(meta_all["models"]):
        arrays = {
            n: data[f"{n}{k}"] for n in ("input_range_", "theta_", "cond_", "fit_residual_rms_")
        }
        arrays["Q_"] = COVARIANCE * np.eye(arrays["theta_"].size)
        models.append(FBFRegressor.from_state(meta["params"], arrays, {**meta, **arrays}))
    structure = [[tuple(e) for e in s] for s in meta_all["structure"]]
    return FuzzyInverse(models, 2, 2, structure)


def snapshot_run(setting, table, plant, controller):
    (s,) = [
        r
        for r in SNAPSHOT["runs"]
        if (r["setting"], r["table"], r["plant"], r["controller"])
        == (setting, table, plant, controller)
    ]
    return s


def _rtol(plant, ctrl):
    """1e-6, but 1e-5 for the robot's learned rows: the kept inverse is one fit, the
    snapshot's run another, of a rank-deficient regressor (rank 3034 of 3125, the
    minimum-norm solution, theta's norm 2.8e10) whose round-off moves this row's MSE by
    9.6e-7 (a one-process reproduce) to 1.8e-6 (its two-process run) relative."""
    return 1e-5 if plant == "cylindrical_robot" and ctrl in ("fuzzy", "adaptive") else 1e-6


@pytest.mark.parametrize("plant", list(ROWS))
def test_one_full_row_per_plant_gives_the_numbers_the_readme_prints(plant):
    table, setting = ROWS[plant], "dissertation"
    with threadpool_limits(limits=1):  # as the reproduction runs them
        if plant == "cylindrical_robot":
            ident = SimpleNamespace(inverse=load_robot_inverse())
        else:
            ident = identify_for(plant_spec(plant), setting)
        sc = Scenario(plant, table)
        for ctrl in CONTROLLERS:
            c = build_controller(ctrl, sc, setting, ident)
            res = run_scenario(sc.plant, c, sc, SETTINGS[setting][1], run_engine(ctrl))
            want = snapshot_run(setting, table, plant, ctrl)
            assert res.diverged == want["diverged"], ctrl
            if res.diverged:
                assert res.t_diverged == pytest.approx(want["t_diverged"], abs=1e-9), ctrl
            else:
                np.testing.assert_allclose(
                    res.mse, want["mse"], rtol=_rtol(plant, ctrl), err_msg=ctrl
                )


@pytest.mark.slow
def test_the_kept_robot_inverse_is_what_the_identification_gives(tmp_path):
    write_robot_inverse(tmp_path / "fresh.npz")
    fresh, kept = load_robot_inverse(tmp_path / "fresh.npz"), load_robot_inverse()
    assert fresh.structure == kept.structure
    for a, b in zip(fresh.models, kept.models, strict=True):
        np.testing.assert_allclose(a.theta_, b.theta_, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(a.input_range_, b.input_range_, rtol=1e-12)


if __name__ == "__main__" and "--write" in sys.argv:
    write_robot_inverse()
