"""``reproduce(processes=2)``: the lanes give the serial report, and a failing lane says so."""

import io
import json
import pickle

import pytest

from nimc_toolbox.exceptions import InvalidParameterError, ReproductionLaneError
from nimc_toolbox.experiments import reproduce
from nimc_toolbox.experiments.reproduction import _heavy_lock, _lanes
from nimc_toolbox.experiments.reproduction._lanes import GROUP_SECONDS, plan_lanes, run_lanes
from nimc_toolbox.experiments.reproduction._report_figures import STATIC_UNRUN


def _numbers(path):
    """results.json without what a rerun changes (seconds) and the lanes' count."""
    r = json.loads(path.read_text())
    r.pop("seconds", None)
    r.pop("timings", None)
    r.pop("processes", None)
    for run in r["runs"] + r["variants"]:
        run.pop("seconds")
        run.pop("seconds_per_sample")
    for v in r["identification"].values():
        v.pop("seconds")
    return r


def test_two_lanes_give_the_serial_results_and_figures_bit_for_bit(tmp_path):
    subsets = {
        "settings": ("dissertation",),
        "plants": ("pendulum", "van_der_pol"),
        "tables": ("4.3",),
        "controllers": ("fuzzy", "adaptive"),
    }
    kw = dict(t_final=1.0, progress=False, ablations=False, **subsets)
    serial, p1 = reproduce(tmp_path / "serial", processes=1, **kw)
    lanes, p2 = reproduce(tmp_path / "lanes", processes=2, **kw)
    assert _numbers(p1["json"]) == _numbers(p2["json"])
    assert json.loads(p2["json"].read_text())["processes"] == 2
    assert [(r.setting, r.scenario.name, r.controller) for r in lanes.runs] == [
        (r.setting, r.scenario.name, r.controller) for r in serial.runs
    ]
    assert list(lanes.identification) == list(serial.identification)
    # each lane rendered its own groups' figures; the report wrote those bytes
    written = (p1["json"].parent / "figures").glob("dissertation_*.png")
    runs = {n for n in lanes.figures if n.startswith("dissertation_")}
    assert sorted(runs) == sorted(p.name for p in written) and len(runs) == 2
    # and, when this lane was done first, the chapter-4 figures that need no run
    assert set(lanes.figures) - runs <= set(STATIC_UNRUN)
    for name, png in lanes.figures.items():
        assert (p1["json"].parent / "figures" / name).read_bytes() == png
        assert (p2["json"].parent / "figures" / name).read_bytes() == png
    assert "run figures" in lanes.timings and "run figures" not in serial.timings
    md = p2["markdown"].read_text()
    assert "summed over its 2 processes" in md and "(wall time: " in p1["markdown"].read_text()


def test_plan_lanes_deals_every_group_once_and_keeps_the_robot_fits_apart():
    groups = list(GROUP_SECONDS)
    for figures in (False, True):
        lanes = plan_lanes(groups, 2, figures=figures)
        assert sorted(g for lane in lanes for g in lane) == sorted(groups)
        robot = [i for i, lane in enumerate(lanes) for g in lane if g[1] == "cylindrical_robot"]
        assert sorted(robot) == [0, 1]
        # lane 0 starts with its costliest group, lane 1 ends with its own: the two
        # 3125-rule fits do not overlap
        assert lanes[0][0][1] == "cylindrical_robot" and lanes[1][-1][1] == "cylindrical_robot"
    assert plan_lanes(groups, 1) == [sorted(groups, key=lambda g: -GROUP_SECONDS[g])]
    pinned = [("dissertation", "pendulum")]
    assert pinned[0] in plan_lanes(groups, 2, local=pinned)[0]
    assert plan_lanes([("dissertation", "pendulum")], 3) == [[("dissertation", "pendulum")]]


def test_a_failing_spawned_lane_raises_a_typed_error_naming_its_group(tmp_path):
    # the robot's PID row (no identification) runs here; the unknown setting fails there
    groups = [("realistic", "cylindrical_robot"), ("no-such-setting", "pendulum")]
    options = {"t_final": 0.05, "ablations": False, "tables": ("4.1",), "controllers": ("pid",)}
    with pytest.raises(ReproductionLaneError, match="no-such-setting/pendulum") as info:
        run_lanes(groups, 2, options, None)
    assert "InvalidParameterError" in str(info.value)


def test_a_lane_that_ends_without_results_or_fails_here_is_named(monkeypatch):
    class Ended:  # a spawned lane whose process died: its stream ends
        stdout = io.BytesIO(b"")

        def wait(self):
            return -9

    failures, results = [], {}
    lane = _lanes._Lane((("realistic", "pendulum"),), (), {}, None)
    _lanes._collect(lane, Ended(), None, results, failures)
    assert results == {} and "realistic/pendulum" in str(failures[0])
    assert "exit code -9" in str(failures[0])

    def boom(**kw):
        raise RuntimeError("broken")

    monkeypatch.setattr(_lanes, "reproduce_runs", boom)
    with pytest.raises(ReproductionLaneError, match=r"dissertation/pendulum.*this process.*broken"):
        run_lanes([("dissertation", "pendulum")], 1, {"t_final": 1.0}, None)


def test_lane_messages_round_trip():
    stream = io.BytesIO()
    for message in (("tick", "a run", None), ("done", {("s", "p"): 1}, None)):
        data = pickle.dumps(message)
        stream.write(len(data).to_bytes(8, "little") + data)
    stream.write(b"\x05\x00")  # a cut frame reads as the end
    stream.seek(0)
    assert _lanes._read(stream) == ("tick", "a run", None)
    assert _lanes._read(stream) == ("done", {("s", "p"): 1}, None)
    assert _lanes._read(stream) is None


