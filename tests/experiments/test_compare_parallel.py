"""compare's worker process: the same rows as one process, and a typed error when it fails."""

import json
import os
import time
import warnings

import numpy as np
import pytest

from nimc_toolbox import compare
from nimc_toolbox.exceptions import InvalidParameterError, NimcError, WorkerError
from nimc_toolbox.experiments.comparison._parallel import Task, TaskPool, default_workers
from nimc_toolbox.filters import design_filter
from nimc_toolbox.references import square

from ..own_plants import readme_tank

forking = pytest.mark.skipif(default_workers() < 2, reason="no fork or one core")


def _worker_took_one(pool: TaskPool, timeout: float = 30.0) -> None:
    """Wait until the worker has claimed a task (so the test does not race its start)."""
    end = time.monotonic() + timeout
    while not any(pool._owner[i] == 1 for i in range(len(pool.tasks))):
        assert time.monotonic() < end, "the worker never took a task"
        time.sleep(0.01)


def _fields(row):
    """A row's numbers without its clocks (wall times, the NMPC's solve times)."""
    out = {k: v for k, v in row.__dict__.items() if k not in ("seconds", "seconds_per_sample")}
    if out.get("solver") is not None:
        out["solver"] = {k: v for k, v in out["solver"].items() if "time" not in k}
    return out


def _same(a, b) -> bool:
    try:
        return np.array_equal(np.asarray(a, float), np.asarray(b, float), equal_nan=True)
    except (TypeError, ValueError):
        return a == b


@forking
def test_two_processes_give_the_rows_of_one():
    """Identification, tuning and runs over two processes: every number as in one.

    The fuzzy and adaptive rows run on the identified inverse, which reaches the
    worker by pickle (all six controllers on three plants were checked the same way:
    benchmarks/README.md).
    """
    kw = {
        "drift": {"k": 0.9},
        "dt": 0.02,
        "t_final": 2.0,
        "progress": False,
        "controllers": ("exact", "fuzzy", "adaptive", "pid", "nmpc"),
    }
    args = (readme_tank(), design_filter(2.0, order=1), square(0.8, 1.6, 4.0))
    one = compare(*args, workers=1, **kw)
    two = compare(*args, workers=2, **kw)
    assert [(r.plant, r.controller) for r in two.rows] == [
        (r.plant, r.controller) for r in one.rows
    ]
    for a, b in zip(one.rows, two.rows, strict=True):
        fa, fb = _fields(a), _fields(b)
        assert fa.keys() == fb.keys()
        assert [k for k in fa if not _same(fa[k], fb[k])] == [], (a.plant, a.controller)
    for key, res in one.runs.items():
        np.testing.assert_array_equal(res.u, two.runs[key].u)
        np.testing.assert_array_equal(res.y, two.runs[key].y)
    assert two.design["pid"]["gains"] == one.design["pid"]["gains"]
    assert list(two.design) == list(one.design)
    assert two.settings == one.settings


def test_the_default_workers_are_recorded_in_the_result_and_the_report(tmp_path):
    args = (readme_tank(), design_filter(2.0, order=1), square(0.8, 1.6, 4.0))
    res = compare(
        *args, dt=0.02, t_final=2.0, controllers=("exact",), progress=False, out=tmp_path / "r"
    )
    n = default_workers()
    assert res.workers == n
    assert json.loads((tmp_path / "r" / "results.json").read_text())["workers"] == n
    assert f"({n} process" in (tmp_path / "r" / "report.md").read_text()


@forking
def test_the_workers_asked_for_are_recorded():
    args = (readme_tank(), design_filter(2.0, order=1), square(0.8, 1.6, 4.0))
    kw = {"dt": 0.02, "t_final": 1.0, "controllers": ("exact", "pid"), "progress": False}
    assert compare(*args, workers=2, **kw).workers == 2
    assert compare(*args, workers=1, **kw).workers == 1


def test_workers_is_checked():
    with pytest.raises(InvalidParameterError, match="workers"):
        compare(readme_tank(), design_filter(2.0, order=1), square(0.8, 1.6, 4.0), workers=0)


