"""Reproduce chapter 4: every scenario with every controller, in both settings.

For each setting (:data:`~nimc_toolbox.experiments.scenarios.SETTINGS`) and plant, a
fuzzy inverse is identified once on the Table 4.1 plant (the package's default recipe),
then every table's plant is run with

* ``fuzzy``: the non-adaptive fuzzy NIMC,
* ``adaptive``: the fuzzy NIMC with ``Adaptation()`` (§3.8),
* ``exact``: NIMC with the exact inverse of the Table 4.1 plant (the same design
  knowledge as the fuzzy model, without its approximation error),
* ``pidflc`` and ``pid``: the shipped tuned baselines (tuned on the Table 4.1 plant).

A run is "unstable" when |y| leaves ``bound`` (1.5 output units: the inverted pendulum
has fallen, the others are far beyond their ±0.5 references) or the integrator fails;
the same bound holds for every controller. Everything is seeded: two runs give the same
numbers.
"""

from __future__ import annotations

import copy
import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..controllers import (
    NIMC,
    Adaptation,
    ExactInverse,
    IdentificationRecipe,
    identify,
    seed_robot_structure,
)
from ..controllers.tuning import baseline, seed_filter, shipped_tunings
from ..exceptions import RLSWindupWarning
from ..simulation import SimResult, simulate
from .scenarios import PLANTS, SETTINGS, TABLES, Scenario

__all__ = ["CONTROLLERS", "Reproduction", "Run", "reproduce_runs"]

CONTROLLERS = ("fuzzy", "adaptive", "exact", "pidflc", "pid")
BOUND = 1.5


@dataclass(frozen=True)
class Run:
    """One scenario x controller x setting, with its result and summary numbers."""

    setting: str
    scenario: Scenario
    controller: str
    result: SimResult
    seconds: float

    @property
    def mse(self) -> list[float | None]:
        """MSE per channel, None where the run was unstable."""
        return [None if not math.isfinite(m) else float(m) for m in self.result.mse]

    @property
    def transient_percent(self) -> float:
        """max |y - y_d| over the run, in percent of the reference's peak-to-peak / 2."""
        res = self.result
        amp = 0.5 * float(np.ptp(res.r, axis=0).max()) or 1.0
        return float(100.0 * np.abs(res.y - res.y_d).max() / amp)

    def summary(self) -> dict[str, Any]:
        res = self.result
        metrics = res.metrics()
        return {
            "setting": self.setting,
            "scenario": self.scenario.name,
            "plant": self.scenario.plant_name,
            "table": self.scenario.table,
            "controller": self.controller,
            "mse": self.mse,
            "diverged": res.diverged,
            "t_diverged": res.t_diverged,
            "cause": res.cause,
            "transient_percent": self.transient_percent if not res.diverged else None,
            "metrics": {
                ch: {k: (None if not math.isfinite(v) else v) for k, v in m.items()}
                for ch, m in metrics.items()
            },
            "stability_events": int((res.signals.get("event_kind", np.array([])) == 1).sum()),
            "large_error_events": int((res.signals.get("event_kind", np.array([])) == 2).sum()),
            "a_min": float(res.a.min()),
            "seconds": round(self.seconds, 3),
        }


@dataclass
class Reproduction:
    """Every run of :func:`reproduce_runs`, plus the identification reports."""

    runs: list[Run] = field(default_factory=list)
    identification: dict[str, dict[str, Any]] = field(default_factory=dict)
    seconds: float = 0.0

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
    plants: tuple[str, ...] = PLANTS,
    tables: tuple[str, ...] = TABLES,
    controllers: tuple[str, ...] = CONTROLLERS,
    t_final: float = 20.0,
    progress: Any = None,
) -> Reproduction:
    """Run the reproduction (see the module docstring).

    Parameters
    ----------
    settings, plants, tables, controllers : tuples of names
        Subsets to run.
    t_final : float, default 20.0
        Horizon of every run (s).
    progress : callable, optional
        Called as ``progress(description)`` after every run (e.g. a tqdm update).
    """
    with warnings.catch_warnings():  # the RLS wind-up guard may warn in adaptive runs
        warnings.simplefilter("ignore", RLSWindupWarning)
        return _reproduce(settings, plants, tables, controllers, t_final, progress)


def _reproduce(settings, plants, tables, controllers, t_final, progress) -> Reproduction:
    t0 = time.perf_counter()
    out = Reproduction()
    shipped = shipped_tunings()
    for setting in settings:
        form, integ = SETTINGS[setting]
        for name in plants:
            F = seed_filter(name)
            ident = None
            if {"fuzzy", "adaptive"} & set(controllers):
                ts = time.perf_counter()
                structure = seed_robot_structure() if name == "cylindrical_robot" else None
                ident = identify(
                    Scenario(name, "4.1").identification_plant,
                    F,
                    IdentificationRecipe(formulation=form, integrator=integ),
                    structure=structure,
                )
                out.identification[f"{setting}/{name}"] = {
                    "samples": int(ident.targets.shape[0]),
                    "rules": ident.inverse.n_rules,
                    "relative_fit_rms": ident.relative_fit_rms,
                    "cond": [None if not math.isfinite(c) else c for c in ident.cond],
                    "rank": ident.rank,
                    "seconds": round(time.perf_counter() - ts, 2),
                }
            for table in tables:
                sc = Scenario(name, table, t_final=t_final)
                for ctrl in controllers:
                    c = _controller(ctrl, sc, F, form, ident, shipped)
                    ts = time.perf_counter()
                    res = simulate(sc.plant, c, sc.reference, sc.dt, sc.t_final, integ, bound=BOUND)
                    out.runs.append(Run(setting, sc, ctrl, res, time.perf_counter() - ts))
                    if progress is not None:
                        progress(f"{setting} {sc.name} {ctrl}")
    out.seconds = time.perf_counter() - t0
    return out


def _controller(kind: str, sc: Scenario, F: Any, form: str, ident: Any, shipped: dict) -> Any:
    if kind == "fuzzy":
        return NIMC(F, copy.deepcopy(ident.inverse), formulation=form)
    if kind == "adaptive":
        return NIMC(F, copy.deepcopy(ident.inverse), formulation=form, adaptation=Adaptation())
    if kind == "exact":
        return NIMC(F, ExactInverse(sc.identification_plant), formulation=form)
    return baseline(kind, sc.plant_name, shipped[sc.plant_name][kind]["gains"], F)