def test_processes_is_checked(tmp_path):
    with pytest.raises(InvalidParameterError, match="processes"):
        reproduce(tmp_path / "x", processes=0, progress=False)
    with pytest.raises(InvalidParameterError, match="processes must be 1"):
        reproduce(tmp_path / "x", processes=2, workers=2, progress=False)


def test_a_spawned_lanes_warnings_reach_the_caller(monkeypatch):
    class Done:
        stdout = io.BytesIO()

    data = pickle.dumps(("done", {}, [(UserWarning, "from the lane", "x.py", 3)]))
    Done.stdout.write(len(data).to_bytes(8, "little") + data)
    Done.stdout.seek(0)
    lane = _lanes._Lane((("realistic", "pendulum"),), (), {}, None)
    with pytest.warns(UserWarning, match="from the lane"):
        _lanes._collect(lane, Done(), None, {}, [])


def test_merge_puts_the_groups_back_in_the_serial_order_whatever_lane_finished_first():
    from types import SimpleNamespace

    from nimc_toolbox.experiments import Reproduction

    groups = [
        ("dissertation", "pendulum"),
        ("dissertation", "van_der_pol"),
        ("realistic", "pendulum"),
    ]
    parts = {}
    for i, g in reversed(list(enumerate(groups))):  # arrived last first
        rep = Reproduction(runs=[SimpleNamespace(group=g)], timings={"main runs": 1.0 + i})
        rep.identification = {f"{g[0]}/{g[1]}": {}}
        rep.lanes = [{"lane": 2 - i, "groups": [list(g)], "cpu_seconds": 1.0}]
        parts[g] = rep
    out = _lanes._merge(groups, parts, 9.0)
    assert [r.group for r in out.runs] == groups
    assert list(out.identification) == [f"{s}/{p}" for s, p in groups]
    assert out.timings == {"main runs": 6.0} and out.seconds == 9.0
    assert [lane["lane"] for lane in out.lanes] == [0, 1, 2]


def test_the_heavy_lock_makes_the_second_holder_wait_for_the_first(tmp_path):
    """Two holders of the lanes' lock never overlap (flock: two opens conflict even in
    one process); the waiter reports its wait; no path, no lock."""
    import threading

    from nimc_toolbox.experiments.reproduction._heavy_lock import exclusive

    path = tmp_path / "lanes.lock"
    path.write_bytes(b"")
    log, tried = [], threading.Event()

    def second():
        tried.set()
        with exclusive(path) as waited:
            log.append(("second in", waited))

    with exclusive(path) as waited:
        assert waited is not None
        log.append(("first in", waited))
        t = threading.Thread(target=second)
        t.start()
        tried.wait()
        t.join(0.5)  # it cannot get in while the first holds the lock
        log.append(("first out", None))
    t.join()
    assert [e for e, _ in log] == ["first in", "first out", "second in"]
    assert log[-1][1] > 0.0
    with exclusive(None) as waited:
        assert waited is None


def test_the_robot_groups_are_heavy_and_fit_under_the_lock_in_their_lanes(monkeypatch):
    groups = list(GROUP_SECONDS)
    heavy = _lanes.heavy_groups(groups)
    assert sorted(heavy) == [
        ("dissertation", "cylindrical_robot"),
        ("realistic", "cylindrical_robot"),
    ]
    plan = plan_lanes(groups, 2, figures=True)
    assert all(any(g in heavy for g in lane) for lane in plan)  # one in each lane
    seen = []

    def fake_runs(settings, plants, progress, **options):
        from nimc_toolbox.experiments import Reproduction

        seen.append((plants[0], _heavy_lock._FIT_LOCK[0]))  # what fit_lock would take
        return Reproduction()

    monkeypatch.setattr(_lanes, "reproduce_runs", fake_runs)
    lane = _lanes._Lane(
        (("dissertation", "pendulum"), heavy[0]), (), {"t_final": 1.0}, None, False, 0, heavy, "L"
    )
    out = _lanes._run_lane(lane, None)
    assert seen == [("pendulum", None), ("cylindrical_robot", "L")]
    assert _heavy_lock._FIT_LOCK[0] is None  # set back after the group
    assert out[("dissertation", "pendulum")].lanes[0]["lock_wait_seconds"] == {
        "/".join(heavy[0]): 0.0
    }


def test_an_identification_holds_the_fit_lock_its_lane_set(tmp_path, monkeypatch):
    import fcntl
    import os

    from nimc_toolbox.experiments.reproduction import _reproduction

    path = tmp_path / "lanes.lock"
    path.write_bytes(b"")
    held = []

    def fake_identify(spec, setting):
        fd = os.open(path, os.O_RDWR)
        try:  # another holder cannot take the lock while the fit runs
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held.append(False)
            fcntl.flock(fd, fcntl.LOCK_UN)
        except BlockingIOError:
            held.append(True)
        finally:
            os.close(fd)
        raise RuntimeError("stop after the check")

    monkeypatch.setattr(_reproduction, "identify_for", fake_identify)
    task = _reproduction._Identify(_reproduction.plant_spec("pendulum"), "dissertation")
    for where in (path, None):
        with _heavy_lock.heavy_fit(where), pytest.raises(RuntimeError, match="stop"):
            task()
    assert held == [True, False]
