"""One task of a sweep: its settings, its identity, its payload and what a worker does.

A sweep runs every (parameter point x controller) pair as one :class:`Task`. What the
tasks share (the nominal plant, the controller factories and the run settings) travels
as one :class:`Payload`, serialised once in the client to bytes (cloudpickle inside
CasADi's pickle context, so plants and their CasADi functions survive the trip) and
deserialised again for *every* task, in a worker process or in-process alike: no run
sees another run's objects, and a task computes the same numbers wherever it runs.

A task's identity (:attr:`Task.key`) is a hash of the plant (name and nominal values),
the point, the controller's name and the run settings; it names the task in the
results and lets an interrupted sweep run only what is missing. Each task seeds
numpy's and Python's global random generators from its key (restored afterwards), so
results do not depend on which worker ran the task or in which order.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import pickle
import random
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import cloudpickle
import numpy as np

from ..._files import strict_json
from ..._threads import one_blas_thread
from ..._validation import require_extra
from ...exceptions import InvalidParameterError
from ...plants import Plant
from ...references import Reference, StandardReference
from ...simulation import SimResult, effort_metrics, simulate, step_metrics
from .._solver import solver_record

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "EFFORT",
    "RESERVED",
    "SENSOR_AXES",
    "SOLVER_COLUMNS",
    "Payload",
    "SweepSettings",
    "Task",
    "columns",
    "failed_row",
    "frame",
    "reference_identity",
    "run_batch",
    "run_task",
    "task_key",
]

EFFORT = ("u_peak", "u_rms", "u_tv", "chatter", "saturated")
"""The per-input metrics of every row (see :func:`~nimc_toolbox.simulation.effort_metrics`)."""

OUTSIDE = ("outside_range", "outside_excess")
"""Per input: the share of samples the applied input was outside the plant's
``input_range`` and its largest excess (see
:meth:`~nimc_toolbox.simulation.SimResult.input_range_excess`; 0 without a range)."""

SOLVER_COLUMNS = ("solver_failures", "solve_time_median", "solve_time_max", "violation_max")
"""The NMPC's solver figures in a sweep's table (NaN for controllers without a solver)."""

RESERVED = frozenset(
    {
        "task",
        "index",
        "point",
        "controller",
        "diverged",
        "t_diverged",
        "failed",
        "cause",
        "verdict",
        "stability_events",
        "large_error_events",
        "a_min",
        "unaware",
        *SOLVER_COLUMNS,
        "warnings",
        "seconds",
    }
)
"""Column names a swept parameter may not have."""

SENSOR_AXES = ("noise_sd", "quantization")
"""Swept names that are not plant parameters but the sensor's: the standard deviation of
the measurement noise and the quantiser step (:func:`~nimc_toolbox.simulate`). The
noise of a point is seeded by the sweep's seed and the point, so every controller at a
point measures the same noise."""

IDENTITY_VERSION = 2
"""Bumped when what a task computes changes, so old parts are not reused."""


@dataclass(frozen=True)
class SweepSettings:
    """How every run of a sweep is made.

    Attributes
    ----------
    reference : str, Reference, array or callable
        As :func:`~nimc_toolbox.simulation.simulate` takes it.
    dt : float
        Sampling period (s).
    t_final : float
        Horizon (s).
    integrator : str
        The plant's integrator (:func:`~nimc_toolbox.plants.make_stepper`).
    bound : float or None
        A run whose output leaves ``|y| <= bound`` is stopped as diverged; None:
        :func:`~nimc_toolbox.simulate`'s rule in spans of the plant's operating range.
    seed : int
        Enters every task's seed (and the sample points of a Monte Carlo sweep).
    """

    reference: Any = "square"
    dt: float = 0.01
    t_final: float = 20.0
    integrator: str = "rk_checked"
    bound: float | None = None
    seed: int = 0

    def identity(self) -> dict[str, Any]:
        """What of the settings enters a task's key (floats written exactly)."""
        return {
            "reference": reference_identity(self.reference),
            "dt": repr(float(self.dt)),
            "t_final": repr(float(self.t_final)),
            "integrator": str(self.integrator),
            "bound": None if self.bound is None else repr(float(self.bound)),
            "seed": int(self.seed),
        }


