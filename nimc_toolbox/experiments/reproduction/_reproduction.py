"""Reproduce chapter 4: every scenario with every controller, in both settings.

For each setting (:data:`~nimc_toolbox.experiments.reproduction._scenarios.SETTINGS`) and plant, a
fuzzy inverse is identified once on the Table 4.1 plant (the package's default recipe),
then every table's plant is run with

* ``fuzzy``: the non-adaptive fuzzy NIMC,
* ``adaptive``: the fuzzy NIMC with ``Adaptation()`` (§3.8),
* ``exact``: NIMC with the exact inverse of the Table 4.1 plant (the same design
  knowledge as the fuzzy model, without its approximation error),
* ``pidflc`` and ``pid``: the shipped tuned baselines (tuned on the Table 4.1 plant),
* ``nmpc``: nonlinear MPC with the Table 4.1 plant as its prediction model (the
  fairness rule's horizon, grid and weights; the real-time iteration,
  :data:`~nimc_toolbox.experiments.reproduction._builders.NMPC_SOLVER`), in the settings of
  ``nmpc_settings`` (default :data:`NMPC_SETTINGS`: the realistic one only, where the
  plant is sampled under a zero-order hold as the NMPC's model is; each run costs
  seconds of solver time). Its runs also record the solver's figures
  (:func:`~nimc_toolbox.experiments._solver.solver_record`).

With ``ablations=True`` (the default) the variants of
:mod:`~nimc_toolbox.experiments.reproduction._ablations` run too: the ablation of §3.8's
mechanisms on
every Table 4.2 and 4.3 row and the study of the stability criterion on every Table 4.3
row (:attr:`Reproduction.variants`).

A run is "unstable" from the first sample where an output leaves its band, 1.5 spans of
its operating range about the range's middle
(:mod:`~nimc_toolbox.experiments.reproduction._divergence`),
or the integrator fails; the same rule holds for every controller. Everything is
seeded: two runs give the same numbers.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..._memory import release_free_memory
from ..._threads import one_blas_thread
from ..._validation import check_int
from ...controllers import Controller
from ...exceptions import InvalidParameterError, RLSWindupWarning
from ...plants import Plant
from ...simulation import SimResult, client_imap, dask_client, simulate
from .._solver import input_violation, solver_record
from ._ablations import (
    ABLATION_TABLES,
    ABLATION_VARIANTS,
    REUSED,
    STUDY_CONDITIONS,
    STUDY_TABLES,
    event_summary,
    feature_excursion,
    variant_controller,
)
from ._builders import CONTROLLERS, build_controller, identify_for
from ._digest import trajectory_digest
from ._divergence import absolute_bound, apply_band, band
from ._heavy_lock import fit_lock
from ._scenarios import SETTINGS, Scenario, setting_name
from ._specs import TABLES, PlantSpec, plant_names, plant_spec, register_plant

__all__ = [
    "BOUND",
    "NMPC_SETTINGS",
    "Reproduction",
    "Run",
    "count_runs",
    "reproduce_runs",
    "run_scenario",
]

NMPC_SETTINGS = ("realistic",)
"""The settings whose scenarios the NMPC runs in by default. Its prediction model is the
plant's zero-order-hold (RK4) step, the realistic setting's sampling; in the
dissertation setting the plant is the backward-difference recursion that eq 3.26
inverts exactly. Measured on 2 shared cores: the 12 realistic runs of 20 s take about
30 s with the real-time iteration (about 55 s with IPOPT)."""

BOUND = 1.5
"""The first release's absolute bound |y| <= 1.5 (kept for its users); the reproduction
now applies a band per channel (:mod:`~nimc_toolbox.experiments.reproduction._divergence`)."""

FUZZY_KINDS = ("fuzzy", "adaptive")


@dataclass(frozen=True)
class Run:
    """One scenario x controller x setting, with its result and summary numbers."""

    setting: str
    scenario: Scenario
    controller: str
    result: SimResult
    seconds: float
    variant: str = ""
    features: dict[str, Any] = field(default_factory=dict)
    """Runs of the fuzzy inverse: :func:`~.ablations.feature_excursion` of the run."""
    design: dict[str, Any] = field(default_factory=dict)
    """NMPC runs: ``horizon``, ``multiple`` (h = m dt), ``solver`` and ``build_time`` (s)."""

    @property
    def mse(self) -> list[float | None]:
        """MSE per channel, None where the run was unstable."""
        return [None if not math.isfinite(m) else float(m) for m in self.result.mse]

    @property
    def transient_percent(self) -> float:
        """Max |y - y_d| over the run, in percent of the reference's peak-to-peak / 2."""
        res = self.result
        amp = 0.5 * float(np.ptp(res.r, axis=0).max()) or 1.0
        return float(100.0 * np.abs(res.y - res.y_d).max() / amp)

    def summary(self) -> dict[str, Any]:
        """The run as JSON-able numbers (one entry of ``results.json``)."""
        res = self.result
        metrics = res.metrics()
        ev = event_summary(res)
        plant = summary_plant(self.scenario)
        b = band(plant)
        excursion = np.abs(res.y - b.middle).max(axis=0) / b.half_width
        return {
            "setting": self.setting,
            "scenario": self.scenario.name,
            "plant": self.scenario.plant_name,
            "table": self.scenario.table,
            "controller": self.controller,
            "variant": self.variant,
            "mse": self.mse,
            "mse_until": [float(m) for m in res.mse_until],
            "band_excursion": [float(x) for x in excursion],
            "diverged": res.diverged,
            "t_diverged": res.t_diverged,
            "digest": trajectory_digest(res),
            "cause": res.cause,
            "verdict": res.verdict.to_dict(),
            "domain_events": len(res.domain_events()),
            "transient_percent": self.transient_percent if not res.diverged else None,
            "metrics": {
                ch: {
                    k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                    for k, v in m.items()
                }
                for ch, m in metrics.items()
            },
            "stability_events": ev["events"]["stability"],
            "large_error_events": ev["events"]["large_error"],
            **ev,
            "features": self.features or None,
            "seconds": round(self.seconds, 3),
            "seconds_per_sample": self.seconds / max(len(res.t) - 1, 1),
            "input_violation": input_violation(res, plant),
            "solver": None if (rec := solver_record(res)) is None else {**rec, **self.design},
        }


