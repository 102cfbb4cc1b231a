"""The y-limits of a comparison's output panel: y_d's range, and what the bounded runs did."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...simulation import SimResult

__all__ = ["output_view"]


def output_view(runs: Sequence[SimResult], reference: SimResult, j: int) -> tuple[float, float]:
    """Output ``j``'s y-limits for a panel of ``runs``.

    y_d's range (from ``reference``, the run over the whole horizon) padded by half its
    span, widened to show every run that did not diverge up to two spans beyond it:
    a diverged trace squeezes nothing, a run that strays but stays bounded is seen.

    Parameters
    ----------
    runs : sequence of SimResult
        The panel's runs.
    reference : SimResult
        The run whose y_d is drawn (the longest).
    j : int
        The output channel.

    Returns
    -------
    (float, float)
        Lower and upper limit.
    """
    lo, hi = float(np.nanmin(reference.y_d[:, j])), float(np.nanmax(reference.y_d[:, j]))
    span = hi - lo or 1e-3 * abs(hi) or 1e-9
    seen_lo, seen_hi = lo, hi
    for res in runs:
        y = res.y[:, j]
        if not res.diverged and np.isfinite(y).any():
            seen_lo = min(seen_lo, float(np.nanmin(y)))
            seen_hi = max(seen_hi, float(np.nanmax(y)))
    view_lo = min(lo - 0.5 * span, max(seen_lo, lo - 2.0 * span) - 0.05 * span)
    view_hi = max(hi + 0.5 * span, min(seen_hi, hi + 2.0 * span) + 0.05 * span)
    return view_lo, view_hi
