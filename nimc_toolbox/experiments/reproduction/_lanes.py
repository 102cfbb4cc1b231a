"""``nimc reproduce`` on several processes: lanes of (setting, plant) groups, merged in order.

Every run of a (setting, plant) group shares that group's identification and nothing
else, so the groups are independent: :func:`plan_lanes` deals them to ``processes``
lanes by their measured cost (:data:`GROUP_SECONDS`, longest first, each to the
least-loaded lane), the caller's process runs the first lane and a spawned process
each other, and :func:`run_lanes` puts the groups' results back in the serial order.
Each group is :func:`~._reproduction.reproduce_runs` on that group alone (one BLAS
thread per task, as serially), so the merged :class:`~._reproduction.Reproduction` is
the serial one: the same runs in the same order, the same numbers (only the seconds
differ). The noise section runs in the lane of the realistic pendulum, on that group's
inverse, as it does serially.

A lane that fails, or whose process dies, raises :class:`~nimc_toolbox.exceptions.
ReproductionLaneError` naming its groups; the other lanes are stopped.

This module imports only the standard library and the reproduction's own modules.
"""

from __future__ import annotations

import gc
import os
import pickle
import subprocess
import sys
import tempfile
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ..._memory import release_free_memory
from ...exceptions import ReproductionLaneError
from ._heavy_lock import HEAVY_SECONDS, heavy_fit
from ._noise_section import noise_study
from ._report_figures import render_run_figures, render_static_figures
from ._reproduction import Reproduction, reproduce_runs
from ._specs import DISSERTATION_PLANTS, PlantSpec, plant_names, plant_spec, register_plant

__all__ = ["GROUP_SECONDS", "Group", "heavy_groups", "lane_worker", "plan_lanes", "run_lanes"]

Group = tuple[str, str]
"""(setting, plant): one identification and every run that uses it."""

GROUP_SECONDS: dict[Group, float] = {
    ("dissertation", "inverted_pendulum"): 4.8,
    ("dissertation", "pendulum"): 5.3,
    ("dissertation", "van_der_pol"): 4.1,
    ("dissertation", "cylindrical_robot"): 27.3,
    ("realistic", "inverted_pendulum"): 10.7,
    ("realistic", "pendulum"): 15.4,  # and the noise section
    ("realistic", "van_der_pol"): 10.4,
    ("realistic", "cylindrical_robot"): 70.6,
}
"""Cost of a group (its identification, runs, ablations and NMPC), the weights of
:func:`plan_lanes`: the CPU seconds of each group in one full two-process ``nimc
reproduce`` (its printed lanes lines, ``Reproduction.lanes``' ``group_cpu_seconds``;
2026-12-24 16:17, load 1-6 on 2 cores, after the robot's Gram-route fit), less its run
figures (:data:`FIGURE_SECONDS`); only their ratios matter. Measure them again with
``benchmarks/group_seconds.py`` (``--from-log`` on a run's output, or group by group)
when a group's cost changes. A plant not listed counts :data:`DEFAULT_SECONDS`, a
group's run figures :data:`FIGURE_SECONDS` more."""

DEFAULT_SECONDS = 10.0
FIGURE_SECONDS = 2.5
"""The three run figures of a group (Tables 4.1-4.3), in the units of :data:`GROUP_SECONDS`
(estimated: the 24 run figures took 31 s of CPU under cProfile, load 6, with the fixed
layout of :mod:`~._figure_layout`)."""


