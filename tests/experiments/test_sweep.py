"""Parameter sweeps on Dask: serial = cluster bit for bit, resumable, failures recorded."""

import importlib.util
import os
import sys
import threading
from pathlib import Path

import cloudpickle
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from distributed import Client, LocalCluster

from nimc_toolbox.cli import main
from nimc_toolbox.controllers import NIMC, Adaptation
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.experiments import (
    Fresh,
    SweepResult,
    build_controller,
    grid_points,
    load_sweep,
    plant_spec,
    plot_sweep,
    sample_points,
    scenario,
    sweep,
)
from nimc_toolbox.experiments.sweeps._engine import WORKER_ENV, batches, default_batch_size
from nimc_toolbox.experiments.sweeps._report import findings, stable_ranges
from nimc_toolbox.experiments.sweeps._tasks import SweepSettings, plant_identity, task_key

if __name__ in sys.modules:  # the workers cannot import this file: ship its classes by value
    cloudpickle.register_pickle_by_value(sys.modules[__name__])

EXAMPLE = Path(__file__).parents[2] / "examples" / "sweep_inverted_pendulum.py"
GRID = {"m": [0.1, 3.0], "M": [1.0, 12.0]}
SHORT = {"t_final": 1.5, "dt": 0.02, "progress": False}


class Broken:
    """A controller factory that raises."""

    def __call__(self):
        raise ValueError("no controller today")


class InterruptAt:
    """Wraps a factory; the n-th call raises KeyboardInterrupt once (counted in files)."""

    def __init__(self, inner, folder, n):
        self.inner, self.folder, self.n = inner, str(folder), n

    def __call__(self):
        folder = Path(self.folder)
        calls = len(list(folder.glob("call-*")))
        (folder / f"call-{calls}").touch()
        if calls + 1 == self.n and not (folder / "interrupted").exists():
            (folder / "interrupted").touch()
            raise KeyboardInterrupt
        return self.inner()


class DieOnce:
    """Wraps a factory; the first call anywhere kills its process (a marker file)."""

    def __init__(self, inner, marker):
        self.inner, self.marker = inner, str(marker)

    def __call__(self):
        if not os.path.exists(self.marker):
            Path(self.marker).touch()
            os._exit(1)
        return self.inner()


@pytest.fixture(scope="module")
def nominal():
    return plant_spec("inverted_pendulum").plant("4.1")


@pytest.fixture(scope="module")
def factories():
    """Exact NIMC, the tuned PID-FLC and a small (27-rule) adaptive fuzzy NIMC."""
    sc = scenario("4.1/inverted_pendulum")
    F = sc.spec.filter
    recipe = IdentificationRecipe.dissertation(n_samples=400, n_mf=3)
    inverse = identify(sc.plant, F, recipe).inverse
    return {
        "exact": Fresh(build_controller("exact", sc, "realistic")),
        "pidflc": Fresh(build_controller("pidflc", sc, "realistic")),
        "adaptive": Fresh(NIMC(F, inverse, adaptation=Adaptation())),
    }


@pytest.fixture(scope="module")
def client():
    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            env=dict(WORKER_ENV),
        ) as cluster,
        Client(cluster) as c,
    ):
        yield c


def numeric(df: pd.DataFrame) -> pd.DataFrame:
    """Everything but the run times."""
    return df.drop(columns=["seconds"])


def test_grid_is_full_factorial_last_parameter_fastest():
    pts = grid_points({"m": [1, 2], "M": [3, 4, 5]})
    assert len(pts) == 6
    assert pts[:2] == [{"m": 1.0, "M": 3.0}, {"m": 1.0, "M": 4.0}]
    with pytest.raises(InvalidParameterError, match="list of values"):
        grid_points({"m": 0.1})


