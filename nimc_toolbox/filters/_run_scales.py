"""A run's time scales from the reference filter: sampling period, reference period, horizon.

A loop is designed around its filter F(s): the tracking error is judged against y_d = F(r),
so the filter's 2 % settling time t_s is the plant's own time scale, whatever its unit
(hours for a furnace, milliseconds for a motor). :func:`run_scales` turns it into the
defaults of a run:

* ``dt``: t_s / :data:`SAMPLES_PER_SETTLING` (150, the dissertation's ratio: t_s = 1.5 s at
  dt = 0.01 s, also the identification's default), rounded to the nearest 1-2-5 value;
* ``period`` of the standard square wave and sine: :data:`PERIODS_PER_SETTLING` (20/3)
  settling times, rounded the same way, so each half period holds a step and 3.3
  settling times of rest after it (the dissertation's 10 s at t_s = 1.5 s);
* ``t_final``: two periods (two steps up, two down).

Every filter with t_s from about 1.07 to 2.12 (in the plant's unit; the dissertation's
1.5 s among them) gets exactly the earlier absolute defaults, dt = 0.01, period 10 and
t_final = 20; a run holds about 2000 samples whatever t_s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .._validation import check_int, check_positive
from ._design import settling_time
from ._discrete import DiscreteFilter, FilterSpec, transfer_functions

__all__ = ["PERIODS_PER_SETTLING", "SAMPLES_PER_SETTLING", "RunScales", "nice_value", "run_scales"]

SAMPLES_PER_SETTLING = 150
"""Default samples per filter settling time (t_s / dt)."""

PERIODS_PER_SETTLING = 20.0 / 3.0
"""Default period of the standard square wave and sine, in filter settling times."""

_NICE = (1.0, 2.0, 5.0, 10.0)


def nice_value(x: float) -> float:
    """The 1-2-5 value (…, 0.5, 1, 2, 5, 10, …) nearest ``x`` on a log scale.

    Parameters
    ----------
    x : float
        A positive number.

    Returns
    -------
    float
        E.g. 0.0133 -> 0.01, 0.0167 -> 0.02, 33.3 -> 50 (log distance: 0.18 against 0.22).
    """
    x = check_positive(x, "x")
    decade = math.floor(math.log10(x))
    base = 10.0**decade
    best = min(_NICE, key=lambda m: abs(math.log10(x / (m * base))))
    value = best * base
    return float(f"{value:.12g}")  # 0.1 * 0.1 -> 0.01 exactly, not 0.010000000000000002


@dataclass(frozen=True)
class RunScales:
    """The time scales a filter implies for a run, in the plant's time unit.

    Attributes
    ----------
    settling_time : float
        The filter's 2 % settling time, the slowest channel's.
    dt : float
        Sampling period.
    period : float
        Period of the standard square wave and sine (``references.StandardReference``).
    t_final : float
        Horizon: two periods.
    """

    settling_time: float
    dt: float
    period: float
    t_final: float


def run_scales(filter: FilterSpec, n_channels: int = 1) -> RunScales:
    """The sampling period, reference period and horizon of a run with ``filter``.

    Parameters
    ----------
    filter : FilterSpec
        The reference filter: a transfer function, one per channel, or a
        :class:`DiscreteFilter` (its continuous design is measured).
    n_channels : int, default 1
        Number of channels (plant outputs).

    Returns
    -------
    RunScales
        See the module docstring for the rule.

    Raises
    ------
    InvalidParameterError
        If ``filter`` is not a filter spec of ``n_channels`` channels.
    """
    n_channels = check_int(n_channels, "n_channels", minimum=1)
    if isinstance(filter, DiscreteFilter):
        tfs = list(filter.continuous)
    else:
        tfs = transfer_functions(filter, n_channels)
    ts = max(settling_time(tf) for tf in tfs)
    period = nice_value(PERIODS_PER_SETTLING * ts)
    return RunScales(
        settling_time=ts,
        dt=nice_value(ts / SAMPLES_PER_SETTLING),
        period=period,
        t_final=2.0 * period,
    )