def plan_lanes(
    groups: Sequence[Group], processes: int, local: Sequence[Group] = (), figures: bool = False
) -> list[list[Group]]:
    """Deal ``groups`` to ``processes`` lanes, longest first, each to the least-loaded lane.

    Parameters
    ----------
    groups : sequence of (setting, plant)
    processes : int
        Number of lanes (>= 1).
    local : sequence of (setting, plant), optional
        Groups that must run in the first lane (this process): those of a plant whose
        record cannot be sent to another process (it does not pickle).
    figures : bool, default False
        The lanes render their groups' run figures (:data:`FIGURE_SECONDS` each).

    Returns
    -------
    list of list of (setting, plant)
        The first lane, then the others (empty lanes dropped but the first), each in
        the order it runs: the first lane its costliest group first, the others
        theirs last, so that the robot's two 3125-rule fits (591 MB each at their
        peak) are not taken at the same time (the summed peak measured 1.1-1.3 GB:
        the first lane's robot runs overlap the second's fit).
    """
    extra = FIGURE_SECONDS if figures else 0.0

    def cost(g: Group) -> float:
        return GROUP_SECONDS.get(g, DEFAULT_SECONDS) + extra

    order = {g: i for i, g in enumerate(groups)}
    loads = [0.0] * max(1, processes)
    lanes: list[list[Group]] = [[] for _ in loads]
    pinned = [g for g in groups if g in set(local)]
    rest = sorted((g for g in groups if g not in set(local)), key=lambda g: (-cost(g), order[g]))
    for g in pinned + rest:
        k = 0 if g in pinned else min(range(len(loads)), key=lambda i: (loads[i], i))
        lanes[k].append(g)
        loads[k] += cost(g)
    return [
        sorted(lane, key=lambda g: (cost(g) if i else -cost(g), order[g]))
        for i, lane in enumerate(lanes)
        if lane or not i
    ]


def heavy_groups(groups: Sequence[Group]) -> tuple[Group, ...]:
    """The groups that cost more than :data:`~._heavy_lock.HEAVY_SECONDS` (the robot's).

    Parameters
    ----------
    groups : sequence of (setting, plant)

    Returns
    -------
    tuple of (setting, plant)
    """
    return tuple(g for g in groups if GROUP_SECONDS.get(g, DEFAULT_SECONDS) > HEAVY_SECONDS)


def _travels(spec: PlantSpec) -> bool:
    """Whether a spawned process can have ``spec``: one of the four, or a record that pickles."""
    if spec.name in DISSERTATION_PLANTS:
        return True
    try:
        pickle.dumps(spec)
    except Exception:  # lambdas, local classes, open handles...
        return False
    return True


@dataclass(frozen=True)
class _Lane:
    """What one lane runs (picklable: it travels to a spawned process)."""

    groups: tuple[Group, ...]
    specs: tuple[PlantSpec, ...]
    options: dict[str, Any]
    noise_tables: tuple[str, ...] | None
    """Tables of the noise section when this lane holds the realistic pendulum."""
    figures: bool = False
    """Render the groups' run figures (:func:`~._report_figures.render_run_figures`)."""
    index: int = 0
    """0: the caller's process; others spawned."""
    heavy: tuple[Group, ...] = ()
    """Groups whose identification runs holding :attr:`lock` (:mod:`~._heavy_lock`)."""
    lock: str | None = None
    """The lanes' lock file, or None."""


def _run_lane(lane: _Lane, progress: Callable[[str], None] | None) -> dict[Group, Reproduction]:
    cpu = time.process_time()
    for spec in lane.specs:  # a spawned process knows only the four of the dissertation
        if spec.name not in plant_names():
            register_plant(spec)
    out = {}
    group_cpu: dict[str, float] = {}
    lock_wait: dict[str, float] = {}
    for setting, plant in lane.groups:
        start = time.process_time()
        heavy = (setting, plant) in lane.heavy
        with heavy_fit(lane.lock if heavy else None) as waited:  # its fit under the lock
            rep = reproduce_runs(
                settings=(setting,), plants=(plant,), progress=progress, **lane.options
            )
        if heavy and lane.lock is not None:
            lock_wait[f"{setting}/{plant}"] = round(waited[0], 2)
        noise_inverse = rep.inverses.get((setting, plant))
        rep.inverses.clear()  # not sent back (the robot's hold 3125 x 3125 covariances)
        if lane.noise_tables and (setting, plant) == ("realistic", "pendulum"):
            t0 = time.perf_counter()
            rep.noise = noise_study(
                t_final=lane.options["t_final"],
                tables=lane.noise_tables,
                inverse=noise_inverse,
            )
            rep.timings["noise section"] = time.perf_counter() - t0
        noise_inverse = None
        if lane.figures:
            t0 = time.perf_counter()
            rep.figures = render_run_figures(rep)
            rep.timings["run figures"] = time.perf_counter() - t0
        out[setting, plant] = rep
        gc.collect()
        release_free_memory()  # the group's inverse and fit freed before the next group
        group_cpu[f"{setting}/{plant}"] = round(time.process_time() - start, 2)
    # the lane's CPU seconds, on its first group (the lanes' balance, Reproduction.lanes)
    out[lane.groups[0]].lanes = [
        {
            "lane": lane.index,
            "groups": [list(g) for g in lane.groups],
            "cpu_seconds": time.process_time() - cpu,
            "group_cpu_seconds": group_cpu,  # the measure of GROUP_SECONDS
            "lock_wait_seconds": lock_wait,  # waited for the other lane's heavy group
        }
    ]
    return out