def reference_identity(reference: Any) -> str:
    """A text that is equal for equal references (a hash of the values for arrays).

    Callables other than :class:`~nimc_toolbox.references.Reference` are named by their
    module and qualified name: give a changed function a new name (or another output
    folder) when results must not be reused.
    """
    if isinstance(reference, str):
        return reference
    if isinstance(reference, StandardReference):
        return f"{reference.name}:{float(reference.period)!r}"
    if isinstance(reference, Reference):
        parts = [reference.kind, repr(float(reference.period))]
        for arr in (reference.a, reference.b, reference.times, reference.levels):
            parts.append("-" if arr is None else _array_digest(arr))
        return "Reference:" + ":".join(parts)
    if isinstance(reference, np.ndarray | list | tuple):
        return "array:" + _array_digest(np.asarray(reference, dtype=float))
    if callable(reference):
        module = getattr(reference, "__module__", "?")
        name = getattr(reference, "__qualname__", type(reference).__qualname__)
        return f"callable:{module}.{name}"
    raise InvalidParameterError(
        f"reference must be a name, a Reference, an array or a callable, got {reference!r}"
    )


def _array_digest(arr: np.ndarray) -> str:
    a = np.ascontiguousarray(arr, dtype=float)
    return f"{a.shape}:{hashlib.sha256(a.tobytes()).hexdigest()[:16]}"


def plant_identity(plant: Plant) -> dict[str, Any]:
    """The plant's part of a task key: its name and nominal values (exact)."""
    return {"name": plant.name, "values": {k: repr(float(v)) for k, v in plant.values.items()}}


def task_key(
    plant: Mapping[str, Any],
    point: Mapping[str, float],
    controller: str,
    settings: Mapping[str, Any],
) -> str:
    """The identity of one task: 32 hex digits of a SHA-256 over its definition.

    Parameters
    ----------
    plant : mapping
        :func:`plant_identity` of the nominal plant.
    point : mapping of str to float
        The swept parameter values (their order does not matter).
    controller : str
        The controller's name in the sweep.
    settings : mapping
        :meth:`SweepSettings.identity`.

    Returns
    -------
    str
    """
    text = strict_json(
        {
            "version": IDENTITY_VERSION,
            "plant": plant,
            "point": {k: repr(float(v)) for k, v in point.items()},
            "controller": controller,
            "settings": settings,
        },
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:32]


@dataclass(frozen=True)
class Task:
    """One run: a parameter point with one controller.

    Attributes
    ----------
    index : int
        Position in the sweep's table (points outer, controllers inner).
    point_index : int
        Which point of the sweep.
    point : tuple of (str, float)
        The swept parameter values.
    controller : str
    key : str
        :func:`task_key`.
    """

    index: int
    point_index: int
    point: tuple[tuple[str, float], ...]
    controller: str
    key: str

    @property
    def seed(self) -> int:
        """The task's seed (32 bits of its key)."""
        return int(self.key[:8], 16)


