"""Every controller on a user's plant, nominal and drifted: :func:`compare`.

One call does the whole job a control engineer brings a plant for: the exact-inverse
NIMC, the fuzzy NIMC identified on the nominal plant (in the plant's own scales and
validated in closed loop, :func:`~nimc_toolbox.design.identify`), the adaptive fuzzy
NIMC (§3.8 under its supervisor, :class:`~nimc_toolbox.controllers.SupervisedStrategy`;
``"literal"`` adds §3.8 as printed),
a PID-FLC and a PID tuned on the nominal plant by the same cost
(:func:`~nimc_toolbox.design.tune_baseline`, in a search box scaled to the plant, on
one period of the reference (``TUNING_PERIODS``) with ``TUNING_BUDGET``), and a nonlinear
MPC with
the nominal plant as its model (:class:`~nimc_toolbox.controllers.NMPC`, the fairness
rule's horizon, grid and weights, solver ``nmpc_solver``), run
on the nominal plant and, with ``drift``, on the drifted one. Every controller is
designed on the nominal plant only; every run has the same filter, reference, dt,
horizon, integrator and input limit. The result holds one row per plant x controller
(MSE, settling, overshoot, what the actuator sees, saturation, how far the input left
the limits in force, divergence, wall time per sample; for the NMPC its failed solves
and solve time per sample) and the runs themselves; :meth:`Comparison.write` puts
report.md, report.html, results.json and figures in a folder.
"""

from __future__ import annotations

import contextlib
import copy
import os
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ..._files import (
    check_folder_destination,
    discard_stage,
    new_stage,
    publish_directory,
    strict_json,
)
from ..._threads import one_blas_thread
from ..._validation import check_int
from ..._version import __version__
from ...controllers import (
    NIMC,
    NMPC,
    Adaptation,
    AdaptationLaw,
    ExactInverse,
    FuzzyInverse,
    SupervisedStrategy,
    checked_u_limit,
)
from ...design import IdentificationRecipe, baseline, tune_baseline
from ...estimation import StateEstimator, make_estimator
from ...exceptions import InvalidParameterError, RLSWindupWarning
from ...filters import FilterSpec
from ...plants import Plant, StateSpacePlant
from ...references import Reference, run_defaults
from ...simulation import SimResult, simulate
from .._reporting import image_link, markdown_to_html
from .._solver import NMPC_SOLVER
from ._arguments import check_inverse, identification_recipe, noise_level
from ._findings import comparison_findings
from ._learned import IDENTIFICATION_FAILURES, FailedDesign, learned_inverse
from ._parallel import Task, TaskPool, default_workers
from ._plot_view import output_view
from ._row import SENSOR_SUFFIX, ComparisonRow
from ._text import (
    LABELS,
    cells_text,
    filter_text,
    ms_text,
    reference_text,
    sensor_text,
    tuning_record,
)

__all__ = ["COMPARE_CONTROLLERS", "EXTRA_CONTROLLERS", "Comparison", "ComparisonRow", "compare"]

_REPORT_NAMES = ("report.md", "report.html", "results.json")  # never a user's file of these

COMPARE_CONTROLLERS = ("exact", "fuzzy", "adaptive", "pidflc", "pid", "nmpc")
"""The controllers :func:`compare` runs by default, in its table's order."""

EXTRA_CONTROLLERS = ("literal",)
"""Controllers :func:`compare` runs when asked: ``"literal"`` is the adaptive fuzzy NIMC
with the dissertation's strategy as printed (``Adaptation()``, no supervisor), beside
``"adaptive"`` (supervised by default)."""

TUNING_BUDGET = {"maxiter": 5, "popsize": 4}
"""Differential evolution's budget per baseline in :func:`compare` (72-96 runs for one
output); the shipped gains of the dissertation's plants had 234-624 runs each."""


_TUNED = ("pidflc", "pid")