def lane_worker() -> None:
    """Body of a spawned lane (``python -m ...._lane_worker``): read the lane, run it.

    The lane comes pickled on stdin with the parent's ``sys.path``; progress, then the
    results with the warnings the lane raised (re-raised in the caller, whose filters
    and catchers see them), or the error, go back as length-prefixed pickles on the
    process' original stdout, whose descriptor is then pointed at stderr (a library
    printing to stdout cannot garble the messages).
    """
    channel = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)

    def send(message: tuple[str, Any, Any]) -> None:
        data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
        channel.write(len(data).to_bytes(8, "little") + data)
        channel.flush()

    with warnings.catch_warnings(record=True) as caught:  # sent back with the results
        warnings.simplefilter("default")
        try:
            path, lane = pickle.loads(sys.stdin.buffer.read())
            sys.path[:] = path
            result = _run_lane(lane, lambda desc: send(("tick", desc, None)))
        except BaseException as exc:  # reported to the caller, who raises
            send(("error", f"{type(exc).__name__}: {exc}", traceback.format_exc()))
            return
    send(("done", result, [_warning(w) for w in caught]))


def _warning(w: warnings.WarningMessage) -> tuple[Any, str, str, int]:
    """A caught warning as picklable parts (its category, if it pickles, else UserWarning)."""
    try:
        category = pickle.loads(pickle.dumps(w.category))
    except Exception:
        category = UserWarning
    return category, str(w.message), w.filename, w.lineno