_SUMMARY_PLANTS: dict[tuple[int, str], tuple[PlantSpec, Plant]] = {}
"""(id of the spec, table) -> (spec, its plant): the plant :meth:`Run.summary` reads its
band and input range from, built once per scenario instead of twice per run (building a
plant derives and checks its ODE, about 10 ms: 3-4 s of the report's CPU over the 260
runs). The spec is kept with it, so a spec registered anew builds its own."""


def summary_plant(sc: Scenario) -> Plant:
    """``sc.plant``, built once per scenario (:data:`_SUMMARY_PLANTS`; read it, do not run it)."""
    spec = sc.spec
    key = (id(spec), sc.table)
    hit = _SUMMARY_PLANTS.get(key)
    if hit is None or hit[0] is not spec:
        hit = _SUMMARY_PLANTS[key] = (spec, sc.plant)
    return hit[1]


@dataclass
class Reproduction:
    """Every run of :func:`reproduce_runs`, plus the identification reports."""

    runs: list[Run] = field(default_factory=list)
    identification: dict[str, dict[str, Any]] = field(default_factory=dict)
    seconds: float = 0.0
    variants: dict[tuple[str, str, str, str], Run] = field(default_factory=dict)
    """(setting, table, plant, variant) -> run of the ablations and the criterion study;
    ``full`` and ``none`` are the main ``adaptive`` and ``fuzzy`` runs when those ran."""
    timings: dict[str, float] = field(default_factory=dict)
    """Wall seconds by part (:data:`TIMING_PARTS`; ``nimc reproduce`` adds the report's)."""
    noise: list[dict[str, Any]] = field(default_factory=list)
    """The noise section's rows (:func:`~._noise_section.noise_study`; ``nimc reproduce``)."""
    inverses: dict[tuple[str, str], Any] = field(default_factory=dict, repr=False)
    """(setting, plant) -> the fuzzy inverse the runs used (as identified; not written
    to the report). ``nimc reproduce`` hands the realistic pendulum's to the noise
    section, which then does not identify it again, and drops the rest."""
    figures: dict[str, bytes] = field(default_factory=dict, repr=False)
    """Run figures already rendered, PNG bytes by file name (a lane of ``nimc reproduce``
    renders its own while the others run; the report writes them as they are)."""
    lanes: list[dict[str, Any]] = field(default_factory=list, repr=False)
    """On several processes (:mod:`~._lanes`): each lane's ``groups`` and ``cpu_seconds``
    (not written to the report; ``nimc reproduce`` prints them)."""

    def variant(self, setting: str, table: str, plant: str, name: str) -> Run:
        """The run of variant ``name`` (KeyError if it was not run)."""
        return self.variants[setting, table, plant, name]

    def get(self, setting: str, table: str, plant: str, controller: str) -> Run:
        for run in self.runs:
            sc = run.scenario
            if (run.setting, sc.table, sc.plant_name, run.controller) == (
                setting,
                table,
                plant,
                controller,
            ):
                return run
        raise KeyError((setting, table, plant, controller))