@dataclass(frozen=True)
class Payload:
    """What every task of a sweep shares.

    Attributes
    ----------
    plant : Plant
        The nominal plant; a task runs ``plant.with_parameters(**point)``.
    factories : mapping of str to callable
        Controller name -> ``factory() -> Controller``.
    settings : SweepSettings
    """

    plant: Plant
    factories: Mapping[str, Callable[[], Any]]
    settings: SweepSettings

    def dumps(self) -> bytes:
        """The payload as bytes (cloudpickle inside CasADi's pickle context)."""
        try:
            with ca.global_pickle_context():
                return cloudpickle.dumps(self, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # what cannot be pickled is named before any run
            raise InvalidParameterError(
                "the plant, the controller factories and the reference must be picklable "
                "(module-level functions or classes, or nimc_toolbox's Fresh); pickling "
                f"failed with {type(exc).__name__}: {exc}"
            ) from None

    @staticmethod
    def loads(data: bytes) -> Payload:
        """A payload from :meth:`dumps`'s bytes."""
        try:
            with ca.global_unpickle_context():
                payload = pickle.loads(data)
        except ModuleNotFoundError as exc:
            raise InvalidParameterError(
                f"this process cannot import module {exc.name!r}, which the plant, a "
                "controller factory or the reference uses: make it importable where the "
                "workers run, call cloudpickle.register_pickle_by_value(module) before the "
                "sweep so it travels with the payload, or run with client='serial'"
            ) from None
        if not isinstance(payload, Payload):
            raise InvalidParameterError(f"not a sweep payload: {type(payload).__name__}")
        return payload


def columns(
    parameters: Sequence[str], outputs: Sequence[str], inputs: Sequence[str]
) -> dict[str, str]:
    """The table's columns and their dtypes, in order.

    Parameters
    ----------
    parameters : sequence of str
        The swept parameters (one float column each).
    outputs, inputs : sequence of str
        The plant's channels: ``mse_<output>``, ``mse_until_<output>`` (the MSE over
        the samples before a divergence), ``settling_time_<output>`` and
        ``overshoot_<output>`` (first reference step, NaN for a diverged run) per
        output; ``u_peak_<input>``, ``u_rms_<input>``, ``u_tv_<input>``,
        ``chatter_<input>``, ``saturated_<input>`` per input, and ``outside_range_<input>``
        (share of the samples the applied input was outside the plant's ``input_range``,
        which a controller without a ``u_limit`` may command) and ``outside_excess_<input>``
        (its largest excess).

    Returns
    -------
    dict of str to str
        Column -> dtype: ``task`` (the key), ``index``, ``point``, the parameters,
        ``controller``, the channel columns, then ``diverged``, ``t_diverged`` (NaN if
        not), ``failed`` (the task raised), ``cause`` (why it diverged or the
        exception), ``verdict`` (the run's
        :attr:`~nimc_toolbox.simulation.SimResult.verdict` kind; "failed" for a task that
        raised), ``stability_events``, ``large_error_events`` (the adaptation's events,
        0 without one), ``a_min`` (smallest feedback gain a), ``unaware`` (the run went
        through a noisy or quantised sensor and the controller, a NIMC, had no
        ``noise_sd``), the solver's
        figures of an NMPC run (NaN for other controllers): ``solver_failures`` (failed
        solves, each recorded, none raised), ``solve_time_median`` and
        ``solve_time_max`` (s per sample), ``violation_max`` (how far a command broke
        the input limits before the final clip); ``warnings`` (distinct warnings of the
        run) and ``seconds`` (wall time of the task).
    """
    cols = {"task": "str", "index": "int64", "point": "int64"}
    cols.update({p: "float64" for p in parameters})
    cols["controller"] = "str"
    for o in outputs:
        for m in ("mse", "mse_until", "settling_time", "overshoot"):
            cols[f"{m}_{o}"] = "float64"
    for i in inputs:
        for m in (*EFFORT, *OUTSIDE):
            cols[f"{m}_{i}"] = "float64"
    cols.update(
        {
            "diverged": "bool",
            "t_diverged": "float64",
            "failed": "bool",
            "cause": "str",
            "verdict": "str",
            "stability_events": "int64",
            "large_error_events": "int64",
            "a_min": "float64",
            "unaware": "bool",
            **{c: "float64" for c in SOLVER_COLUMNS},
            "warnings": "str",
            "seconds": "float64",
        }
    )
    return cols


def frame(rows: Sequence[Mapping[str, Any]], schema: Mapping[str, str]) -> pd.DataFrame:
    """Rows as a DataFrame with exactly the columns and dtypes of ``schema``."""
    pd = require_extra("pandas", "sweep", "a sweep's table")
    return pd.DataFrame(list(rows), columns=list(schema)).astype(dict(schema))


def _base(task: Task) -> dict[str, Any]:
    return {
        "task": task.key,
        "index": task.index,
        "point": task.point_index,
        **dict(task.point),
        "controller": task.controller,
    }


def failed_row(task: Task, cause: str, seconds: float = math.nan) -> dict[str, Any]:
    """The row of a task that raised (or whose worker kept dying): NaN numbers, ``failed``."""
    return {
        **_base(task),
        "diverged": False,
        "t_diverged": math.nan,
        "failed": True,
        "cause": cause,
        "verdict": "failed",
        "stability_events": 0,
        "large_error_events": 0,
        "a_min": math.nan,
        "unaware": False,
        **dict.fromkeys(SOLVER_COLUMNS, math.nan),
        "warnings": "",
        "seconds": seconds,
    }


def result_row(task: Task, res: SimResult) -> dict[str, Any]:
    """The row of a finished run (see :func:`columns`)."""
    row = _base(task)
    for j, o in enumerate(res.outputs):
        row[f"mse_{o}"] = float(res.mse[j])
        row[f"mse_until_{o}"] = float(res.mse_until[j])
        if res.diverged:
            st, ov = math.nan, math.nan
        else:
            m = step_metrics(res.t, res.y[:, j], res.r[:, j])
            st, ov = m["settling_time"], m["overshoot"]
        row[f"settling_time_{o}"] = float(st)
        row[f"overshoot_{o}"] = float(ov)
    limited = res.signals.get("saturated")
    for j, i in enumerate(res.inputs):
        eff = effort_metrics(res.u[1:, j])
        eff["saturated"] = (
            float(np.mean(limited[:, j])) if limited is not None and len(limited) else 0.0
        )
        for m in EFFORT:
            row[f"{m}_{i}"] = float(eff[m])
    outside = res.input_range_excess()
    for j, i in enumerate(res.inputs):
        share, largest = (0.0, 0.0) if outside is None else (outside[0][j], outside[1][j])
        row[f"outside_range_{i}"] = float(share)
        row[f"outside_excess_{i}"] = float(largest)
    kinds = res.signals.get("event_kind", np.array([], dtype=int))
    row.update(
        {
            "diverged": bool(res.diverged),
            "t_diverged": math.nan if res.t_diverged is None else float(res.t_diverged),
            "failed": False,
            "cause": res.cause,
            "verdict": res.verdict.kind.value,
            "stability_events": int(np.sum(kinds == 1)),
            "large_error_events": int(np.sum(kinds == 2)),
            "a_min": float(np.min(res.a)),
            "unaware": bool(
                res.meta.get("sensor")
                and "controller_noise_sd" in res.meta
                and res.meta["controller_noise_sd"] is None
            ),
        }
    )
    rec = solver_record(res) or {}
    for c, key in zip(SOLVER_COLUMNS, ("failures", *SOLVER_COLUMNS[1:]), strict=True):
        value = rec.get(key)
        row[c] = math.nan if value is None else float(value)
    return row


@contextlib.contextmanager
def _seeded(seed: int) -> Iterator[None]:
    """numpy's and Python's global generators seeded, their states restored afterwards."""
    np_state, py_state = np.random.get_state(), random.getstate()  # noqa: NPY002
    np.random.seed(seed)  # noqa: NPY002  (the legacy global generator, for code using it)
    random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(np_state)  # noqa: NPY002
        random.setstate(py_state)


def _summarise(caught: list[warnings.WarningMessage]) -> str:
    seen: dict[str, int] = {}
    for w in caught:
        text = f"{w.category.__name__}: {' '.join(str(w.message).split())[:160]}"
        seen[text] = seen.get(text, 0) + 1
    parts = [f"{text} (x{n})" if n > 1 else text for text, n in list(seen.items())[:3]]
    if len(seen) > 3:
        parts.append(f"... {len(seen) - 3} more kinds")
    return "; ".join(parts)


def run_task(data: bytes, task: Task) -> dict[str, Any]:
    """Run one task from the payload bytes; never raises (a failure is a ``failed`` row).

    Parameters
    ----------
    data : bytes
        :meth:`Payload.dumps`, deserialised afresh for this task.
    task : Task

    Returns
    -------
    dict
        One row (see :func:`columns`).
    """
    t0 = time.perf_counter()
    with _seeded(task.seed), warnings.catch_warnings(record=True) as caught:
        warnings.resetwarnings()
        warnings.simplefilter("always")
        for quiet in (DeprecationWarning, PendingDeprecationWarning, ImportWarning):
            warnings.simplefilter("ignore", quiet)  # import-time noise differs by process
        try:
            payload = Payload.loads(data)
            s = payload.settings
            values = dict(task.point)
            sensor = {k: values.pop(k) for k in SENSOR_AXES if k in values}
            plant = payload.plant.with_parameters(**values)
            controller = payload.factories[task.controller]()
            kw: dict[str, Any] = {}
            if sensor:
                kw = {
                    "measurement_noise": sensor.get("noise_sd") or None,
                    "quantization": sensor.get("quantization") or None,
                    "seed": (s.seed * 1_000_003 + task.point_index) % 2**32,
                }
            res = simulate(
                plant, controller, s.reference, s.dt, s.t_final, s.integrator, bound=s.bound, **kw
            )
            row = result_row(task, res)
        except Exception as exc:  # recorded, never allowed to stop the sweep
            text = " ".join(str(exc).split())
            row = failed_row(task, f"{type(exc).__name__}: {text[:600]}")
        row["warnings"] = _summarise(caught)
    row["seconds"] = time.perf_counter() - t0
    return row


def run_batch(data: bytes, tasks: Sequence[Task]) -> list[dict[str, Any]]:
    """Run a batch of tasks in order, with BLAS and OpenMP pools limited to one thread.

    This is what a Dask worker runs (and the serial engine, in-process).

    Parameters
    ----------
    data : bytes
        :meth:`Payload.dumps`.
    tasks : sequence of Task

    Returns
    -------
    list of dict
        One row per task, in order.
    """
    with one_blas_thread():
        return [run_task(data, t) for t in tasks]