def _spawn(lane: _Lane) -> subprocess.Popen:
    """A fresh interpreter running :func:`lane_worker` on ``lane``.

    Not a fork (no state of this process) and not ``multiprocessing``'s spawn (which
    re-imports the caller's ``__main__``: a script without a main guard would run again).
    """
    proc = subprocess.Popen(
        [sys.executable, "-m", "nimc_toolbox.experiments.reproduction._lane_worker"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
    )
    assert proc.stdin is not None
    proc.stdin.write(pickle.dumps((list(sys.path), lane), protocol=pickle.HIGHEST_PROTOCOL))
    proc.stdin.close()
    return proc


def _read(stream: Any) -> Any:
    head = stream.read(8)
    if len(head) < 8:
        return None
    n = int.from_bytes(head, "little")
    data = stream.read(n)
    return None if len(data) < n else pickle.loads(data)


def _names(groups: Sequence[Group]) -> str:
    return ", ".join(f"{s}/{p}" for s, p in groups)


def run_lanes(
    groups: Sequence[Group],
    processes: int,
    options: dict[str, Any],
    noise_tables: Sequence[str] | None,
    progress: Callable[[str], None] | None = None,
    figures: bool = False,
) -> Reproduction:
    """Run ``groups`` on ``processes`` lanes and merge them in the order of ``groups``.

    Parameters
    ----------
    groups : sequence of (setting, plant)
        In the serial order (settings outer, plants inner, as
        :func:`~._reproduction.reproduce_runs` runs them).
    processes : int
        Lanes; the first runs in this process, every other in a spawned process.
    options : dict
        ``tables``, ``controllers``, ``t_final``, ``ablations``, ``nmpc_settings`` of
        :func:`~._reproduction.reproduce_runs`.
    noise_tables : sequence of str or None
        The noise section's tables (run in the realistic pendulum's lane), or None.
    progress : callable, optional
        Called as ``progress(description)`` after every run of any lane.
    figures : bool, default False
        Each lane renders its groups' run figures (``Reproduction.figures``).

    Returns
    -------
    Reproduction
        The serial reproduction's runs, variants, identification and noise rows, in its
        order; ``timings`` are the lanes' seconds by part summed over the lanes, and
        ``seconds`` the wall time of the whole.

    Raises
    ------
    ReproductionLaneError
        If a lane raises or its process dies; names the lane's groups.
    """
    t0 = time.perf_counter()
    specs = {p: plant_spec(p) for p in dict.fromkeys(p for _, p in groups)}
    stay = {p for p, spec in specs.items() if not _travels(spec)}
    sent = tuple(s for p, s in specs.items() if p not in stay and p not in DISSERTATION_PLANTS)
    noise = tuple(noise_tables) if noise_tables else None
    plan = plan_lanes(groups, processes, [g for g in groups if g[1] in stay], figures)
    heavy = heavy_groups(groups)
    apart = sum(any(g in heavy for g in lane) for lane in plan) > 1  # in two lanes or more
    lock = _lock_file() if apart else None
    lanes = [
        _Lane(tuple(g), sent if i else (), dict(options), noise, figures, i, heavy, lock)
        for i, g in enumerate(plan)
    ]
    try:
        return _run_planned(groups, lanes, progress, t0)
    finally:
        if lock is not None:
            os.unlink(lock)


def _lock_file() -> str:
    fd, path = tempfile.mkstemp(prefix="nimc_reproduce_", suffix=".lock")
    os.close(fd)
    return path


def _run_planned(
    groups: Sequence[Group],
    lanes: list[_Lane],
    progress: Callable[[str], None] | None,
    t0: float,
) -> Reproduction:
    children = [(lane, _spawn(lane)) for lane in lanes[1:]]
    results: dict[Group, Reproduction] = {}
    lock = threading.Lock()
    tick = None if progress is None else _locked(progress, lock)
    failures: list[ReproductionLaneError] = []
    readers = [
        threading.Thread(target=_collect, args=(lane, proc, tick, results, failures), daemon=True)
        for lane, proc in children
    ]
    for r in readers:
        r.start()
    try:
        try:
            results.update(_run_lane(lanes[0], tick))
        except Exception as exc:
            raise ReproductionLaneError(
                f"the reproduction's lane of {_names(lanes[0].groups)} (this process) "
                f"failed: {type(exc).__name__}: {exc}"
            ) from exc
        static, static_seconds = {}, 0.0
        if lanes[0].figures and any(r.is_alive() for r in readers) and not failures:
            # this lane is done, another still runs: the chapter-4 figures that need no
            # run now, not in the report's serial tail
            mark = time.perf_counter()
            static = render_static_figures()
            static_seconds = time.perf_counter() - mark
        for r in readers:
            r.join()
        if failures:
            raise failures[0]
    finally:
        for _, proc in children:
            if proc.poll() is None:
                proc.terminate()
            proc.wait()
            proc.stdout.close()
    out = _merge(groups, results, time.perf_counter() - t0)
    out.figures.update(static)
    if static:
        out.timings["chapter-4 figures"] = static_seconds
    return out


def _locked(progress: Callable[[str], None], lock: threading.Lock) -> Callable[[str], None]:
    def tick(desc: str) -> None:
        with lock:
            progress(desc)

    return tick


def _collect(lane, proc, tick, results, failures) -> None:
    """Read a spawned lane's messages until its results, its error or its end."""
    while True:
        message = _read(proc.stdout)
        if message is None:
            code = proc.wait()
            failures.append(
                ReproductionLaneError(
                    f"the reproduction's lane of {_names(lane.groups)} ended (exit code "
                    f"{code}) before sending its results"
                )
            )
            return
        kind, payload, detail = message
        if kind == "tick":
            if tick is not None:
                tick(payload)
        elif kind == "done":
            results.update(payload)
            for category, text, filename, lineno in detail or ():
                # as if raised here: the caller's filters and catchers see them
                warnings.warn_explicit(text, category, filename, lineno)
            return
        else:
            failures.append(
                ReproductionLaneError(
                    f"the reproduction's lane of {_names(lane.groups)} failed: {payload}\n{detail}"
                )
            )
            return


def _merge(groups: Sequence[Group], parts: dict[Group, Reproduction], wall: float) -> Reproduction:
    out = Reproduction()
    timings: dict[str, float] = {}
    for g in groups:
        part = parts[g]
        out.runs.extend(part.runs)
        out.identification.update(part.identification)
        out.variants.update(part.variants)
        out.noise.extend(part.noise)
        out.figures.update(part.figures)
        out.lanes.extend(part.lanes)
        for k, v in part.timings.items():
            timings[k] = timings.get(k, 0.0) + v
    out.lanes.sort(key=lambda lane: lane["lane"])
    out.seconds = wall
    out.timings = timings
    return out
