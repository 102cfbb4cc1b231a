"""The reproduction's noise section: what a real sensor does to each NIMC (issue 26).

The realistic setting's pendulum (Table 4.1's model; the fuzzy inverse identified as
the realistic setting does, ``identify_for(plant_spec("pendulum"), "realistic")``) runs
on the plants of Tables 4.2 and 4.3 with ``design_filter(1.5, 0.9)``, Δt = 0.01 s and a
±0.2 rad square of period 10 s, as in issue 26's table, through a sensor of white noise
of sd 1e-4 and 1e-3 rad (an encoder's resolution), seeded. Each of the exact, fuzzy
and adaptive fuzzy NIMC runs with the noise-free defaults ("default": finite
differences, the literal §3.8 strategy) and with ``NIMC(noise_sd=σ)`` ("noise_sd"),
beside its run on a clean sensor. MSE is against the *true* output (the controller sees
the measurement); u_peak, u_tv and chatter are
:func:`~nimc_toolbox.simulation.effort_metrics`'. ``benchmarks/noise_goals.py`` runs
the same cases with a quantiser and two plants of other scales.
"""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Sequence
from typing import Any

from ...controllers import NIMC, Adaptation, ExactInverse
from ...filters import design_filter
from ...references import square
from ...simulation import simulate
from ._builders import identify_for
from ._specs import plant_spec

__all__ = ["NOISE_KINDS", "NOISE_LEVELS", "NOISE_TABLES", "noise_section", "noise_study"]

NOISE_LEVELS = (1e-4, 1e-3)
"""The sensor's noise sd (rad) of the section."""

NOISE_TABLES = ("4.2", "4.3")
"""The tables whose plants the section runs."""

NOISE_KINDS = ("exact", "fuzzy", "adaptive")
"""The controllers of the section."""

_FILTER = (1.5, 0.9)  # design_filter(ts, zeta): the dissertation's pendulum filter
_DT = 0.01  # s
_SQUARE = (-0.2, 0.2, 10.0)  # rad, rad, s: the reference of every run


def noise_study(
    *,
    t_final: float = 20.0,
    levels: Sequence[float] = NOISE_LEVELS,
    tables: Sequence[str] = NOISE_TABLES,
    kinds: Sequence[str] = NOISE_KINDS,
    inverse: Any = None,
    seed: int = 1,
) -> list[dict[str, Any]]:
    """Run the section's cases (module docstring) and return one row per run.

    Parameters
    ----------
    t_final : float, default 20.0
    levels : sequence of float, default ``NOISE_LEVELS``
        Noise sd (rad), each > 0.
    tables : sequence of str, default ``NOISE_TABLES``
    kinds : sequence of str, default ``NOISE_KINDS``
    inverse : FuzzyInverse, optional
        The fuzzy inverse (default: identified as the realistic setting does).
    seed : int, default 1
        The noise's seed.

    Returns
    -------
    list of dict
        ``table``, ``controller``, ``settings`` ("default" or "noise_sd"), ``noise_sd``
        (0 for the clean sensor), ``mse`` (None when unstable), ``u_peak``, ``u_tv``,
        ``chatter``, ``verdict``.
    """
    spec = plant_spec("pendulum")
    design = spec.plant(spec.tables[0])
    if inverse is None and set(kinds) - {"exact"}:
        inverse = identify_for(spec, "realistic").inverse
    F = design_filter(*_FILTER)
    rows = []
    for table in tables:
        plant = spec.plant(table)
        for kind in kinds:
            cases = [("default", 0.0)] + [(s, sd) for sd in levels for s in ("default", "noise_sd")]
            for settings, sd in cases:
                inv = ExactInverse(design) if kind == "exact" else copy.deepcopy(inverse)
                c = NIMC(
                    F,
                    inv,
                    adaptation=Adaptation() if kind == "adaptive" else None,
                    noise_sd=sd if settings == "noise_sd" else None,
                )
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    res = simulate(
                        plant,
                        c,
                        square(*_SQUARE),
                        _DT,
                        t_final,
                        "rk",
                        measurement_noise=sd or None,
                        seed=seed,
                    )
                m = res.metrics()[plant.outputs[0]]
                mse = float(res.mse[0])
                rows.append(
                    {
                        "table": table,
                        "controller": kind,
                        "settings": settings,
                        "noise_sd": sd,
                        "mse": mse if math.isfinite(mse) and not res.diverged else None,
                        "u_peak": float(m["u_peak"]),
                        "u_tv": float(m["u_tv"]),
                        "chatter": float(m["chatter"]),
                        "verdict": res.verdict.kind.value,
                    }
                )
    return rows


def _cell(row: dict[str, Any] | None) -> str:
    if row is None:
        return "—"
    mse = "unstable" if row["mse"] is None else f"{row['mse']:.2g}"
    return f"{mse} / {row['u_peak']:.3g} / {row['chatter']:.2f}"


def noise_section(results: dict[str, Any]) -> list[str]:
    """The report's Markdown lines of the section (none when ``results`` has no rows).

    Parameters
    ----------
    results : dict
        ``results.json``'s content; its ``noise`` rows (:func:`noise_study`).

    Returns
    -------
    list of str
    """
    rows = results.get("noise") or []
    if not rows:
        return []
    levels = sorted({r["noise_sd"] for r in rows if r["noise_sd"] > 0})
    lines = [
        "## A real sensor: measurement noise (realistic setting, pendulum)",
        "",
        "Table 4.1's model on the plants of Tables "
        + " and ".join(dict.fromkeys(r["table"] for r in rows))
        + f", `design_filter({_FILTER[0]:g}, {_FILTER[1]:g})`, Δt {_DT:g} s, a square between "
        f"{_SQUARE[0]:g} and {_SQUARE[1]:g} rad, white noise on the measured angle (seeded); MSE "
        "against the true angle (rad²) / u_peak / chatter (the fraction of samples where "
        "the input's rate reverses). *default*: the noise-free settings (finite "
        "differences, §3.8 as printed); *noise_sd*: `NIMC(noise_sd=σ)` (docs/sensors.md).",
        "",
    ]
    for table in dict.fromkeys(r["table"] for r in rows):
        head = "| controller | settings | clean (default) | " + " | ".join(
            f"σ = {s:g}" for s in levels
        )
        lines += [f"### Table {table}", "", head + " |", "|---" * (3 + len(levels)) + "|"]
        for kind in dict.fromkeys(r["controller"] for r in rows if r["table"] == table):

            def find(settings, sd, kind=kind, table=table):
                for r in rows:
                    if (r["table"], r["controller"], r["settings"], r["noise_sd"]) == (
                        table,
                        kind,
                        settings,
                        sd,
                    ):
                        return r
                return None

            clean = _cell(find("default", 0.0))
            for settings in ("default", "noise_sd"):
                cells = " | ".join(_cell(find(settings, sd)) for sd in levels)
                lines.append(f"| {kind} | {settings} | {clean} | {cells} |")
        lines.append("")
    return lines
