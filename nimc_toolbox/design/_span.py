"""How much of an operating region a log's outputs span.

A closed-loop log follows its controller, not its reference: a sluggish PID tracking
references over the whole region may leave the output in two thirds of it (measured on
a hardening spring: references over +-0.02 m, the logged output within +-0.0135 m).
The NIMC then asks the inverse about outputs and derivatives the log never held, and
the fit there is the ridge's prior, not the plant. :func:`span_coverage` measures the
logged span of each output (the 1st to 99th percentile of the smoothed output, so a
noise spike does not count as coverage) against the region asked for.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidParameterError, ShapeError

__all__ = ["MIN_SPAN_SHARE", "PERCENTILES", "SpanCoverage", "span_coverage"]

#: Least share of each output's region the log must span before a warning.
MIN_SPAN_SHARE = 0.9
#: The logged span: these percentiles of the smoothed output.
PERCENTILES = (1.0, 99.0)


@dataclass(frozen=True)
class SpanCoverage:
    """The logged span of each output against its region.

    Attributes
    ----------
    region : tuple of (float, float)
        The region asked for, one pair per output.
    logged : tuple of (float, float)
        The :data:`PERCENTILES` of each output over the log.
    share : tuple of float
        The part of each region's span that the logged span overlaps, in [0, 1].
    names : tuple of str
        The outputs' names.
    """

    region: tuple[tuple[float, float], ...]
    logged: tuple[tuple[float, float], ...]
    share: tuple[float, ...]
    names: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """Every output spans at least :data:`MIN_SPAN_SHARE` of its region."""
        return all(s >= MIN_SPAN_SHARE for s in self.share)

    def describe(self) -> list[str]:
        """One sentence per output, from the numbers (for notes and warnings)."""
        return [
            f"the log spans {s:.0%} of the region for {n!r} "
            f"([{a:.4g}, {b:.4g}] of [{lo:.4g}, {hi:.4g}])"
            for n, s, (a, b), (lo, hi) in zip(
                self.names, self.share, self.logged, self.region, strict=True
            )
        ]


def span_coverage(
    y: np.ndarray, region: Sequence[tuple[float, float]], names: Sequence[str]
) -> SpanCoverage:
    """The share of each output's ``region`` that the samples ``y`` span.

    Parameters
    ----------
    y : numpy.ndarray of shape (n_samples, n_outputs)
        The (smoothed) outputs of the log.
    region : sequence of (float, float)
        One (low, high) pair per output, low < high.
    names : sequence of str
        One name per output.

    Returns
    -------
    SpanCoverage

    Raises
    ------
    ShapeError
        If ``y`` is not 2-D with one column per region pair and name.
    InvalidParameterError
        If a region pair is not finite with low < high, or ``y`` has no samples.
    """
    y = np.asarray(y, dtype=float)
    pairs = np.asarray(region, dtype=float).reshape(-1, 2) if np.size(region) else None
    if y.ndim != 2 or pairs is None or y.shape[1] != len(pairs) or len(names) != len(pairs):
        raise ShapeError(
            f"span_coverage needs y of shape (n, q) with q region pairs and names, got y "
            f"{y.shape}, region {np.shape(region)}, {len(names)} names"
        )
    if len(y) == 0:
        raise InvalidParameterError("span_coverage got no samples (y is empty)")
    if not (np.isfinite(pairs).all() and (pairs[:, 0] < pairs[:, 1]).all()):
        raise InvalidParameterError(
            f"region must be finite (low, high) pairs with low < high, got {pairs.tolist()}"
        )
    logged = np.nanpercentile(y, PERCENTILES, axis=0).T  # (q, 2)
    overlap = np.minimum(logged[:, 1], pairs[:, 1]) - np.maximum(logged[:, 0], pairs[:, 0])
    share = np.clip(overlap / (pairs[:, 1] - pairs[:, 0]), 0.0, 1.0)
    return SpanCoverage(
        tuple((float(a), float(b)) for a, b in pairs),
        tuple((float(a), float(b)) for a, b in logged),
        tuple(float(s) for s in share),
        tuple(names),
    )