def reproduce_runs(
    *,
    settings: tuple[str, ...] = tuple(SETTINGS),
    plants: tuple[str, ...] | None = None,
    tables: tuple[str, ...] = TABLES,
    controllers: tuple[str, ...] = CONTROLLERS,
    t_final: float = 20.0,
    ablations: bool = True,
    nmpc_settings: tuple[str, ...] = NMPC_SETTINGS,
    progress: Callable[[str], None] | None = None,
    workers: int | None = None,
    client: Any = None,
) -> Reproduction:
    """Run the reproduction (see the module docstring).

    Parameters
    ----------
    settings : tuple of str
        Subset of :data:`~nimc_toolbox.experiments.SETTINGS`.
    plants : tuple of str, optional
        Registered plants (default all, :func:`~nimc_toolbox.experiments.plant_names`).
    tables : tuple of str
        Tables to run (each plant runs those of its spec's tables that are listed).
    controllers : tuple of str
        Subset of :data:`CONTROLLERS`.
    t_final : float, default 20.0
        Horizon of every run (s).
    ablations : bool, default True
        Also run the ablations (Tables 4.2, 4.3) and the criterion study (Table 4.3) of
        :mod:`~nimc_toolbox.experiments.reproduction._ablations`.
    nmpc_settings : tuple of str, default :data:`NMPC_SETTINGS`
        The settings in which ``"nmpc"`` (when among ``controllers``) runs.
    progress : callable, optional
        Called as ``progress(description)`` after every run (e.g. a tqdm update).
    workers : int, optional
        Run the identifications and then the runs as tasks on a Dask ``LocalCluster`` of
        this many worker processes (:func:`~nimc_toolbox.simulation._executor.dask_client`);
        1 or None: in this process. The results are the same wherever the tasks run
        (each builds its own controller; ``seconds`` differ).
    client : distributed.Client or str, optional
        Run on this Dask client or scheduler address instead.

    Returns
    -------
    Reproduction
    """
    settings = tuple(setting_name(s) for s in settings)
    plants = plant_names() if plants is None else tuple(plants)
    for p in plants:
        plant_spec(p)  # unknown plants fail before any run
    bad = [c for c in controllers if c not in CONTROLLERS]
    if bad:
        raise InvalidParameterError(f"controllers must be among {CONTROLLERS}, got {bad}")
    nmpc_settings = tuple(setting_name(s) for s in nmpc_settings)
    args = (settings, plants, tables, controllers, t_final, ablations, nmpc_settings, progress)
    if workers is not None:
        workers = check_int(workers, "workers", minimum=1)
    if client is None and (workers is None or workers == 1):
        return _reproduce(*args, map)
    with dask_client(client, workers) as c:
        return _reproduce(*args, client_imap(c), lambda obj: c.scatter(obj, broadcast=True))