def test_samples_are_seeded_and_inside_the_ranges():
    a = sample_points({"m": (0.1, 3.0), "M": (0.5, 20.0, "log")}, 12, seed=3)
    b = sample_points({"m": (0.1, 3.0), "M": (0.5, 20.0, "log")}, 12, seed=3)
    c = sample_points({"m": (0.1, 3.0), "M": (0.5, 20.0, "log")}, 12, seed=4, sampler="lhs")
    assert a == b and a != c
    m = np.array([p["m"] for p in a])
    M = np.array([p["M"] for p in a])
    assert np.all((0.1 <= m) & (m <= 3.0)) and np.all((0.5 <= M) & (M <= 20.0))
    with pytest.raises(InvalidParameterError, match="low, high"):
        sample_points({"m": (0.1,)}, 4)


def test_task_key_is_the_definition_of_the_task(nominal):
    pid, sid = plant_identity(nominal), SweepSettings(t_final=2.0).identity()
    k = task_key(pid, {"m": 0.5, "M": 2.0}, "exact", sid)
    assert k == task_key(pid, {"M": 2.0, "m": 0.5}, "exact", sid)  # order does not matter
    assert k != task_key(pid, {"m": 0.5, "M": 2.0}, "fuzzy", sid)
    assert k != task_key(pid, {"m": 0.5, "M": 2.0}, "exact", SweepSettings(dt=0.02).identity())
    assert k != task_key(pid, {"m": 0.5 + 1e-15, "M": 2.0}, "exact", sid)


def test_batches_deal_every_task_once():
    tasks = list(range(10))
    parts = batches(tasks, 3)
    assert len(parts) == 4 and sorted(t for p in parts for t in p) == tasks
    assert default_batch_size(1600, 2) == 32 and default_batch_size(16, 2) == 1


def test_serial_sweep_table_records_a_raising_task(nominal, factories):
    res = sweep(
        nominal,
        {"exact": factories["exact"], "broken": Broken()},
        GRID,
        client="serial",
        **SHORT,
    )
    assert isinstance(res, SweepResult) and res.workers == 1 and res.ran == 8
    t = res.table
    assert list(t["index"]) == list(range(8))
    assert list(t["controller"]) == ["exact", "broken"] * 4
    broken = t[t["controller"] == "broken"]
    assert broken["failed"].all() and not broken["diverged"].any()
    assert (broken["cause"] == "ValueError: no controller today").all()
    assert broken["mse_theta"].isna().all()
    exact = t[t["controller"] == "exact"]
    assert not exact["failed"].any()
    # the Table 4.1 plant is tracked; a 12 kg cart makes the exact (4.1-designed) NIMC fall
    nominal_row = exact[(exact["m"] == 0.1) & (exact["M"] == 1.0)].iloc[0]
    assert not nominal_row["diverged"] and nominal_row["mse_theta"] < 1e-4
    for col in ("u_peak_u", "u_rms_u", "u_tv_u", "chatter_u", "saturated_u"):
        assert np.isfinite(exact[col]).all()


def test_two_worker_cluster_equals_serial_bit_for_bit(nominal, factories, client, tmp_path):
    ctrls = {**factories, "broken": Broken()}
    serial = sweep(nominal, ctrls, GRID, client="serial", **SHORT)
    cluster = sweep(nominal, ctrls, GRID, client=client, out=tmp_path, batch_size=3, **SHORT)
    assert cluster.workers == 2
    pd.testing.assert_frame_equal(numeric(serial.table), numeric(cluster.table), check_exact=True)
    adaptive = serial.table[serial.table["controller"] == "adaptive"]
    events = adaptive["stability_events"] + adaptive["large_error_events"]
    assert (events > 0).any()  # the adaptation (RLS, BLAS) ran
    back = pd.read_parquet(cluster.paths["parquet"])
    pd.testing.assert_frame_equal(numeric(back), numeric(serial.table), check_exact=True)
    assert len(list((tmp_path / "parts").glob("part-*.parquet"))) == 6  # 16 runs, 3 a batch
    csv = pd.read_csv(cluster.paths["csv"])
    assert len(csv) == 16 and set(csv["controller"]) == set(ctrls)