@forking
def test_the_worker_takes_tasks_and_each_runs_once(tmp_path):
    log = tmp_path / "ran.txt"

    def task(i: int) -> tuple[int, int]:
        with log.open("a") as f:  # both processes append: each task must appear once
            f.write(f"{i}\n")
        time.sleep(0.02)
        return i, os.getpid()

    tasks = [Task(f"t{i}", lambda i=i: task(i)) for i in range(8)]
    with TaskPool(tasks, 2) as pool:
        _worker_took_one(pool)
        out = pool.finish()
    assert sorted(out) == list(range(8))
    assert all(out[i][0] == i for i in out)
    assert sorted(int(x) for x in log.read_text().split()) == list(range(8))
    pids = {pid for _, pid in out.values()}
    assert pids - {os.getpid()}, "no task ran in the worker"


def test_one_worker_runs_everything_here():
    tasks = [Task(f"t{i}", lambda i=i: (i, os.getpid())) for i in range(3)]
    with TaskPool(tasks, 1) as pool:
        out = pool.finish()
    assert {pid for _, pid in out.values()} == {os.getpid()}


def _raise() -> None:
    raise InvalidParameterError("bad gain")


@forking
@pytest.mark.parametrize(
    ("run", "match"),
    [
        (_raise, "drifted pid.*bad gain"),
        (lambda: os._exit(3), r"exit code 3.*drifted pid"),
        (lambda: lambda: 0, "drifted pid.*pickle"),
    ],
    ids=["raises", "dies", "unpicklable"],
)
def test_a_failing_worker_is_a_typed_error_naming_the_task(run, match):
    tasks = [Task("drifted pid", run)]
    with TaskPool(tasks, 2) as pool:
        _worker_took_one(pool)
        with pytest.raises(WorkerError, match=match) as info:
            pool.finish()
    assert isinstance(info.value, NimcError)
    if run is _raise:
        assert isinstance(info.value.__cause__, InvalidParameterError)


@forking
def test_the_workers_warnings_are_shown_here():
    def warn() -> int:
        warnings.warn("from the worker", UserWarning, stacklevel=1)
        return 1

    with TaskPool([Task("w", warn)], 2) as pool:
        _worker_took_one(pool)
        with pytest.warns(UserWarning, match="from the worker"):
            assert pool.finish() == {0: 1}


def test_the_cli_takes_workers(tmp_path, capsys):
    from nimc_toolbox.cli import main

    plant_file = tmp_path / "tank.py"
    plant_file.write_text(
        "import casadi as ca\nfrom nimc_toolbox.plants import Plant\n"
        "tank = Plant(lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0)) - 0.8 * u,"
        " order=1, outputs=['h'], inputs=['q'], parameters={'k': 0.5},"
        " operating_range=[(0.8, 1.6)], input_range=[(0.0, float('inf'))])\n"
    )
    args = ["compare", f"{plant_file}:tank", "--ts", "2", "--controllers", "exact"]
    args += ["--t-final", "1", "--no-progress"]
    assert main([*args, "--workers", "0"]) == 2
    assert "workers must be" in capsys.readouterr().err
    assert main([*args, "--workers", "1"]) == 0
    assert "| nominal | exact-inverse NIMC |" in capsys.readouterr().out


@forking
def test_late_tasks_get_the_published_payload_in_both_processes():
    early = [Task("e", lambda: os.getpid())]
    late = [Task(f"l{i}", lambda x, i=i: (x["k"] + i, os.getpid())) for i in range(4)]
    with TaskPool(early, 2, late=late) as pool:
        _worker_took_one(pool)
        pool.publish({"k": 10})
        out = pool.finish()
    assert [out[i][0] for i in range(1, 5)] == [10, 11, 12, 13]
    assert out[0] != os.getpid()  # the worker took the early task


def test_late_tasks_need_a_payload():
    with TaskPool([], 1, late=[Task("l", lambda x: x)]) as pool:
        with pytest.raises(WorkerError, match="never published"):
            pool.finish()
    with TaskPool([], 1, late=[Task("l", lambda x: x)]) as pool:
        pool.publish(5)
        assert pool.finish() == {0: 5}


@forking
def test_a_payload_that_does_not_pickle_keeps_the_late_tasks_here():
    early = [Task("e", lambda: os.getpid())]
    late = [Task(f"l{i}", lambda f, i=i: (f(i), os.getpid())) for i in range(3)]
    with TaskPool(early, 2, late=late) as pool:
        _worker_took_one(pool)
        pool.publish(lambda i: i * 2)  # a lambda: no pickle
        out = pool.finish()
    assert [out[i] for i in range(1, 4)] == [(0, os.getpid()), (2, os.getpid()), (4, os.getpid())]