def setting_controllers(
    setting: str, controllers: tuple[str, ...], nmpc_settings: tuple[str, ...] = NMPC_SETTINGS
) -> tuple[str, ...]:
    """The main controllers a scenario of ``setting`` runs (``"nmpc"`` where asked for).

    Parameters
    ----------
    setting : str
    controllers : tuple of str
    nmpc_settings : tuple of str, default :data:`NMPC_SETTINGS`

    Returns
    -------
    tuple of str
    """
    keep = setting_name(setting) in {setting_name(s) for s in nmpc_settings}
    return tuple(c for c in controllers if c != "nmpc" or keep)


def variant_names(
    table: str, controllers: tuple[str, ...] = (), ablations: bool = True
) -> list[str]:
    """The variants run on a ``table`` row beside ``controllers`` (shared runs excluded).

    Parameters
    ----------
    table : str
    controllers : tuple of str
        The main controllers run on the row (``full`` and ``none`` reuse theirs).
    ablations : bool, default True
        False: none.

    Returns
    -------
    list of str
    """
    if not ablations:
        return []
    names = list(ABLATION_VARIANTS) if table in ABLATION_TABLES else []
    if table in STUDY_TABLES:
        names += [c for c in STUDY_CONDITIONS if c not in names]
    return [n for n in names if REUSED.get(n) not in controllers]


def count_runs(
    settings: tuple[str, ...] = tuple(SETTINGS),
    plants: tuple[str, ...] | None = None,
    tables: tuple[str, ...] = TABLES,
    controllers: tuple[str, ...] = CONTROLLERS,
    ablations: bool = True,
    nmpc_settings: tuple[str, ...] = NMPC_SETTINGS,
) -> int:
    """How many runs :func:`reproduce_runs` makes with these subsets.

    Parameters
    ----------
    settings, plants, tables, controllers, ablations, nmpc_settings
        As in :func:`reproduce_runs`.

    Returns
    -------
    int
    """
    plants = plant_names() if plants is None else tuple(plants)
    total = 0
    for setting in settings:
        ctrls = setting_controllers(setting, tuple(controllers), nmpc_settings)
        total += sum(
            len(ctrls) + len(variant_names(t, ctrls, ablations))
            for p in plants
            for t in plant_spec(p).tables
            if t in tables
        )
    return total


def run_scenario(
    plant: Plant, controller: Controller, sc: Scenario, integrator: str, engine: str = "auto"
) -> SimResult:
    """One run of the reproduction: ``simulate``, then cut where an output leaves its band.

    Parameters
    ----------
    plant : Plant
    controller : Controller
    sc : Scenario
        Its reference, dt and horizon are used.
    integrator : str
    engine : {"auto", "casadi", "python"}, default "auto"
        ``simulate``'s engine.

    Returns
    -------
    SimResult
    """
    res = simulate(
        plant,
        controller,
        sc.reference,
        sc.dt,
        sc.t_final,
        integrator,
        bound=absolute_bound(plant),
        engine=engine,
    )
    return apply_band(res, plant)


@dataclass(frozen=True)
class _Identify:
    """Task: identify the fuzzy inverse of one plant in one setting (picklable)."""

    spec: PlantSpec
    setting: str

    def __call__(self) -> tuple[Any, dict[str, Any]]:
        _ensure_registered(self.spec)
        ts = time.perf_counter()
        # one BLAS thread: the same least squares on any worker; a heavy group's lane
        # holds the lanes' fit lock (:mod:`~._heavy_lock`; elsewhere a no-op)
        with one_blas_thread(), fit_lock():
            ident = identify_for(self.spec, self.setting)
        release_free_memory()  # the fit's freed intermediates, before the next fit
        record = {
            "samples": int(ident.targets.shape[0]),
            "rules": ident.inverse.n_rules,
            "relative_fit_rms": ident.relative_fit_rms,
            "cond": [None if not math.isfinite(c) else c for c in ident.cond],
            "rank": ident.rank,
            "centres": [float(c) for c in ident.inverse.models[0].centres_[0]],
            "sigma": float(ident.inverse.models[0].sigma_),
            "seconds": round(time.perf_counter() - ts, 2),
        }
        return ident, record


