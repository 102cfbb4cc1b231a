"""Robustness maps: parameter sweeps and Monte Carlo runs of controllers, on Dask.

:func:`sweep` runs every controller at every point of a parameter grid (full
factorial) or of ``samples`` points drawn in given ranges (scrambled Sobol or Latin
hypercube, seeded), one closed-loop run per (point x controller), and returns a tidy
table (:class:`SweepResult`): the point, the controller, MSE per output, effort and
chatter per input, whether and when the run diverged and why, and its time.

The runs go to ``dask.distributed``: a :class:`distributed.LocalCluster` on 127.0.0.1
that the sweep starts and closes (one single-threaded worker process per core), a
cluster you pass as a ``Client`` or a scheduler address, or (``client="serial"``) this
process, for tests and debugging. The numbers are the same, bit for bit, whichever
runs them: every task deserialises its own copy of the plant and the controllers and
seeds itself from its identity (:mod:`.sweep_tasks`).

With ``out=DIR`` every finished batch is written at once as a Parquet part in
``DIR/parts/``; calling :func:`sweep` again with the same arguments runs only the
tasks that are missing (after Ctrl-C or a lost machine), then writes
``results.parquet``, ``results.csv``, ``report.md``, ``report.html`` and the maps.

Controllers are given as factories (``name -> callable() -> controller``), called once
per run, and they travel to the workers by pickle (cloudpickle): use module-level
functions or classes, or :class:`Fresh`, which deep-copies a prototype controller (a
NIMC with an identified inverse, a tuned PID-FLC, ...) for every run.
:func:`registered_controllers` and :func:`plant_controllers` build the usual four, and
the NMPC (``"nmpc"``) beside them; an NMPC run's rows also carry its failed solves and
its solve time per sample.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.stats import qmc
from tqdm.auto import tqdm

from ..._files import FORMAT, atomic_path, strict_json, write_text_atomic
from ..._limits import load_json, read_text_file
from ..._validation import check_int, check_positive, require_extra
from ...exceptions import FileFormatError, InvalidParameterError, RLSWindupWarning
from ...filters import FilterSpec
from ...plants import Plant
from ...references import run_defaults
from ._engine import (
    PartStore,
    batches,
    dask_client,
    default_batch_size,
    run_dask,
    run_serial,
    worker_count,
)
from ._plots import plot_sweep
from ._report import write_sweep_report
from ._stability import stable_mask
from ._tasks import (
    RESERVED,
    SENSOR_AXES,
    Payload,
    SweepSettings,
    Task,
    columns,
    frame,
    plant_identity,
    task_key,
)

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "UNSCALED_DT",
    "UNSCALED_T_FINAL",
    "SweepResult",
    "check_sweep_folder",
    "grid_points",
    "load_sweep",
    "sample_points",
    "sweep",
]


UNSCALED_DT = 0.01
"""A sweep's sampling period without a filter to scale it by (the earlier default)."""

UNSCALED_T_FINAL = 20.0
"""A sweep's horizon without a filter to scale it by (the earlier default)."""

SAMPLERS = ("sobol", "lhs")
MANIFEST = "sweep.json"


def _is_dask_client(obj: Any) -> bool:
    """Whether ``obj`` is a ``distributed.Client`` (none exists before distributed is imported)."""
    mod = sys.modules.get("distributed")
    return mod is not None and isinstance(obj, mod.Client)


def grid_points(parameters: Mapping[str, Sequence[float]]) -> list[dict[str, float]]:
    """The full factorial grid: every combination, the last parameter varying fastest.

    Parameters
    ----------
    parameters : mapping of str to sequence of float
        Parameter name -> its values (each a non-empty sequence of finite numbers).

    Returns
    -------
    list of dict
        ``prod(len(values))`` points.
    """
    axes = {}
    for name, values in parameters.items():
        if isinstance(values, str | bytes) or not isinstance(values, Sequence | np.ndarray):
            raise InvalidParameterError(
                f"parameter {name!r}: give a list of values for a grid (or ranges with "
                f"samples=N), got {values!r}"
            )
        arr = np.asarray(values, dtype=float).ravel()
        if arr.size == 0 or not np.all(np.isfinite(arr)):
            raise InvalidParameterError(
                f"parameter {name!r}: the values must be finite and at least one, got {values!r}"
            )
        axes[name] = [float(v) for v in arr]
    names = list(axes)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*axes.values())]


