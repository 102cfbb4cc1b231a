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

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import InvalidParameterError, RLSWindupWarning
from ..simulation import SimResult, simulate
from .builders import CONTROLLERS, build_controller, identify_for
from .scenarios import SETTINGS, Scenario, setting_name
from .specs import TABLES, plant_names, plant_spec

__all__ = ["BOUND", "Reproduction", "Run", "count_runs", "reproduce_runs"]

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
                ch: {
                    k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                    for k, v in m.items()
                }
                for ch, m in metrics.items()
            },
            "stability_events": int((res.signals["event_kind"] == 1).sum()),
            "large_error_events": int((res.signals["event_kind"] == 2).sum()),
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
    plants: tuple[str, ...] | None = None,
    tables: tuple[str, ...] = TABLES,
    controllers: tuple[str, ...] = CONTROLLERS,
    t_final: float = 20.0,
    progress: Callable[[str], None] | None = None,
) -> Reproduction:
    """Run the reproduction (see the module docstring).

    Parameters
    ----------
    settings : tuple of str
        Subset of :data:`~nimc_toolbox.experiments.SETTINGS` ("seed" is accepted for
        "dissertation").
    plants : tuple of str, optional
        Registered plants (default all, :func:`~nimc_toolbox.experiments.plant_names`).
    tables : tuple of str
        Tables to run (each plant runs those of its spec's tables that are listed).
    controllers : tuple of str
        Subset of :data:`CONTROLLERS`.
    t_final : float, default 20.0
        Horizon of every run (s).
    progress : callable, optional
        Called as ``progress(description)`` after every run (e.g. a tqdm update).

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
    with warnings.catch_warnings():  # the RLS wind-up guard may warn in adaptive runs
        warnings.simplefilter("ignore", RLSWindupWarning)
        return _reproduce(settings, plants, tables, controllers, t_final, progress)


def count_runs(
    settings: tuple[str, ...] = tuple(SETTINGS),
    plants: tuple[str, ...] | None = None,
    tables: tuple[str, ...] = TABLES,
    controllers: tuple[str, ...] = CONTROLLERS,
) -> int:
    """How many runs :func:`reproduce_runs` makes with these subsets."""
    plants = plant_names() if plants is None else tuple(plants)
    per_setting = sum(len([t for t in plant_spec(p).tables if t in tables]) for p in plants)
    return len(settings) * per_setting * len(controllers)


def _reproduce(settings, plants, tables, controllers, t_final, progress) -> Reproduction:
    t0 = time.perf_counter()
    out = Reproduction()
    for setting in settings:
        integ = SETTINGS[setting][1]
        for name in plants:
            spec = plant_spec(name)
            ident = None
            if {"fuzzy", "adaptive"} & set(controllers):
                ts = time.perf_counter()
                ident = identify_for(spec, setting)
                out.identification[f"{setting}/{name}"] = {
                    "samples": int(ident.targets.shape[0]),
                    "rules": ident.inverse.n_rules,
                    "relative_fit_rms": ident.relative_fit_rms,
                    "cond": [None if not math.isfinite(c) else c for c in ident.cond],
                    "rank": ident.rank,
                    "seconds": round(time.perf_counter() - ts, 2),
                }
            for table in [t for t in spec.tables if t in tables]:
                sc = Scenario(name, table, t_final=t_final)
                plant = sc.plant
                for ctrl in controllers:
                    c = build_controller(ctrl, sc, setting, ident)
                    ts = time.perf_counter()
                    res = simulate(plant, c, sc.reference, sc.dt, sc.t_final, integ, bound=BOUND)
                    out.runs.append(Run(setting, sc, ctrl, res, time.perf_counter() - ts))
                    if progress is not None:
                        progress(f"{setting} {sc.name} {ctrl}")
    out.seconds = time.perf_counter() - t0
    return out