@dataclass(frozen=True)
class _RunTask:
    """Task: one run of the reproduction, a controller or an ablation variant (picklable)."""

    spec: PlantSpec
    setting: str
    table: str
    t_final: float
    controller: str
    variant: str

    def __call__(self, ident: Any) -> Run:
        _ensure_registered(self.spec)
        # one BLAS thread: the RLS products round alike in this process and on a worker
        with one_blas_thread(), warnings.catch_warnings():
            warnings.simplefilter("ignore", RLSWindupWarning)  # adaptive runs may warn
            sc = Scenario(self.spec.name, self.table, t_final=self.t_final)
            integ = run_integrator(self.setting)
            ctrl = self.controller
            if self.variant:
                c = variant_controller(self.variant, sc, self.setting, ident)
            else:
                c = build_controller(ctrl, sc, self.setting, ident)
            ts = time.perf_counter()
            rules = max(getattr(getattr(ident, "inverse", None), "n_rules", None) or [0])
            res = run_scenario(sc.plant, c, sc, integ, run_engine(ctrl, self.variant, rules))
            seconds = time.perf_counter() - ts
            if self.variant:
                feats = feature_excursion(res, ident)
                return Run(self.setting, sc, "fuzzy", res, seconds, self.variant, feats)
            feats = feature_excursion(res, ident) if ctrl in FUZZY_KINDS else {}
            design = _nmpc_design(c) if ctrl == "nmpc" else {}
            return Run(self.setting, sc, ctrl, res, seconds, "", feats, design)


PYTHON_PATH_KINDS = ("fuzzy", "adaptive")
"""Main runs kept on the Python path: the claims call the non-adaptive and adaptive
fuzzy runs of a row the same only when they are equal bit for bit (their trajectory
digests), and on the compiled engines the two run different code (the adaptive one the
C loop), which rounds differently. Every other run goes on ``engine="auto"``."""


RUN_INTEGRATORS = {"cvodes": "rk_checked"}
"""The runs' integrator where it is not the setting's own: the realistic setting's runs
go on ``"rk_checked"`` (RK4, its substeps checked against cvodes on every run, cvodes
itself where the check fails), which compiles, while its identification stays on
cvodes. Every printed figure of the realistic runs was the same with both."""


def run_integrator(setting: str) -> str:
    """The plant integrator of a reproduction run in ``setting`` (:data:`RUN_INTEGRATORS`).

    Parameters
    ----------
    setting : str

    Returns
    -------
    str
    """
    integ = SETTINGS[setting_name(setting)][1]
    return RUN_INTEGRATORS.get(integ, integ)


PYTHON_PATH_VARIANTS = ("a_only", "rls_only", "monitor")
"""Ablation variants kept on the Python path: the findings call "a only" bit-identical
to the non-adaptive and to the full run, and "RLS only" to the full run, on equal
digests (compiled, one run on the C loop against one on the Python path rounds
differently: "bit-identical in 11 of 16 rows" became "4 of 16"); "monitor" (eq 3.33
watched, nothing acts) is the non-adaptive trajectory bit for bit."""

COMPILED_VARIANT_RULES = 1000
"""The largest fuzzy inverse (rules) whose ablation variants (adaptive loops) compile: the
adaptive C loop updates the L x L RLS covariance in plain loops, and at the robot's
3125 rules one compiled variant run took 66 s (load 10) against about 10 s a run on the
Python path (BLAS) in a profiled run at the same load; at 125 rules the C loop was 5x
faster than the Python path (pendulum, Table 4.1, adaptive)."""


