"""Does the controller's inverse belong to the plant it runs on? A check of scales only.

An inverse identified on another plant (another file, another unit) runs without an
error: the loop only shows it later as a run that left its region. Its stated
``operating_range`` (an identified :class:`~nimc_toolbox.controllers.FuzzyInverse`'s
region, an :class:`~nimc_toolbox.controllers.ExactInverse`'s plant's) against the
simulated plant's says so before the run.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from ..exceptions import InverseMismatchWarning

__all__ = ["SCALE_RATIO", "inverse_mismatch", "warn_inverse_mismatch"]

SCALE_RATIO = 100.0
"""Operating spans differing by more than this factor belong to different plants."""


def inverse_mismatch(
    inverse_range: Any, plant_range: Any, names: list[str] | None = None
) -> str | None:
    """Why an inverse's operating range cannot be the plant's, or None.

    Parameters
    ----------
    inverse_range, plant_range : sequence of (low, high), one per output
    names : list of str, optional
        The plant's output names.

    Returns
    -------
    str or None
        E.g. "h: the inverse was learned over [175, 423], the plant works in [0.0005,
        0.0014]": ranges apart by more than the wider one's span, or spans differing by
        more than :data:`SCALE_RATIO`.
    """
    a = np.asarray(inverse_range, dtype=float).reshape(-1, 2)
    b = np.asarray(plant_range, dtype=float).reshape(-1, 2)
    if a.shape != b.shape or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return None
    parts = []
    for j, ((lo1, hi1), (lo2, hi2)) in enumerate(zip(a, b, strict=True)):
        w1, w2 = hi1 - lo1, hi2 - lo2
        if not (w1 > 0 and w2 > 0):
            continue
        gap = max(lo1, lo2) - min(hi1, hi2)  # > 0: the ranges do not meet
        ratio = max(w1, w2) / min(w1, w2)
        if gap > max(w1, w2) or ratio > SCALE_RATIO:
            name = names[j] if names is not None and j < len(names) else f"y{j}"
            parts.append(
                f"{name}: the inverse was learned over [{lo1:.4g}, {hi1:.4g}], the plant "
                f"works in [{lo2:.4g}, {hi2:.4g}]"
            )
    return "; ".join(parts) or None


def warn_inverse_mismatch(plant: Any, controller: Any) -> None:
    """Warn before a run whose controller's inverse cannot be the plant's.

    The warning is an :class:`~nimc_toolbox.exceptions.InverseMismatchWarning`
    (:func:`inverse_mismatch` says why); nothing is said when either range is unknown.
    """
    inverse = getattr(controller, "inverse", None)
    stated = getattr(inverse, "operating_range", None)
    own = getattr(plant, "operating_range", None)
    if stated is None or own is None:
        return
    why = inverse_mismatch(stated, own, list(getattr(plant, "outputs", []) or []) or None)
    if why is not None:
        warnings.warn(
            f"the controller's inverse does not look like {plant.name!r}'s: {why}. An "
            "inverse identified on another plant runs, but not as the plant's inverse: "
            "identify it on this plant (or give the plant its operating_range)",
            InverseMismatchWarning,
            stacklevel=3,
        )