def test_a_worker_that_dies_has_its_task_retried(nominal, factories, client, tmp_path):
    marker = tmp_path / "died"
    ctrls = {"exact": factories["exact"], "dies": DieOnce(factories["exact"], marker)}
    res = sweep(nominal, ctrls, {"m": [0.1], "M": [1.0, 3.0]}, client=client, **SHORT)
    assert marker.exists()  # a worker process did die
    assert not res.table["failed"].any()
    t = res.table
    exact, dies = (t.loc[t["controller"] == c, "mse_theta"].to_numpy() for c in ("exact", "dies"))
    assert np.array_equal(exact, dies)


def test_an_interrupted_sweep_resumes_with_only_the_missing_tasks(nominal, factories, tmp_path):
    calls = tmp_path / "calls"
    calls.mkdir()
    ctrls = {"exact": factories["exact"], "pidflc": InterruptAt(factories["pidflc"], calls, 3)}
    kw = {"client": "serial", "out": tmp_path / "out", "batch_size": 2, **SHORT}
    with pytest.raises(KeyboardInterrupt):
        sweep(nominal, ctrls, GRID, **kw)
    parts = list((tmp_path / "out" / "parts").glob("part-*.parquet"))
    assert len(parts) >= 1  # the batches before Ctrl-C are kept
    resumed = sweep(nominal, ctrls, GRID, **kw)
    assert resumed.reused == 2 * len(parts) and resumed.ran == 8 - resumed.reused
    whole = sweep(nominal, ctrls, GRID, client="serial", **SHORT)
    pd.testing.assert_frame_equal(numeric(resumed.table), numeric(whole.table), check_exact=True)
    again = sweep(nominal, ctrls, GRID, **kw)  # nothing left to run
    assert again.ran == 0 and again.reused == 8


