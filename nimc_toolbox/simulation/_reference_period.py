"""A named reference whose default period is too short for the controller's filter.

``simulate(plant, controller, "square", dt, t_final)`` flips the square wave every
``references.PERIOD / 2`` time units whatever the filter: on a plant in ms with a 10 ms
filter the reference flipped every 5 ms and y_d never settled (user trial 11), while
``compare``, ``sweep`` and the CLI take the period from the filter's time scale
(:func:`~nimc_toolbox.references.run_defaults`). :func:`warn_reference_period` says so
before the run; the run goes ahead as asked.
"""

from __future__ import annotations

import warnings
from typing import Any

from ..exceptions import ReferencePeriodWarning
from ..filters import run_scales, settling_time
from ..references import PERIOD

__all__ = ["reference_period_message", "warn_reference_period"]


def reference_period_message(reference: Any, controller: Any, time_unit: str) -> str | None:
    """The warning's text, or None when the named reference's period suits the filter.

    Parameters
    ----------
    reference : object
        ``simulate``'s reference: only the names "square" and "sine" (the default
        period :data:`~nimc_toolbox.references.PERIOD`) are judged.
    controller : object
        After ``reset``: its ``discrete_filter.continuous`` (the NIMC, PID, PID-FLC and
        NMPC have one) gives the settling time; without one nothing is judged.
    time_unit : str
        The plant's time unit, for the text.

    Returns
    -------
    str or None
    """
    if not isinstance(reference, str) or reference not in ("square", "sine"):
        return None  # an array, a callable or a Reference sets its own times
    tfs = getattr(getattr(controller, "discrete_filter", None), "continuous", None)
    if not tfs:
        return None
    ts = max(settling_time(tf) for tf in tfs)
    if PERIOD / 2 >= ts:
        return None
    period = run_scales(list(tfs), len(tfs)).period
    return (
        f"reference {reference!r} has the default period {PERIOD:g} {time_unit}, but the "
        f"filter settles in {ts:.3g} {time_unit}: y_d flips before it settles. For a "
        f"period in the filter's time scale ({period:g} {time_unit}) pass "
        f"references.run_defaults(F, q).reference, or StandardReference({reference!r}, "
        f"{period:g})"
    )


def warn_reference_period(reference: Any, controller: Any, time_unit: str) -> None:
    """Warn (:class:`~nimc_toolbox.exceptions.ReferencePeriodWarning`) where the message speaks."""
    text = reference_period_message(reference, controller, time_unit)
    if text is not None:
        warnings.warn(text, ReferencePeriodWarning, stacklevel=4)