TUNING_PERIODS = 1.0
"""The baselines are tuned on the first ``min(t_final, TUNING_PERIODS * period)`` of the
run, ``period`` the standard square wave's in the filter's time scale
(:func:`~nimc_toolbox.filters.run_scales`): a step up and a step down (10 s at the
dissertation's 1.5 s settling time)."""


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare` measured.

    Attributes
    ----------
    rows : tuple of ComparisonRow
        One per plant x controller, nominal first.
    runs : dict
        ``{(plant, controller): SimResult}``.
    plant_name : str
    drift : dict of str to float
        The drifted parameters (empty: nominal only).
    settings : dict
        dt, t_final, settling_time (the filter's, which sets the default dt and horizon),
        time_unit (the plant's), integrator, u_limit, the filter, the reference.
    design : dict
        Identification (samples, rules, relative fit, cond) and tuning (gains, runs,
        seconds) results.
    seconds : float
        Wall time of the whole comparison.
    workers : int
        The processes that shared the runs (``compare(workers=)``, or its default).
    """

    rows: tuple[ComparisonRow, ...]
    runs: dict[tuple[str, str], SimResult] = field(repr=False)
    plant_name: str
    drift: dict[str, float]
    settings: dict[str, Any]
    design: dict[str, Any]
    seconds: float
    workers: int = 1

    def row(self, plant: str, controller: str) -> ComparisonRow:
        """The row of one run.

        Parameters
        ----------
        plant : {"nominal", "drifted"}
        controller : str
            One of :data:`COMPARE_CONTROLLERS`.

        Returns
        -------
        ComparisonRow

        Raises
        ------
        KeyError
            If that run was not made.
        """
        for r in self.rows:
            if (r.plant, r.controller) == (plant, controller):
                return r
        raise KeyError((plant, controller))

    def table(self) -> str:
        """The rows as a Markdown table (one line per plant x controller).

        Settling and divergence times are in the plant's time unit (``settings["time_unit"]``).
        """
        unit = self.settings.get("time_unit") or "s"
        head = (
            f"| plant | controller | MSE | settling ({unit}) | overshoot (%) | u peak | u rms | "
            "u TV | chatter | saturated | outside limits | status | ms per sample | "
            "solver failures | solve median / max (ms) |"
        )
        lines = [head, "|" + " --- |" * 15]
        for r in self.rows:
            status = r.status or (
                f"diverged at {r.t_diverged:.3g} {unit}" if r.diverged else r.verdict or "bounded"
            )
            outside = (
                f"{r.violation_fraction:.3f} (by {r.violation:.3g})"
                if r.violation_fraction
                else "0"
            )
            sv = r.solver
            fails = "-" if sv is None else str(sv["failures"])
            times = "-" if sv is None else f"{ms_text(sv['solve_time_median'])} / "
            times += "" if sv is None else ms_text(sv["solve_time_max"])
            lines.append(
                f"| {r.plant} | {LABELS[r.controller]} | {cells_text(r.mse)} | "
                f"{cells_text(r.settling_time)} | {cells_text(r.overshoot)} | "
                f"{cells_text(r.u_peak)} | "
                f"{cells_text(r.u_rms)} | {cells_text(r.u_tv)} | {cells_text(r.chatter, '.3f')} | "
                f"{cells_text(r.saturated, '.3f')} | {outside} | {status} | "
                f"{1e3 * r.seconds_per_sample:.2f} | {fails} | {times} |"
            )
        return "\n".join(lines)

    def noise_table(self) -> str:
        """Each controller without and with the sensor: MSE, u peak, u TV, chatter.

        Empty when the comparison had no sensor. MSE is against the true output.
        """
        noisy = [r for r in self.rows if r.plant.endswith(SENSOR_SUFFIX)]
        if not noisy:
            return ""
        head = (
            "| plant | controller | MSE clean → sensor | u peak clean → sensor | "
            "u TV clean → sensor | chatter clean → sensor |"
        )
        lines = [head, "|" + " --- |" * 6]
        for r in noisy:
            base = r.plant[: -len(SENSOR_SUFFIX)]
            try:
                c = self.row(base, r.controller)
            except KeyError:
                continue
            lines.append(
                f"| {base} | {LABELS[r.controller]} | {cells_text(c.mse)} → {cells_text(r.mse)} | "
                f"{cells_text(c.u_peak)} → {cells_text(r.u_peak)} | {cells_text(c.u_tv)} → "
                f"{cells_text(r.u_tv)} | {cells_text(c.chatter, '.3f')} → "
                f"{cells_text(r.chatter, '.3f')} |"
            )
        return "\n".join(lines)

    findings = comparison_findings

    def to_records(self) -> list[dict[str, Any]]:
        """The rows as plain dicts (for JSON or a DataFrame)."""
        return [r.__dict__.copy() for r in self.rows]

    def plot(
        self,
        plant: str = "nominal",
        *,
        ax: Any = None,
        path: str | os.PathLike[str] | None = None,
    ) -> Any:
        """Plot y and u of every controller on one plant, channel by channel.

        Parameters
        ----------
        plant : {"nominal", "drifted"}, default "nominal"
        ax : sequence of matplotlib Axes, optional
            2 q axes (output j on ``ax[2 j]``, input j on ``ax[2 j + 1]``); default a new
            figure.
        path : path-like, optional
            Also write the figure there.

        Returns
        -------
        matplotlib.figure.Figure
            The figure of the axes drawn on.
        """
        import matplotlib.pyplot as plt

        runs = {c: res for (p, c), res in self.runs.items() if p == plant}
        if not runs:
            raise InvalidParameterError(f"no runs on plant {plant!r}")
        first = max(runs.values(), key=lambda r: len(r.t))  # y_d over the whole horizon
        q = first.y.shape[1]
        if ax is None:
            fig, axes = plt.subplots(
                2 * q, 1, figsize=(10, 3.2 * 2 * q), squeeze=False, sharex=True
            )
        else:
            axes = np.asarray(ax, dtype=object).reshape(-1, 1)
            if axes.shape[0] != 2 * q:
                raise InvalidParameterError(
                    f"ax must hold 2 q = {2 * q} axes (output and input of each channel), "
                    f"got {axes.shape[0]}"
                )
            fig = axes[0, 0].figure
        for j, name in enumerate(first.outputs):
            ax_y, ax_u = axes[2 * j, 0], axes[2 * j + 1, 0]
            ax_y.plot(first.t, first.y_d[:, j], "k--", lw=1.2, label="$y_d$ = F(r)")
            for k, (c, res) in enumerate(runs.items()):
                style = {"color": f"C{k}", "lw": 1.1}
                ax_y.plot(res.t, res.y[:, j], label=LABELS[c], **style)
                ax_u.step(res.t[1:], res.u[1:, j], where="pre", label=LABELS[c], **style)
            ax_y.set_ylabel(f"{name}")
            ax_u.set_ylabel(f"input {first.inputs[j]}")
            ax_y.set_title(f"{self.plant_name} ({plant}): output {name}")
            ax_u.set_title(f"{self.plant_name} ({plant}): input {first.inputs[j]}")
            ax_y.set_ylim(*output_view(list(runs.values()), first, j))
            for ax in (ax_y, ax_u):
                ax.grid(True, alpha=0.3)
                ax.legend(loc="best", fontsize=9)
        axes[-1, 0].set_xlabel(f"time ({first.meta.get('time_unit') or 's'})")
        if ax is None:
            fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=110)
        return fig

    def write(self, out: str | os.PathLike[str], *, overwrite: bool = False) -> dict[str, Path]:
        """Write report.md, report.html, results.json and figures into the folder ``out``.

        The folder is written whole (see :func:`~nimc_toolbox._files.publish_directory`):
        an error or Ctrl-C leaves what was there before.

        Parameters
        ----------
        out : path-like
            The report folder (missing, empty, or a report the package wrote before:
            only the files its manifest lists are replaced).
        overwrite : bool, default False
            Write beside files of yours in ``out`` (they are kept, untouched).

        Returns
        -------
        dict of str to pathlib.Path
        """
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        target = check_folder_destination(out, overwrite=overwrite, names=_REPORT_NAMES)
        stage = new_stage(target)
        try:
            figs = {}
            for plant in dict.fromkeys(p for p, _ in self.runs):
                name = f"{plant}.png"
                fig = self.plot(plant, path=stage / name)
                plt.close(fig)
                figs[plant] = name
            md = self._markdown(figs)
            (stage / "report.md").write_text(md)
            (stage / "report.html").write_text(
                markdown_to_html(md, stage, f"nimc_toolbox comparison: {self.plant_name}")
            )
            data = {
                "version": __version__,
                "plant": self.plant_name,
                "drift": self.drift,
                "settings": self.settings,
                "design": self.design,
                "seconds": self.seconds,
                "workers": self.workers,
                "rows": self.to_records(),
            }
            (stage / "results.json").write_text(strict_json(data, indent=1) + "\n")
            publish_directory(stage, target, overwrite=overwrite)
        except BaseException:
            discard_stage(stage)
            raise
        names = {"markdown": "report.md", "html": "report.html", "json": "results.json"}
        paths = {k: target / v for k, v in names.items()}
        paths.update({f"figure_{p}": target / n for p, n in figs.items()})
        return paths

    def _markdown(self, figs: Mapping[str, str]) -> str:
        s = self.settings
        unit = s.get("time_unit") or "s"
        lines = [
            f"# Controller comparison on {self.plant_name}",
            "",
            f"nimc_toolbox {__version__}; {len(self.rows)} runs in {self.seconds:.1f} s "
            f"({self.workers} process{'es' if self.workers > 1 else ''}). "
            f"dt = {s['dt']} {unit}, horizon {s['t_final']} {unit}, integrator {s['integrator']}, "
            f"reference {s['reference']}, filter {s['filter']}, input limit {s['u_limit']}. "
            "Every controller is designed on the nominal plant"
            + (f"; the drifted plant has {self.drift}." if self.drift else "."),
            "",
            self.table(),
            "",
            *(
                [
                    "## Sensitivity to the sensor",
                    "",
                    f"Sensor: {s.get('sensor')}; estimator {s.get('estimator')}"
                    + (f"; the NIMCs' noise_sd {s['noise_sd']}." if "noise_sd" in s else "."),
                    "",
                    self.noise_table(),
                    "",
                ]
                if self.noise_table()
                else []
            ),
            "## What the runs show",
            "",
            *[f"- {f}" for f in self.findings()],
            "",
        ]
        for plant, name in figs.items():
            lines += [image_link(plant, name), ""]
        return "\n".join(lines)


@one_blas_thread()
def compare(
    plant: Plant,
    filter: FilterSpec,
    reference: str | Reference | np.ndarray | Callable[[float], Any],
    *,
    drift: Mapping[str, float] | None = None,
    dt: float | None = None,
    t_final: float | None = None,
    u_limit: float | str | Sequence[Any] | None = None,
    region: Sequence[tuple[float, float]] | None = None,
    out: str | os.PathLike[str] | None = None,
    integrator: str = "rk_checked",
    controllers: Sequence[str] = COMPARE_CONTROLLERS,
    adaptation: Adaptation | AdaptationLaw | None = None,
    nmpc_solver: str = NMPC_SOLVER,
    progress: bool = True,
    overwrite: bool = False,
    measurement_noise: float | np.ndarray | None = None,
    quantization: float | np.ndarray | None = None,
    seed: int | None = None,
    estimator: str | StateEstimator | None = None,
    learning_smoothing: int = 0,
    recipe: IdentificationRecipe | None = None,
    inverse: FuzzyInverse | None = None,
    noise_sd: float | Sequence[float] | str | None = None,
    workers: int | None = None,
) -> Comparison:
    """Run every controller on ``plant`` (and on its drifted twin) and tabulate them.

    Parameters
    ----------
    plant : Plant
        The nominal plant: every controller is designed on it.
    filter : FilterSpec
        The reference filter F, of the plant's order (y_d = F(r) for every controller).
    reference : str, Reference, array or callable
        As in :func:`~nimc_toolbox.simulate`, e.g. ``references.square(0.8, 1.6, 10)``;
        a named ``"square"`` or ``"sine"`` has the period of the filter's time scale
        (:func:`~nimc_toolbox.filters.run_scales`: 20/3 settling times, 1-2-5 rounded).
    drift : mapping of str to float, optional
        Parameter values of the drifted plant (``plant.with_parameters(**drift)``).
    dt, t_final : float, optional
        Sampling period and horizon, in the plant's time unit. Default the filter's
        time scale (:func:`~nimc_toolbox.filters.run_scales`): dt = t_s / 150 and two
        periods of the standard square wave (about 2000 samples), 1-2-5 rounded; for
        t_s from about 1.07 to 2.12 that is the earlier dt = 0.01, t_final = 20.
    integrator
        As in :func:`~nimc_toolbox.simulate`.
    u_limit : float, sequence of (low, high) or str, optional
        Input limit of every controller (applied as the plant sees it; the NMPC plans
        with it, and with the plant's ``input_range``, as bounds), as the NIMC's
        ``u_limit`` and the CLI's ``--u-limit`` take it: ``2.5`` (|u| <= 2.5 on every
        input), ``[(0, 4)]`` (one (low, high) pair per input, or one for all; with one
        input ``(0, 4)`` too), or the CLI's text ``"0:4"`` / ``"-1:1,0:2"``
        (:func:`~nimc_toolbox.controllers.u_limit_from_text`). Checked before any run
        (:class:`~nimc_toolbox.exceptions.InvalidParameterError`).
    region : sequence of (low, high), optional
        The output region the fuzzy inverse is identified over (default the plant's
        operating range times 2 as far as the input limits allow,
        :class:`~nimc_toolbox.design.IdentificationRecipe`).
    out : path-like, optional
        Write the report folder there (:meth:`Comparison.write`); checked before any run.
    controllers : sequence of str, default all of :data:`COMPARE_CONTROLLERS`
        Also :data:`EXTRA_CONTROLLERS`.
    adaptation : Adaptation or AdaptationLaw, optional
        The adaptive fuzzy NIMC's strategy: default
        ``SupervisedStrategy(Adaptation())`` (§3.8 under the supervisor that keeps it
        no worse than the identified model); ``Adaptation()`` is the dissertation's
        strategy as printed (the ``"literal"`` controller's).
    nmpc_solver : {"sqp-rti", "ipopt"}, default ``NMPC_SOLVER`` ("sqp-rti")
        The NMPC's solver.
    progress : bool, default True
        A progress bar over the design steps and runs.
    overwrite : bool, default False
        Write the report into an ``out`` that also holds files of yours (kept, untouched).
    measurement_noise, quantization, seed
        A sensor (as in :func:`~nimc_toolbox.simulate`): every plant is run a second
        time through it, in rows whose plant is labelled with :data:`SENSOR_SUFFIX`,
        and :meth:`Comparison.noise_table` puts each controller's clean and noisy
        numbers side by side (MSE against the true output).
    estimator : str or StateEstimator, optional
        The state estimator of the NIMCs and the NMPC, in every run
        (:func:`~nimc_toolbox.estimation.make_estimator`: "finite-difference" (default),
        "savitzky-golay", "kalman", "ekf"; "ekf" uses the nominal plant and the
        given noise level).
    learning_smoothing : int, default 0
        The adaptive fuzzy NIMC's ``learning_smoothing`` (Savitzky–Golay learning
        pairs; see :class:`~nimc_toolbox.controllers.NIMC`), in every run.
    recipe : IdentificationRecipe, optional
        The identification's settings; its ``dt`` (when None), ``integrator`` (when the
        default) and ``region`` (when None) are this call's. The inverse is identified
        under ``u_limit``.
    inverse : FuzzyInverse, optional
        A fuzzy inverse learned elsewhere (e.g. from a log,
        :func:`~nimc_toolbox.design.identify_from_data`) for the fuzzy, adaptive and
        literal rows instead of identifying one on ``plant``; of the plant's order and
        outputs. It is copied, never changed.
    noise_sd : float, sequence of float or "auto", optional
        ``NIMC(noise_sd=)`` for the exact, fuzzy, adaptive and literal NIMC, in the clean
        and the sensor's runs alike (so the noise rows compare one controller with and
        without noise): the noise-aware estimator, inner loop, learning pairs and dead
        zones (docs/sensors.md). "auto": the sensor's level, ``measurement_noise``'s sd
        or ``quantization`` / sqrt(12). The adaptive NIMC's default strategy is then
        ``Adaptation()`` under the supervisor ``noise_sd`` builds (with its dead zones);
        a given ``adaptation`` is kept. None (default): the noise-free settings.

    workers : int, optional
        Processes the runs share: 1 runs everything in this process; 2 forks one
        worker when the call starts, which takes the tasks that need nothing made
        during the call (the NMPC's and the exact NIMC's runs, each baseline's tuning
        and runs) while this process identifies the fuzzy inverse and runs the fuzzy
        and adaptive rows; then both take what is left (``_parallel``). The rows are
        the ones ``workers=1`` gives, number for number. Default
        (None): 2 on Linux with two usable cores, else 1 (:attr:`Comparison.workers`
        and results.json say which). A failed task or worker is a
        :class:`~nimc_toolbox.exceptions.WorkerError` naming it.

    Returns
    -------
    Comparison
    """
    t0 = time.perf_counter()
    if not isinstance(plant, Plant):
        raise InvalidParameterError(f"plant must be a Plant, got {type(plant).__name__}")
    known = COMPARE_CONTROLLERS + EXTRA_CONTROLLERS
    bad = [c for c in controllers if c not in known]
    if bad or not controllers:
        raise InvalidParameterError(
            f"controllers must be among {list(known)}, got {list(controllers)}"
        )
    if recipe is not None and not isinstance(recipe, IdentificationRecipe):
        raise InvalidParameterError(
            f"recipe must be an IdentificationRecipe, got {type(recipe).__name__}"
        )
    u_limit = checked_u_limit(u_limit, len(plant.inputs))  # text parsed, checked now
    workers = default_workers() if workers is None else check_int(workers, "workers", minimum=1)
    if inverse is not None:
        check_inverse(inverse, plant)
    if out is not None:
        check_folder_destination(out, overwrite=overwrite, names=_REPORT_NAMES)
    # a plant with internal states: the inverses run on the internal model's state
    imc: dict[str, Any] = {}
    if isinstance(plant, StateSpacePlant):
        imc = {"structure": "classic", "model": plant}
        if {"exact", "fuzzy", "adaptive"} & set(controllers):
            plant.check_invertible()  # NonMinimumPhaseError: compare nmpc, pid, pidflc
    run = run_defaults(filter, plant.n_outputs, dt, t_final, reference)  # the plant's scale
    dt, t_final, reference, scales = run.dt, run.t_final, run.reference, run.scales
    drifted = plant.with_parameters(**drift) if drift else None
    plants = {"nominal": plant} | ({"drifted": drifted} if drifted is not None else {})
    sensor = measurement_noise is not None or quantization is not None
    sensor_kw = {"measurement_noise": measurement_noise, "quantization": quantization, "seed": seed}
    runs_of = [(name, p, False) for name, p in plants.items()]
    if sensor:
        runs_of += [(name + SENSOR_SUFFIX, p, True) for name, p in plants.items()]
    sd = None
    if measurement_noise is not None and np.ndim(measurement_noise) <= 1:
        sd = np.maximum(np.asarray(measurement_noise, dtype=float), 1e-12)
    elif quantization is not None:
        sd = np.maximum(np.asarray(quantization, dtype=float) / np.sqrt(12.0), 1e-12)

    def est() -> StateEstimator | None:
        return make_estimator(estimator, plant.order, model=plant, noise_sd=sd)

    est()  # checked now
    noise_sd = noise_level(noise_sd, sd, sensor)
    aware = {} if noise_sd is None else {"noise_sd": noise_sd}
    # under noise_sd an unset smoothing is the pair rule's (None), not 0
    smooth = learning_smoothing if learning_smoothing or noise_sd is None else None
    todo = len(controllers) * len(runs_of)
    learned = {"fuzzy", "adaptive", "literal"}
    design_steps = int(learned & set(controllers) != set()) + sum(
        c in controllers for c in ("pidflc", "pid")
    )
    bar = tqdm(total=todo + design_steps, desc="nimc compare", unit="step", disable=not progress)
    design: dict[str, Any] = {}
    built: dict[str, Callable[[], Any]] = {}
    unit = plant.time_unit or "s"
    stack = contextlib.ExitStack()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RLSWindupWarning)
            if "exact" in controllers:
                built["exact"] = lambda: NIMC(
                    filter, ExactInverse(plant), u_limit=u_limit, estimator=est(), **aware, **imc
                )
            if "nmpc" in controllers:
                nmpc = NMPC(filter, plant, u_limit=u_limit, solver=nmpc_solver)  # checked now
                # its problem built now, in the process cache a worker forks with (_shared)
                # at the middle of the operating range: a state-space model may have no
                # equilibrium at y = 0 (a thermal chain near 600 K)
                mid = np.mean(np.array(plant.operating_range, dtype=float), axis=1)
                copy.deepcopy(nmpc).reset(dt, mid)
                built["nmpc"] = lambda: (
                    NMPC(filter, plant, u_limit=u_limit, solver=nmpc_solver, estimator=est())
                    if estimator is not None
                    else copy.deepcopy(nmpc)
                )
                design["nmpc"] = {
                    "solver": nmpc.settings.solver.value,
                    "horizon": nmpc.settings.horizon,
                    "weights": {
                        k: getattr(nmpc.weights, k).tolist() for k in ("output", "move", "terminal")
                    },
                }

            def run(pname: str, p: Plant, noisy: bool, make: Callable[[], Any]) -> Any:
                ts = time.perf_counter()
                kw = sensor_kw if noisy else {}
                res = simulate(p, make(), reference, dt, t_final, integrator, **kw)
                return res, time.perf_counter() - ts

            def rows_of(c: str) -> Callable[[], Any]:
                return lambda: (None, {(n, c): run(n, p, z, built[c]) for n, p, z in runs_of})

            def tuned_rows(kind: str) -> Callable[[], Any]:
                def task() -> Any:
                    tuned = tune_baseline(
                        kind,
                        plant,
                        filter,
                        reference,
                        dt=dt,
                        t_final=min(t_final, TUNING_PERIODS * scales.period),
                        u_limit=u_limit,
                        **TUNING_BUDGET,
                    )
                    built[kind] = lambda: baseline(
                        kind, plant, tuned.gains, filter, u_limit=u_limit
                    )
                    return tuning_record(tuned), rows_of(kind)()[1]

                return task

            # what needs nothing made from here on, longest first: shared with a worker
            tasks = [
                Task(f"{k} tuning and runs", tuned_rows(k)) for k in _TUNED if k in controllers
            ]
            tasks += [
                Task(
                    f"{n} {c} run",
                    lambda n=n, p=p, z=z, c=c: (None, {(n, c): run(n, p, z, built[c])}),
                )
                for c in ("nmpc", "exact")
                if c in controllers
                for n, p, z in runs_of
            ]
            tasks.append(Task("filter report", lambda: (filter_text(filter, unit), {})))
            law = adaptation
            if law is None:  # noise_sd builds the supervisor with its dead zones
                law = SupervisedStrategy() if noise_sd is None else Adaptation()

            def learned_nimc(c: str, inv: Any) -> NIMC:
                kw: dict[str, Any] = {
                    "fuzzy": {},
                    "adaptive": {"adaptation": copy.deepcopy(law), "learning_smoothing": smooth},
                    "literal": {"adaptation": Adaptation()},
                }[c]
                return NIMC(
                    filter,
                    copy.deepcopy(inv),
                    u_limit=u_limit,
                    estimator=est(),
                    **kw,
                    **aware,
                    **imc,
                )

            def learned_run(n: str, p: Plant, z: bool, c: str) -> Callable[[Any], Any]:
                def task(inv: Any) -> Any:
                    if isinstance(inv, FailedDesign):  # no inverse: the row says why
                        return None, {(n, c): (inv, 0.0)}
                    return None, {(n, c): run(n, p, z, lambda: learned_nimc(c, inv))}

                return task

            # the learned rows, once the inverse is identified (late: it travels by pickle)
            late = [
                Task(f"{n} {c} run", learned_run(n, p, z, c))
                for c in ("adaptive", "literal", "fuzzy")
                if c in controllers
                for n, p, z in runs_of
            ]
            done: dict[tuple[str, str], Any] = {}

            def arrived(i: int, out: Any) -> None:
                done.update(out[1])
                bar.update(len(out[1]) + (pool.tasks[i].name.endswith("tuning and runs")))

            pool = TaskPool(tasks, workers, arrived, late)
            stack.enter_context(pool)
            if learned & set(controllers):
                bar.set_postfix_str("identifying the fuzzy inverse", refresh=True)
                how = identification_recipe(recipe, dt, integrator, region)
                try:
                    inv, design["identification"] = learned_inverse(
                        plant, filter, inverse, how, dt=dt, integrator=integrator, u_limit=u_limit
                    )
                except IDENTIFICATION_FAILURES as exc:  # the other rows kept; these say why
                    text = " ".join(str(exc).split())
                    inv = FailedDesign(f"identification failed: {type(exc).__name__}: {text}")
                    design["identification"] = {"failed": inv.why}
                pool.publish(inv)
                bar.update(1)
            bar.set_postfix_str("runs", refresh=True)
            results = pool.finish()
            for i, task in enumerate(tasks):
                if task.name.endswith("tuning and runs"):
                    design[task.name.split()[0]] = results[i][0]
            filter_settings = results[len(tasks) - 1][0]
            rows, runs = [], {}
            for pname, p, _ in runs_of:
                for c in controllers:
                    res, seconds = done[pname, c]
                    if isinstance(res, FailedDesign):
                        q, m = len(plant.outputs), len(plant.inputs)
                        rows.append(ComparisonRow.failed(pname, c, q, m, res.why))
                        continue
                    runs[pname, c] = res
                    rows.append(
                        ComparisonRow.from_result(
                            pname, c, res, seconds, p, u_limit, plant.time_unit or "s"
                        )
                    )
    finally:
        stack.close()  # stops a worker still running
        bar.close()
    result = Comparison(
        rows=tuple(rows),
        runs=runs,
        plant_name=plant.name,
        drift=dict(drift or {}),
        settings={
            "dt": dt,
            "t_final": t_final,
            "settling_time": scales.settling_time,
            "time_unit": getattr(plant, "time_unit", "s"),
            "integrator": integrator,
            "u_limit": u_limit,
            "filter": filter_settings,
            "reference": reference_text(reference, plant.time_unit or "s"),
            **(
                {
                    "sensor": {
                        "measurement_noise": sensor_text(measurement_noise),
                        "quantization": sensor_text(quantization),
                        "seed": 0 if seed is None else seed,
                    },
                    "estimator": _estimator_text(
                        est() if estimator is not None else None,
                        noise_sd is not None,
                        imc.get("structure") == "classic",
                    ),
                }
                if sensor
                else {}
            ),
            **({} if noise_sd is None else {"noise_sd": np.atleast_1d(noise_sd).tolist()}),
        },
        design=design,
        seconds=time.perf_counter() - t0,
        workers=workers,
    )
    if out is not None:
        result.write(out, overwrite=overwrite)
    return result


def _estimator_text(given: object, noise_sd: bool, classic: bool) -> str:
    """The estimator the runs used, as the report's sensor line says it."""
    if given is not None:
        return repr(given)
    if not noise_sd:
        return "finite-difference"
    if classic:
        return "noise_sd's: none on the classic structure (its features are the internal model's)"
    return (
        "noise_sd's: a KalmanDifferentiator following each NIMC's inner loop (the NMPC: "
        "finite differences)"
    )