def test_refusals_before_any_run(nominal, factories, tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(InvalidParameterError, match="no sweep wrote"):
        sweep(nominal, factories, GRID, client="serial", out=foreign, **SHORT)
    with pytest.raises(InvalidParameterError, match="picklable"):
        lock = threading.Lock()
        sweep(nominal, {"x": lambda: lock}, GRID, client="serial", **SHORT)
    with pytest.raises(InvalidParameterError, match="unknown parameter"):
        sweep(nominal, factories, {"mass": [1.0]}, client="serial", **SHORT)
    with pytest.raises(InvalidParameterError):
        sweep(nominal, factories, {"m": [-1.0]}, client="serial", **SHORT)
    with pytest.raises(InvalidParameterError, match="factory"):
        sweep(nominal, {"x": 3}, GRID, client="serial", **SHORT)


def test_report_and_maps_are_computed_from_the_table(nominal, factories, tmp_path):
    res = sweep(
        nominal,
        {"exact": factories["exact"], "pidflc": factories["pidflc"]},
        GRID,
        client="serial",
        out=tmp_path,
        **SHORT,
    )
    md = res.paths["report"].read_text()
    f = findings(res)
    exact = next(r for r in f["summary"] if r["controller"] == "exact")
    assert f"| exact | {exact['stable']}/4 |" in md
    ranges = stable_ranges(res)
    assert set(ranges) == {0.1, 3.0}
    assert all(v in ("all", "none", "1", "12") for row in ranges.values() for v in row.values())
    assert "| 4.1 | m = 0.1, M = 1 | m = 0.1, M = 1 |" in md  # Table 4.1 lies on the grid
    assert res.paths["map"].stat().st_size > 10_000
    assert "data:image/png;base64" in res.paths["html"].read_text()
    loaded = load_sweep(tmp_path)
    pd.testing.assert_frame_equal(loaded.table, res.table, check_exact=True)
    assert loaded.grid == res.grid and loaded.settings.t_final == res.settings.t_final
    three = sweep(
        nominal,
        {"exact": factories["exact"]},
        {"m": (0.1, 3.0), "M": (1.0, 12.0), "l": (0.2, 0.3)},
        samples=4,
        client="serial",
        **SHORT,
    )
    assert len(three.table) == 4 and three.grid is None
    assert len(plot_sweep(three).axes) >= 3  # one panel per pair
    one = sweep(nominal, {"exact": factories["exact"]}, {"M": [1.0, 2.0]}, client="serial", **SHORT)
    plot_sweep(one, path=tmp_path / "line.png")
    assert (tmp_path / "line.png").exists()
    # on the caller's axes: one per controller and pair, one for a line; others refused
    fig, axs = plt.subplots(1, 3)
    assert plot_sweep(three, ax=axs) is fig and all(a.collections for a in axs)
    fig, ax = plt.subplots()
    assert one.plot(ax=ax) is fig and ax.get_lines()
    with pytest.raises(InvalidParameterError, match="1 x 3 = 3 axes"):
        plot_sweep(three, ax=plt.subplots(1, 2)[1])
    plt.close("all")


def test_cli_sweep_on_a_scheduler_then_resumed_serially(client, tmp_path, capsys):
    out = tmp_path / "map"
    args = ["sweep", "inverted_pendulum", "--param", "m=0.1:3:2", "--param", "M=1,12"]
    args += ["--controllers", "exact,pidflc", "--t-final", "1", "--dt", "0.02", "--no-progress"]
    rc = main([*args, "--scheduler", client.scheduler.address, "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "8 runs (8 now, 0 from earlier parts)" in text and "on 2 worker(s)" in text
    assert (out / "results.parquet").exists() and (out / "report.md").exists()
    assert main([*args, "--serial", "--out", str(out)]) == 0  # same tasks, nothing to run
    assert "8 runs (0 now, 8 from earlier parts)" in capsys.readouterr().out
    assert main(["sweep", "inverted_pendulum", "--param", "m=0.1:3", "--serial"]) == 2
    assert "LOW:HIGH:N" in capsys.readouterr().err
    assert main(["sweep", "inverted_pendulum", "--param", "m=1", "--controllers", "lqr"]) == 2


def _example():
    spec = importlib.util.spec_from_file_location("sweep_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_example_on_a_tiny_grid():
    r = _example().main(plot=False, n=2, t_final=1.0, client="serial", progress=False)
    assert r["points"] == 4 and r["runs"] == 16
    assert set(r["stable"]) == {"exact", "fuzzy", "adaptive", "pidflc"}


@pytest.mark.slow
def test_example_full_map(tmp_path):
    r = _example().main(plot=False, out=str(tmp_path / "map"), progress=False)
    assert r["runs"] == 1600
    assert r["adaptive_not_fuzzy"] > r["fuzzy_not_adaptive"]


def test_a_sweep_of_another_grid_is_refused_by_a_finished_sweeps_folder(
    nominal, factories, tmp_path
):
    """Failed before: the second grid replaced the first one's results without a word."""
    ctrls = {"exact": factories["exact"]}
    out = tmp_path / "out"
    sweep(nominal, ctrls, {"M": [1.0]}, client="serial", out=out, figures=False, **SHORT)
    before = (out / "results.csv").read_bytes()
    with pytest.raises(InvalidParameterError, match="differs in parameters"):
        sweep(nominal, ctrls, {"M": [2.0]}, client="serial", out=out, figures=False, **SHORT)
    with pytest.raises(InvalidParameterError, match="differs in settings"):
        kw = {**SHORT, "t_final": 1.0}
        sweep(nominal, ctrls, {"M": [1.0]}, client="serial", out=out, figures=False, **kw)
    assert (out / "results.csv").read_bytes() == before
    again = sweep(nominal, ctrls, {"M": [1.0]}, client="serial", out=out, figures=False, **SHORT)
    assert again.ran == 0
