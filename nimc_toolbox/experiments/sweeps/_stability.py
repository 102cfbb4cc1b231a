"""Which rows of a sweep's table count as stable: one rule for the table, report and maps."""

from __future__ import annotations

from typing import Any

import numpy as np

from ...simulation import BOUNDED_VERDICTS

__all__ = ["stable_mask"]


def stable_mask(table: Any) -> np.ndarray:
    """Rows that neither diverged nor failed and (where recorded) have a bounded verdict.

    Parameters
    ----------
    table : pandas.DataFrame
        A sweep's table (``diverged``, ``failed`` and, from runs with a verdict,
        ``verdict`` columns).

    Returns
    -------
    numpy.ndarray of bool, shape (len(table),)
        Bounded: tracking, inaccurate, stuck or saturated (a growing oscillation or a
        run that left its operating region is not stable, whatever its MSE).
    """
    ok = ~table["diverged"] & ~table["failed"]
    if "verdict" in table.columns:
        ok &= table["verdict"].isin(BOUNDED_VERDICTS)
    return ok.to_numpy(dtype=bool)