def sample_points(
    ranges: Mapping[str, Sequence[Any]], n: int, *, seed: int = 0, sampler: str = "sobol"
) -> list[dict[str, float]]:
    """``n`` points drawn in the given ranges (scrambled Sobol or Latin hypercube, seeded).

    Parameters
    ----------
    ranges : mapping of str to (low, high) or (low, high, "log")
        ``"log"`` draws uniformly in log10 (both bounds > 0).
    n : int
        How many points (a power of two keeps Sobol's balance).
    seed : int, default 0
    sampler : {"sobol", "lhs"}

    Returns
    -------
    list of dict
    """
    n = check_int(n, "samples", minimum=1)
    if sampler not in SAMPLERS:
        raise InvalidParameterError(f"sampler must be one of {SAMPLERS}, got {sampler!r}")
    lows, highs, logs = [], [], []
    for name, rng in ranges.items():
        spec = tuple(rng) if isinstance(rng, Sequence) and not isinstance(rng, str) else ()
        log = len(spec) == 3 and spec[2] == "log"
        if len(spec) not in (2, 3) or (len(spec) == 3 and not log):
            raise InvalidParameterError(
                f"parameter {name!r}: with samples=N give (low, high) or (low, high, 'log'), "
                f"got {rng!r}"
            )
        lo, hi = float(spec[0]), float(spec[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) or (log and lo <= 0):
            raise InvalidParameterError(
                f"parameter {name!r}: need finite low < high (> 0 for 'log'), got {rng!r}"
            )
        lows.append(math.log10(lo) if log else lo)
        highs.append(math.log10(hi) if log else hi)
        logs.append(log)
    d = len(lows)
    if d == 0:
        raise InvalidParameterError("parameters must name at least one parameter")
    if sampler == "sobol":
        engine: qmc.QMCEngine = qmc.Sobol(d, scramble=True, seed=seed)
    else:
        engine = qmc.LatinHypercube(d, seed=seed)
    with warnings.catch_warnings():  # Sobol's note on n not being a power of two
        warnings.simplefilter("ignore", UserWarning)
        unit = engine.random(n)
    values = qmc.scale(unit, lows, highs)
    values[:, logs] = 10.0 ** values[:, logs]
    names = list(ranges)
    return [{k: float(v) for k, v in zip(names, row, strict=True)} for row in values]


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per (point x controller), in the order points x controllers; columns
        as :func:`~nimc_toolbox.experiments.sweeps._tasks.columns` lists them.
    parameters : tuple of str
        The swept parameters.
    grid : dict of str to tuple of float, or None
        Each parameter's grid values (None for a Monte Carlo sweep).
    controllers : tuple of str
    plant : str
        The plant's name.
    nominal : dict of str to float
        The nominal plant's parameter values (what a point does not set).
    outputs, inputs : tuple of str
    settings : SweepSettings
    seconds : float
        Wall time of the runs, from the first submission to the last result (with
        ``client=None`` it includes starting and closing the LocalCluster; designing the
        controllers and writing the report do not count).
    ran, reused : int
        Tasks run by this call, and taken from earlier parts.
    workers : int
        Worker threads the runs had (1 for ``client="serial"``).
    paths : dict of str to pathlib.Path
        Files written (empty without ``out``).
    time_unit : str
        The plant's time unit (dt, t_final and every time in the report).
    """

    table: pd.DataFrame
    parameters: tuple[str, ...]
    grid: dict[str, tuple[float, ...]] | None
    controllers: tuple[str, ...]
    plant: str
    nominal: dict[str, float]
    outputs: tuple[str, ...]
    inputs: tuple[str, ...]
    settings: SweepSettings
    seconds: float
    ran: int
    reused: int
    workers: int
    paths: dict[str, Path] = field(default_factory=dict)
    time_unit: str = "s"

    def plot(
        self,
        *,
        output: str | None = None,
        ax: Any = None,
        path: str | os.PathLike[str] | None = None,
    ) -> Any:
        """The maps (:func:`~nimc_toolbox.experiments.sweeps._plots.plot_sweep`, ``ax`` too)."""
        return plot_sweep(self, output=output, ax=ax, path=path)

    def stable(self, controller: str) -> pd.DataFrame:
        """The rows of ``controller`` that neither diverged nor failed, with a bounded verdict.

        Bounded: tracking, inaccurate, stuck or saturated (a growing oscillation or a run
        that left its operating region is not stable, whatever its MSE).
        """
        t = self.table
        return t[(t["controller"] == controller).to_numpy() & stable_mask(t)]


def check_sweep_folder(out: str | os.PathLike[str] | None) -> Path | None:
    """The output folder, checked before any run: missing, empty or an earlier sweep's.

    Returns
    -------
    pathlib.Path or None
        ``out`` as a path (None for None).

    Raises
    ------
    InvalidParameterError
        If the parent folder is missing, ``out`` is a file or a folder with files that
        no sweep wrote (no ``sweep.json``), or it is not writable.
    """
    if out is None:
        return None
    p = Path(out)
    if not p.parent.is_dir():
        raise InvalidParameterError(f"out {str(p)!r}: the folder {str(p.parent)!r} does not exist")
    if p.exists() and not p.is_dir():
        raise InvalidParameterError(f"out {str(p)!r} is a file, but a folder is expected")
    if p.is_dir() and any(p.iterdir()):
        try:
            kind = json.loads((p / MANIFEST).read_text()).get("kind")
        except (OSError, ValueError, AttributeError, RecursionError):
            kind = None
        if kind != "sweep":
            raise InvalidParameterError(
                f"out {str(p)!r} is a folder with files that no sweep wrote (no {MANIFEST}); "
                "choose another folder (nothing in it is replaced)"
            )
    if not os.access(p if p.exists() else p.parent, os.W_OK | os.X_OK):
        raise InvalidParameterError(f"out {str(p)!r} is not writable")
    return p


_IDENTITY = ("plant", "parameters", "samples", "controllers", "settings", "tasks")


def _check_same_sweep(folder: Path, manifest: Mapping[str, Any]) -> None:
    """Refuse a folder holding a sweep of another grid, plant, controllers or settings."""
    try:
        old = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return
    except (OSError, ValueError, RecursionError) as exc:
        raise InvalidParameterError(
            f"out {str(folder)!r}: its {MANIFEST} is unreadable ({type(exc).__name__}); "
            "choose another folder (nothing in it is replaced)"
        ) from None
    new = json.loads(strict_json({k: manifest[k] for k in _IDENTITY}))
    differ = [k for k in _IDENTITY if not isinstance(old, dict) or old.get(k) != new[k]]
    if differ:
        raise InvalidParameterError(
            f"out {str(folder)!r} holds a sweep that differs in {', '.join(differ)}; its results "
            "are not replaced: choose another folder (the same sweep resumes there)"
        )


def _check_controllers(controllers: Mapping[str, Callable[[], Any]]) -> dict[str, Callable]:
    if not isinstance(controllers, Mapping) or not controllers:
        raise InvalidParameterError(
            "controllers must map names to factories (callables returning a fresh "
            f"controller), got {controllers!r}"
        )
    for name, factory in controllers.items():
        if not isinstance(name, str) or not name:
            raise InvalidParameterError(f"controller names must be non-empty str, got {name!r}")
        if not callable(factory):
            raise InvalidParameterError(
                f"controller {name!r}: give a factory (a callable returning a fresh "
                f"controller, e.g. Fresh(controller)), got {type(factory).__name__}"
            )
    return dict(controllers)


def sweep(
    plant: Plant,
    controllers: Mapping[str, Callable[[], Any]],
    parameters: Mapping[str, Any],
    reference: Any = "square",
    *,
    dt: float | None = None,
    t_final: float | None = None,
    filter: FilterSpec | None = None,
    samples: int | None = None,
    seed: int = 0,
    sampler: str = "sobol",
    client: Any = None,
    workers: int | None = None,
    out: str | os.PathLike[str] | None = None,
    integrator: str = "rk_checked",
    bound: float | None = None,
    batch_size: int | None = None,
    progress: bool = True,
    figures: bool = True,
    security: Any = None,
) -> SweepResult:
    """Run every controller at every parameter point; one closed-loop run per pair.

    Parameters
    ----------
    plant : Plant
        The nominal plant; a point runs ``plant.with_parameters(**point)``.
    controllers : mapping of str to callable
        Name -> factory returning a fresh controller, called once per run in the
        worker (:class:`Fresh` deep-copies a prototype). Factories must be picklable
        (module-level functions or classes; cloudpickle handles lambdas of a script).
    parameters : mapping of str to sequence
        A grid, ``{"m": [0.1, 0.5, 1.0], "M": [...]}`` (full factorial), or with
        ``samples=N`` ranges, ``{"m": (0.1, 3.0), "M": (0.5, 20.0, "log")}``. The
        names ``"noise_sd"`` and ``"quantization"`` sweep the sensor instead
        (:data:`~nimc_toolbox.experiments.sweeps._tasks.SENSOR_AXES`).
    reference : str, array or callable, default "square"
        As :func:`~nimc_toolbox.simulation.simulate` takes it; with a filter (below) a
        named square wave or sine has the period of its time scale.
    dt, t_final : float, optional
        Sampling period and horizon of every run, in the plant's time unit. Default
        the filter's time scale (:func:`~nimc_toolbox.filters.run_scales`: dt = t_s /
        150 and two periods of the square wave, 1-2-5 rounded; 0.01 and 20 for t_s from
        about 1.07 to 2.12); without a filter 0.01 and 20.
    filter : FilterSpec, optional
        The reference filter whose settling time sets those defaults; default the one
        ``controllers`` carries (:class:`DesignedControllers`, from
        :func:`plant_controllers` or :func:`registered_controllers`).
    samples : int, optional
        Draw this many points in the ``parameters`` ranges (Monte Carlo).
    seed : int, default 0
        Seeds the sample points and every task.
    sampler : {"sobol", "lhs"}
        Scrambled Sobol sequence or Latin hypercube (scipy.stats.qmc).
    client : None, "serial", str or distributed.Client
        None: a LocalCluster on 127.0.0.1 (``workers`` processes, default one per
        core), started and closed here; "serial": this process, no Dask; a scheduler
        address ("tcp://host:8786") or a Client: that cluster.
    workers : int, optional
        Worker processes of the LocalCluster (``client=None`` only).
    security : bool or distributed.Security, optional
        TLS for the cluster (:func:`~nimc_toolbox.simulation._executor.dask_client`):
        ``True`` gives the LocalCluster temporary credentials; for a scheduler address,
        the ``Security`` it requires. Any process that reaches a scheduler can run
        code on its workers: see docs/safety.md.
    out : path-like, optional
        Output folder (missing, empty, or an earlier sweep's, which is resumed): parts
        as batches finish, then results.parquet, results.csv, report.md, report.html
        and the maps.
    integrator : str, default "rk_checked"
        The plant's integrator in every run (:func:`~nimc_toolbox.simulate`'s default:
        RK4 under the zero-order hold, checked against CVODES after the run, so the runs
        compile). ``"cvodes"`` was the default of earlier releases; a sweep folder written with it
        resumes only with ``integrator="cvodes"``.
    bound : float, optional
        A run whose output leaves ``|y| <= bound`` is stopped as diverged. None (the
        default): :func:`~nimc_toolbox.simulate`'s rule in the plant's own scale (an
        output :data:`~nimc_toolbox.simulation.BOUND_SPANS` spans of its operating
        range beyond it). ``nimc reproduce``'s sweeps give 1.5. A sweep folder written
        with the earlier default 1.5 resumes only with ``bound=1.5``.
    batch_size : int, optional
        Tasks per Dask task (default :func:`.sweep_engine.default_batch_size`).
    progress : bool, default True
        A tqdm bar of runs done.
    figures : bool, default True
        Write the maps into ``out``.

    Returns
    -------
    SweepResult

    Raises
    ------
    InvalidParameterError
        Before any run: bad parameters (unknown names, values the plant refuses), a
        factory that cannot be pickled, or an output folder that is not a sweep's.
    """
    if not isinstance(plant, Plant):
        raise InvalidParameterError(f"plant must be a Plant, got {type(plant).__name__}")
    if not (client is None or isinstance(client, str) or _is_dask_client(client)):
        raise InvalidParameterError(
            f"client must be None, 'serial', a scheduler address or a distributed.Client, "
            f"got {client!r}"
        )
    scale_filter = filter if filter is not None else getattr(controllers, "filter", None)
    if scale_filter is not None:
        run = run_defaults(scale_filter, plant.n_outputs, dt, t_final, reference)
        dt, t_final, reference = run.dt, run.t_final, run.reference
    dt = UNSCALED_DT if dt is None else dt
    t_final = UNSCALED_T_FINAL if t_final is None else t_final
    factories = _check_controllers(controllers)
    settings = SweepSettings(
        reference,
        check_positive(dt, "dt"),
        check_positive(t_final, "t_final"),
        str(integrator),
        None if bound is None else check_positive(bound, "bound"),
        check_int(seed, "seed", minimum=0),
    )
    if not isinstance(parameters, Mapping) or not parameters:
        raise InvalidParameterError(f"parameters must name the swept parameters: {parameters!r}")
    names = tuple(parameters)
    bad = [n for n in names if (n not in plant.values and n not in SENSOR_AXES) or n in RESERVED]
    if bad:
        raise InvalidParameterError(
            f"unknown parameter(s) {bad} for {plant.name}; its parameters are {list(plant.values)}"
        )
    if samples is None:
        points = grid_points(parameters)
        grid = {k: tuple(dict.fromkeys(p[k] for p in points)) for k in names}
    else:
        points = sample_points(parameters, samples, seed=seed, sampler=sampler)
        grid = None
    for p in points:
        # a value the plant (or the sensor) refuses fails before any run
        plant.with_parameters(**{k: v for k, v in p.items() if k not in SENSOR_AXES})
        for k in SENSOR_AXES:
            if k in p and not p[k] >= 0:
                raise InvalidParameterError(f"{k} must be >= 0, got {p[k]!r}")
    if batch_size is not None:
        batch_size = check_int(batch_size, "batch_size", minimum=1)
    folder = check_sweep_folder(out)
    data = Payload(plant, factories, settings).dumps()
    pid, sid = plant_identity(plant), settings.identity()
    tasks = [
        Task(i * len(factories) + j, i, tuple(p.items()), c, task_key(pid, p, c, sid))
        for i, p in enumerate(points)
        for j, c in enumerate(factories)
    ]
    schema = columns(names, plant.outputs, plant.inputs)
    if folder is not None:
        folder.mkdir(exist_ok=True)
        manifest = {
            "format": FORMAT,
            "kind": "sweep",
            "version": 1,
            "plant": pid,
            "parameters": dict(parameters),
            "samples": samples,
            "controllers": list(factories),
            "settings": sid,
            "tasks": len(tasks),
        }
        _check_same_sweep(folder, manifest)
        write_text_atomic(folder / MANIFEST, strict_json(manifest, indent=1) + "\n", overwrite=True)
    store = PartStore(None if folder is None else folder / "parts", schema)
    rows = store.load({t.key for t in tasks})
    reused = len(rows)
    todo = [t for t in tasks if t.key not in rows]
    bar = tqdm(
        total=len(tasks), initial=reused, desc="nimc sweep", unit="run", disable=not progress
    )

    def done(batch: list[dict[str, Any]]) -> None:
        store.write(batch)
        rows.update((r["task"], r) for r in batch)
        bar.update(len(batch))

    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RLSWindupWarning)
            if client == "serial":
                n_workers = 1
                size = batch_size or default_batch_size(len(todo), 1)
                run_serial(data, batches(todo, size), done)
            else:
                with dask_client(client, workers, security=security) as c:
                    n_workers = worker_count(c)
                    size = batch_size or default_batch_size(len(todo), n_workers)
                    if todo:
                        run_dask(c, data, batches(todo, size), done)
    finally:
        bar.close()
    seconds = time.perf_counter() - t0
    table = _assemble(tasks, rows, schema)
    result = SweepResult(
        table=table,
        parameters=names,
        grid=grid,
        controllers=tuple(factories),
        plant=plant.name,
        nominal=dict(plant.values),
        outputs=tuple(plant.outputs),
        inputs=tuple(plant.inputs),
        settings=settings,
        seconds=seconds,
        ran=len(todo),
        reused=reused,
        workers=n_workers,
        time_unit=plant.time_unit,
    )
    if folder is None:
        return result
    paths = _write_tables(result, folder)
    paths.update(write_sweep_report(result, folder, figures=figures))
    manifest["result"] = {
        "parameters": list(names),
        "grid": None if grid is None else {k: list(v) for k, v in grid.items()},
        "controllers": list(factories),
        "plant": plant.name,
        "nominal": dict(plant.values),
        "outputs": list(plant.outputs),
        "inputs": list(plant.inputs),
        "time_unit": plant.time_unit,
        "seconds": seconds,
        "ran": len(todo),
        "reused": reused,
        "workers": n_workers,
        "files": {k: v.name for k, v in paths.items()},
    }
    write_text_atomic(folder / MANIFEST, strict_json(manifest, indent=1) + "\n", overwrite=True)
    return dataclasses.replace(result, paths=paths)


def load_sweep(out: str | os.PathLike[str]) -> SweepResult:
    """A finished sweep read back from its folder (``results.parquet`` and ``sweep.json``).

    The settings' reference is its identity text (the reference itself is not stored).

    Raises
    ------
    FileFormatError
        If the folder holds no finished sweep.
    """
    folder = Path(out)
    try:
        where = str(folder / MANIFEST)
        manifest = load_json(read_text_file(where, "a sweep.json file"), repr(where))
        table = require_extra("pandas", "sweep", "load_sweep").read_parquet(
            folder / "results.parquet"
        )
        return _sweep_result(folder, manifest, table)
    except FileFormatError as exc:
        raise FileFormatError(f"{str(folder)!r} holds no finished sweep: {exc}") from None
    except (OSError, ValueError, KeyError, TypeError, AttributeError, MemoryError) as exc:
        raise FileFormatError(
            f"{str(folder)!r} holds no finished sweep ({type(exc).__name__}: {exc})"
        ) from None


def _sweep_result(folder: Path, manifest: Any, table: pd.DataFrame) -> SweepResult:
    res = manifest["result"]
    s = manifest["settings"]
    settings = SweepSettings(
        s["reference"],
        float(s["dt"]),
        float(s["t_final"]),
        s["integrator"],
        None if s["bound"] is None else float(s["bound"]),
        int(s["seed"]),
    )
    grid = res["grid"]
    return SweepResult(
        table=table,
        parameters=tuple(res["parameters"]),
        grid=None if grid is None else {k: tuple(v) for k, v in grid.items()},
        controllers=tuple(res["controllers"]),
        plant=res["plant"],
        nominal=dict(res["nominal"]),
        outputs=tuple(res["outputs"]),
        inputs=tuple(res["inputs"]),
        settings=settings,
        seconds=float(res["seconds"]),
        ran=int(res["ran"]),
        reused=int(res["reused"]),
        workers=int(res["workers"]),
        paths={k: folder / v for k, v in res["files"].items()},
        time_unit=str(res.get("time_unit", "s")),
    )


def _assemble(
    tasks: Sequence[Task], rows: Mapping[str, Mapping[str, Any]], schema: Mapping[str, str]
) -> pd.DataFrame:
    ordered = []
    for t in tasks:
        row = dict(rows[t.key])
        row.update(index=t.index, point=t.point_index, controller=t.controller, **dict(t.point))
        ordered.append(row)
    return frame(ordered, schema)


def _write_tables(result: SweepResult, folder: Path) -> dict[str, Path]:
    paths = {"parquet": folder / "results.parquet", "csv": folder / "results.csv"}
    with atomic_path(paths["parquet"], overwrite=True) as tmp:
        result.table.to_parquet(tmp, index=False)
    with atomic_path(paths["csv"], overwrite=True) as tmp:
        result.table.to_csv(tmp, index=False)
    return paths