def run_engine(controller: str, variant: str = "", rules: int = 0) -> str:
    """The ``simulate`` engine of one reproduction run (see :data:`PYTHON_PATH_KINDS`).

    Parameters
    ----------
    controller : str
        The main run's controller kind.
    variant : str, default ""
        The ablation variant ("" for a main run); variants but
        :data:`PYTHON_PATH_VARIANTS` compile up to :data:`COMPILED_VARIANT_RULES` rules.
    rules : int, default 0
        Rules of the fuzzy inverse the run uses.

    Returns
    -------
    {"auto", "numpy"}
        "numpy": the Python path on the controllers' numpy ``step`` (the figures'
        rounding; ``engine="python"`` would run the translated symbolic step).
    """
    if variant:
        python = variant in PYTHON_PATH_VARIANTS or rules > COMPILED_VARIANT_RULES
        return "numpy" if python else "auto"
    return "numpy" if controller in PYTHON_PATH_KINDS else "auto"


def _ensure_registered(spec: PlantSpec) -> None:
    """Register ``spec`` in this process if it is not (a Dask worker has only the four)."""
    if spec.name not in plant_names():
        register_plant(spec)


def _call(task: Callable[..., Any], *args: Any) -> Any:
    return task(*args)


def _reproduce(
    settings,
    plants,
    tables,
    controllers,
    t_final,
    ablations,
    nmpc_settings,
    progress,
    mapper,
    share=lambda obj: obj,
) -> Reproduction:
    t0 = time.perf_counter()
    out = Reproduction()
    every = controllers
    # identification first (every run of a plant and setting shares it), then every run;
    # both as independent tasks, in an order that does not depend on where they run
    needs = []
    for setting in settings:
        ctrls = setting_controllers(setting, every, nmpc_settings)
        for name in plants:
            spec = plant_spec(name)
            todo = [t for t in spec.tables if t in tables]
            if set(FUZZY_KINDS) & set(ctrls) or any(variant_names(t, (), ablations) for t in todo):
                needs.append(_Identify(spec, setting))
    idents = {}
    for task, (ident, record) in zip(needs, mapper(_call, needs), strict=True):
        idents[task.setting, task.spec.name] = ident
        out.identification[f"{task.setting}/{task.spec.name}"] = record
        out.inverses[task.setting, task.spec.name] = ident.inverse
    wall = dict.fromkeys(TIMING_PARTS, 0.0)
    wall["identification"] = time.perf_counter() - t0
    tasks: list[_RunTask] = []
    shared: list[Any] = []
    handles = {key: share(ident) for key, ident in idents.items()}  # one copy per worker
    for setting in settings:
        ctrls = setting_controllers(setting, every, nmpc_settings)
        for name in plants:
            spec = plant_spec(name)
            ident = handles.get((setting, name))
            for table in [t for t in spec.tables if t in tables]:
                for ctrl in ctrls:
                    tasks.append(_RunTask(spec, setting, table, t_final, ctrl, ""))
                    shared.append(ident)
                for v in variant_names(table, tuple(ctrls), ablations):
                    tasks.append(_RunTask(spec, setting, table, t_final, "fuzzy", v))
                    shared.append(ident)
    mark = time.perf_counter()
    for task, run in zip(tasks, mapper(_call, tasks, shared), strict=True):
        # the wall time until this result arrived counts for its part (serially the
        # run's own time; on a cluster the interval between arrivals)
        now = time.perf_counter()
        wall[_timing_part(task)] += now - mark
        mark = now
        if progress is not None:
            progress(f"{run.setting} {run.scenario.name} {run.variant or run.controller}")
        if task.variant:
            out.variants[task.setting, task.table, task.spec.name, task.variant] = run
            continue
        out.runs.append(run)
        for v, kind in REUSED.items():
            if kind == task.controller and v in variant_names(task.table, (), ablations):
                out.variants[task.setting, task.table, task.spec.name, v] = run
    out.seconds = time.perf_counter() - t0
    out.timings = wall
    return out


TIMING_PARTS = ("identification", "main runs", "NMPC", "variants and ablations")
"""The parts :attr:`Reproduction.timings` splits the wall time into."""


def _timing_part(task: _RunTask) -> str:
    if task.variant:
        return "variants and ablations"
    return "NMPC" if task.controller == "nmpc" else "main runs"


def _nmpc_design(c: Any) -> dict[str, Any]:
    return {
        "horizon": c.settings.horizon,
        "multiple": c.multiple,
        "solver": c.settings.solver.value,
        "build_time": c.build_time,
    }
