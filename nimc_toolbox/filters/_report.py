"""Does a filter meet its spec? Measured step metrics beside the spec (Fig. 4.3)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from .._validation import check_int, check_real, check_time_unit
from ..exceptions import InvalidParameterError
from ._design import SETTLING_BAND, overshoot_from_zeta, settling_time, zeta_from_overshoot

__all__ = ["FilterReport", "filter_report"]

SETTLING_TOLERANCE = 0.005
"""A measured settling time within 0.5 % of the spec counts as meeting it."""


@dataclass(frozen=True)
class FilterReport:
    """Measured step response of a filter beside its spec.

    Attributes
    ----------
    system : control.TransferFunction
    ts_spec : float or None
        Required 2 % settling time (s).
    zeta_spec : float or None
        Required damping ratio (``None`` for order 1).
    overshoot_spec : float or None
        Allowed overshoot in percent (from the spec, or implied by ``zeta_spec``).
    rise_time, settling_time, overshoot, peak, steady_state : float
        Measured: 10-90 % rise time and 2 % settling time (s), overshoot (percent),
        peak value and final value of the unit step response. ``rise_time``, ``peak``
        and ``overshoot`` come from python-control's ``step_info`` on a grid of
        ``n_grid`` points; ``settling_time`` from
        :func:`~nimc_toolbox.filters.settling_time` (grid plus exact refinement).
    time : numpy.ndarray of shape (n_grid,)
        Time grid of the measured step response (s).
    response : numpy.ndarray of shape (n_grid,)
        The unit step response on ``time``.
    time_unit : str, default "s"
        The unit of every time above (the plant's: a filter for a plant in hours has
        its settling time in hours); only the text and the plot use it.
    """

    system: control.TransferFunction
    ts_spec: float | None
    zeta_spec: float | None
    overshoot_spec: float | None
    rise_time: float
    settling_time: float
    overshoot: float
    peak: float
    steady_state: float
    time: np.ndarray = field(repr=False)
    response: np.ndarray = field(repr=False)
    time_unit: str = "s"

    @property
    def settling_error(self) -> float:
        """Relative error of the measured settling time against the spec (NaN without one)."""
        if self.ts_spec is None:
            return math.nan
        return self.settling_time / self.ts_spec - 1.0

    @property
    def meets_spec(self) -> bool:
        """Settling within 0.5 % of ts (or faster) and overshoot at most the allowed + 0.01 %."""
        ok = True
        if self.ts_spec is not None:
            ok &= self.settling_time <= self.ts_spec * (1.0 + SETTLING_TOLERANCE)
        if self.overshoot_spec is not None:
            ok &= self.overshoot <= self.overshoot_spec + 0.01
        return bool(ok)

    def rows(self) -> list[tuple[str, str, str]]:
        """(quantity, spec, measured) rows of the report table."""

        def fmt(v: float | None, unit: str = "") -> str:
            return "-" if v is None else f"{v:.4g}{unit}"

        return [
            (
                "2 % settling time",
                fmt(self.ts_spec, f" {self.time_unit}"),
                fmt(self.settling_time, f" {self.time_unit}"),
            ),
            ("overshoot", fmt(self.overshoot_spec, " %"), fmt(self.overshoot, " %")),
            ("damping ratio", fmt(self.zeta_spec), "-"),
            ("10-90 % rise time", "-", fmt(self.rise_time, f" {self.time_unit}")),
            ("steady-state value", "1", fmt(self.steady_state)),
        ]

    def __str__(self) -> str:
        lines = [f"{'':<20}{'spec':>12}{'measured':>14}"]
        lines += [f"{q:<20}{s:>12}{m:>14}" for q, s, m in self.rows()]
        if self.ts_spec is not None:
            verdict = "meets" if self.meets_spec else "MISSES"
            lines.append(
                f"{verdict} the spec (settling {100 * self.settling_error:+.2f} % against ts)"
            )
        return "\n".join(lines)

    def plot(self, ax: Any = None) -> Any:
        """Plot the step response with the 2 % band and the spec'd settling time (Fig. 4.3).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw into; default a new figure's.

        Returns
        -------
        matplotlib.axes.Axes
        """
        if ax is None:
            import matplotlib.pyplot as plt

            ax = plt.figure(figsize=(6.4, 4.0)).add_subplot()
        ss = self.steady_state
        ax.plot(self.time, self.response, label="step response")
        ax.axhspan(
            ss * (1 - SETTLING_BAND), ss * (1 + SETTLING_BAND), color="0.85", label="2 % band"
        )
        ax.axvline(
            self.settling_time,
            color="C1",
            ls="--",
            label=f"settled {self.settling_time:.3f} {self.time_unit}",
        )
        if self.ts_spec is not None:
            ax.axvline(
                self.ts_spec,
                color="C2",
                ls=":",
                label=f"spec ts {self.ts_spec:.3g} {self.time_unit}",
            )
        ax.set_xlabel(f"time ({self.time_unit})")
        ax.set_ylabel("v")
        ax.set_title("Filter step response")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right")
        return ax

    def to_dict(self) -> dict[str, Any]:
        """The numbers of the report as plain Python values (for JSON)."""
        return {
            "num": [float(c) for c in np.ravel(self.system.num[0][0])],
            "den": [float(c) for c in np.ravel(self.system.den[0][0])],
            "ts_spec": self.ts_spec,
            "zeta_spec": self.zeta_spec,
            "overshoot_spec": self.overshoot_spec,
            "rise_time": self.rise_time,
            "settling_time": self.settling_time,
            "overshoot": self.overshoot,
            "peak": self.peak,
            "steady_state": self.steady_state,
            "meets_spec": self.meets_spec,
        }


def filter_report(
    system: control.TransferFunction,
    ts: float | None = None,
    zeta: float | None = None,
    *,
    overshoot: float | None = None,
    n_grid: int = 40_001,
    time_unit: str = "s",
) -> FilterReport:
    """Measure a filter's unit step response and set it beside a spec.

    Parameters
    ----------
    system : control.TransferFunction
        Continuous SISO filter.
    ts, zeta, overshoot : float, optional
        The spec (as for :func:`~nimc_toolbox.filters.design_filter`); ``zeta`` implies
        an allowed overshoot, ``overshoot`` a damping ratio.
    n_grid : int, default 40001
        Grid points for ``step_info`` over 2.5 settling times, >= 101.
    time_unit : str, default "s"
        The unit of ``ts`` and of the filter's time (the plant's ``time_unit``), for
        the report's text and plot.

    Returns
    -------
    FilterReport

    Raises
    ------
    InvalidParameterError, NonFiniteError
        Naming the argument: ``system`` not a stable continuous-time SISO transfer
        function; ``ts`` or ``zeta`` not a positive number; ``overshoot`` outside
        [0, 100); ``n_grid`` not an integer >= 101 (bools and strings are refused).
    """
    if not isinstance(system, control.TransferFunction):
        raise InvalidParameterError(
            f"system must be a control.TransferFunction, got {type(system).__name__}"
        )
    if system.ninputs != 1 or system.noutputs != 1 or not system.isctime(strict=True):
        raise InvalidParameterError("system must be a continuous-time SISO transfer function")
    ts = None if ts is None else check_real(ts, "ts", gt=0.0)
    zeta = None if zeta is None else check_real(zeta, "zeta", gt=0.0)
    overshoot = None if overshoot is None else check_real(overshoot, "overshoot", ge=0.0, lt=100.0)
    n_grid = check_int(n_grid, "n_grid", minimum=101)
    t_settle = settling_time(system)
    t = np.linspace(0.0, 2.5 * max(t_settle, ts or 0.0), n_grid)
    resp = control.step_response(system, T=t)
    y = np.asarray(resp.outputs).ravel()
    # from the response already computed (the system again would simulate it again)
    info = control.step_info(y, T=t, yfinal=float(np.real(system.dcgain())))
    if zeta is not None and overshoot is None:
        overshoot = overshoot_from_zeta(zeta)
    elif overshoot is not None and zeta is None:
        zeta = zeta_from_overshoot(overshoot)
    return FilterReport(
        system=system,
        ts_spec=None if ts is None else float(ts),
        zeta_spec=None if zeta is None else float(zeta),
        overshoot_spec=None if overshoot is None else float(overshoot),
        rise_time=float(info["RiseTime"]),
        settling_time=t_settle,
        overshoot=float(info["Overshoot"]),
        peak=float(info["Peak"]),
        steady_state=float(info["SteadyStateValue"]),
        time=t,
        response=y,
        time_unit=check_time_unit(time_unit),
    )
