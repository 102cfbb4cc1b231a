"""The sentences of a comparison's report, each formatted from its measured rows.

Bound as :meth:`Comparison.findings <nimc_toolbox.experiments.comparison.Comparison.findings>`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ...simulation import CHATTERING, suggested_noise_sd
from ._adapted import adaptation_findings
from ._row import SENSOR_SUFFIX, ComparisonRow
from ._text import LABELS, ms_text

__all__ = ["comparison_findings"]


def comparison_findings(self: Any) -> list[str]:
    """Sentences formatted from the measured rows (nothing is asserted that was not run)."""
    out = []
    unit = self.settings.get("time_unit") or "s"
    ts, horizon = self.settings.get("settling_time"), self.settings.get("t_final")
    if ts is not None and horizon is not None and horizon < ts:
        out.append(
            f"The horizon {horizon:g} {unit} is shorter than the filter's settling time "
            f"{ts:.3g} {unit}: no step of y_d can settle in it (settling times are inf); "
            "leave t_final unset for two periods of the standard square wave."
        )
    failed = [r for r in self.rows if r.verdict == "failed"]
    for why in dict.fromkeys(r.verdict_reason for r in failed):
        names = dict.fromkeys(LABELS[r.controller] for r in failed if r.verdict_reason == why)
        out.append(f"{', '.join(names)}: not run ({why}).")
    for plant in dict.fromkeys(r.plant for r in self.rows):
        rows = [r for r in self.rows if r.plant == plant and r.verdict != "failed"]
        stable = [r for r in rows if r.bounded]
        # a row whose input left the limits in force (u_limit within the plant's
        # input_range) is not ranked with the ones that respected them
        within = [r for r in stable if not r.violation_fraction]
        if within:
            best = min(within, key=lambda r: max(r.mse))
            text = (
                f"On the {plant} plant the lowest worst-channel MSE is {max(best.mse):.3g} "
                f"({LABELS[best.controller]}"
                + (", among the inputs within the limits" if len(within) < len(stable) else "")
                + f"); {len(stable)} of {len(rows)} controllers stay bounded."
            )
            out.append(text)
        elif stable:
            out.append(
                f"On the {plant} plant {len(stable)} of {len(rows)} controllers stay "
                "bounded, every one with its input outside the limits in force (no MSE "
                "is ranked)."
            )
        for r in rows:
            if r.diverged and r.status.startswith("no inverse: "):
                out.append(
                    f"{LABELS[r.controller]} has no inverse on the {plant} plant: "
                    f"{r.status[len('no inverse: ') :]} (NotInvertibleError)."
                )
            elif r.diverged:
                out.append(
                    f"{LABELS[r.controller]} diverges on the {plant} plant at "
                    f"{r.t_diverged:.3g} {unit} ({r.cause.split(':')[0]})."
                )
            elif r.verdict and r.verdict != "tracking":
                out.append(
                    f"{LABELS[r.controller]} on the {plant} plant: {r.verdict} "
                    f"({r.verdict_reason})."
                )
            elif "; relay: " in r.status:
                out.append(
                    f"{LABELS[r.controller]} drives the {plant} plant as a relay: "
                    f"{r.status.split('; relay: ', 1)[1]} (its chatter, "
                    f"{max(r.chatter):.0%}, counts only flips between adjacent samples)."
                )
            elif max(r.chatter) > CHATTERING:
                out.append(
                    f"{LABELS[r.controller]} chatters on the {plant} plant: "
                    f"{max(r.chatter):.0%} of the samples flip the input's rate."
                )
        outside = [r for r in rows if r.violation_fraction]
        if outside:
            inside = [LABELS[r.controller] for r in rows if not r.violation_fraction]
            out.append(
                f"On the {plant} plant the input leaves the limits in force (u_limit "
                "within the plant's input_range) under "
                + ", ".join(
                    f"{LABELS[r.controller]} ({r.violation_fraction:.1%} of the samples, "
                    f"by up to {r.violation:.3g})"
                    for r in outside
                )
                + (f"; never under {', '.join(inside)}" if inside else "")
                + "."
            )
        out += _solver_findings(self, plant, rows)
        out += adaptation_findings(plant, rows, LABELS)
    out += _unaware_findings(self)
    if self.drift:
        for c in ("fuzzy", "adaptive", "literal", "nmpc"):
            try:
                a, b = self.row("nominal", c), self.row("drifted", c)
            except KeyError:
                continue
            if "failed" in (a.verdict, b.verdict):
                continue
            out.append(
                f"{LABELS[c]}: worst-channel MSE {max(a.mse):.3g} nominal, "
                f"{max(b.mse):.3g} drifted."
            )
    return out


def _unaware_findings(self: Any) -> list[str]:
    """The NIMCs ran through the sensor without ``noise_sd``: their input's TV, clean → sensor."""
    sensor = self.settings.get("sensor")
    if not sensor or self.settings.get("noise_sd") is not None:
        return []
    parts = []
    for r in self.rows:
        if (
            not r.plant.endswith(SENSOR_SUFFIX)
            or r.controller == "nmpc"
            or r.controller[:3] == "pid"
        ):
            continue
        try:
            c = self.row(r.plant[: -len(SENSOR_SUFFIX)], r.controller)
        except KeyError:
            continue
        tv = ", ".join(f"{a:.3g} → {b:.3g}" for a, b in zip(c.u_tv, r.u_tv, strict=True))
        flips = ", ".join(f"{b:.0%}" for b in r.chatter)
        parts.append(f"{LABELS[r.controller]} on {r.plant} {tv} (rate flips at {flips})")
    if not parts:
        return []
    sd, how = suggested_noise_sd(sensor)
    level = "<sd>" if sd is None else ", ".join(f"{v:.3g}" for v in sd)
    return [
        "The NIMCs were not given noise_sd: through the sensor their input's total "
        f'variation, clean → sensor, is {"; ".join(parts)}; compare(..., noise_sd="auto") '
        f"or NIMC(..., noise_sd={level}) ({how})."
    ]


def _solver_findings(self: Any, plant: str, rows: Sequence[ComparisonRow]) -> list[str]:
    out = []
    for r in rows:
        sv = r.solver
        if sv is None:
            continue
        text = f"{LABELS[r.controller]} on the {plant} plant: {sv['failures']} failed solves"
        if sv["failures"]:
            first = sv["failure_events"][0]
            unit = self.settings.get("time_unit") or "s"
            text += f" (first at {first['t']:.3g} {unit}, {first['status']}; each recorded)"
        text += (
            f"; solve time per sample median {ms_text(sv['solve_time_median'])} ms, "
            f"max {ms_text(sv['solve_time_max'])} ms"
        )
        others = [o for o in rows if o.solver is None]
        if others:
            fastest = min(others, key=lambda o: o.seconds_per_sample)
            text += (
                f"; wall time per sample {1e3 * r.seconds_per_sample:.2f} ms against "
                f"{1e3 * fastest.seconds_per_sample:.2f} ms for the "
                f"{LABELS[fastest.controller]} (same plant integration)"
            )
        out.append(text + ".")
    return out
