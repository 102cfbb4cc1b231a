"""A reference whose closed loop reaches the region's ends: a pilot log, then a wider reference.

A closed-loop log follows its controller, not its reference. A PID with a weak integral
settles short of each level within the holds the identification needs (measured on a
hardening spring: references over +-0.0197 m, the outputs at the holds' ends 0.7-0.9
times the level, the log within +-0.0135 m: 66 % of the operating range). Longer holds
reach further but leave fewer steps in the same samples, and the order found then drifts.

:func:`widen_reference` keeps the excitation's holds and steps and stretches its levels
instead. From a pilot log of the loop tracking the excitation (the same rig and
controller, a part of the excitation's length), it measures the span the output reached
on each side of the region's middle c (the 1st and 99th percentiles, as
:func:`~nimc_toolbox.design.span_coverage` measures a log) and stretches every sample of
the reference about c by the factor that takes that side's logged end to the region's
end: ``r' = c + (r - c) * (hi - c) / (y99 - c)`` above c, likewise below. A side the
pilot already reached keeps its levels (the factor is never below 1), and the stretched
reference is clipped to ``max_widening`` of the region's span beyond each end, so it
never asks for more than that however sluggish the loop. It measures the outcome, not a
model of the loop: the ends of the holds (a line from level to settled output) gave a
negative slope on a slow third-order chain whose holds end mid-transient.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import DataQualityError, InvalidParameterError
from ._data import IdentificationData
from ._excitation import Excitation
from ._span import PERCENTILES

__all__ = ["MAX_WIDENING", "ReferenceWidening", "widen_reference"]

MAX_WIDENING = 0.25
"""Largest stretch of the reference beyond each end of the region, as a share of its span."""


MIN_ASKED = 0.25
"""A side is judged only if the pilot's reference went this share of the half-span past
the region's middle on it."""


@dataclass(frozen=True, eq=False)
class ReferenceWidening:
    """A widened reference and the pilot's evidence for it.

    Attributes
    ----------
    excitation : Excitation
        The widened reference (``kind="reference"``, the same holds and dither).
    region : tuple of (float, float)
        The region, one pair per channel.
    logged : tuple of (float, float)
        Per channel, the pilot's 1st and 99th percentiles of the output.
    stretch : tuple of (float, float)
        Per channel, the factors below and above the region's middle (>= 1).
    clipped : tuple of float
        Per channel, the share of samples the ``max_widening`` clip changed.
    """

    excitation: Excitation
    region: tuple[tuple[float, float], ...]
    logged: tuple[tuple[float, float], ...]
    stretch: tuple[tuple[float, float], ...]
    clipped: tuple[float, ...]

    def describe(self) -> list[str]:
        """One sentence per channel, from the numbers."""
        return [
            f"{n!r}: the pilot spans [{a:.4g}, {b:.4g}] of [{lo:.4g}, {hi:.4g}]; the "
            f"reference is stretched by {d:.3g} below the middle and {u:.3g} above, "
            f"{c:.0%} of its samples clipped"
            for n, (a, b), (lo, hi), (d, u), c in zip(
                self.excitation.names,
                self.logged,
                self.region,
                self.stretch,
                self.clipped,
                strict=True,
            )
        ]


def _region(value: object) -> np.ndarray:
    """(low, high) pairs of shape (m, 2), finite with low < high."""
    arr = np.asarray(value, dtype=float)
    arr = arr.reshape(1, 2) if arr.shape == (2,) else arr
    if arr.ndim != 2 or arr.shape[1] != 2 or not np.isfinite(arr).all():
        raise InvalidParameterError(f"region must be finite (low, high) pairs, got {value!r}")
    if not (arr[:, 0] < arr[:, 1]).all():
        raise InvalidParameterError(f"region needs low < high in every pair, got {value!r}")
    return arr


def _factor(asked: float, got: float, half: float) -> float:
    """The stretch of one side: asked / got, at least 1.

    1 where the pilot's reference went under :data:`MIN_ASKED` of the half-span past the
    middle on that side, or its output not past the middle (no evidence: a short pilot
    of a slow loop).
    """
    if asked < MIN_ASKED * half or got <= 0.0:
        return 1.0
    return max(1.0, asked / got)


def widen_reference(
    ex: Excitation,
    pilot: IdentificationData,
    region: object,
    *,
    max_widening: float = MAX_WIDENING,
) -> ReferenceWidening:
    """Stretch a reference so its closed loop reaches the region's ends (module docstring).

    Parameters
    ----------
    ex : Excitation
        A ``kind="reference"`` excitation.
    pilot : IdentificationData
        A log of the closed loop tracking ``ex`` (or its first part), sampled as ``ex``:
        sample k of the log at ``ex.t[k]``; one output per reference channel.
    region : (float, float) or sequence of them
        The output region the log must span, one pair per channel.
    max_widening : float, default :data:`MAX_WIDENING`
        The widened reference stays within this share of the region's span beyond each
        end.

    Returns
    -------
    ReferenceWidening

    Raises
    ------
    InvalidParameterError
        For an input excitation, a channel mismatch, a bad region or ``max_widening``, or
        a pilot longer than the excitation.
    DataQualityError
        If the pilot's output goes past the region's middle on neither side (it does
        not follow the reference; ``problem="no_excitation"``).
    """
    if not isinstance(ex, Excitation) or ex.kind != "reference":
        raise InvalidParameterError(
            f"ex must be an Excitation of kind 'reference', got "
            f"{getattr(ex, 'kind', type(ex).__name__)!r}"
        )
    if not isinstance(pilot, IdentificationData):
        raise InvalidParameterError(
            f"pilot must be an IdentificationData, got {type(pilot).__name__}"
        )
    m = ex.signal.shape[1]
    R = _region(region)
    if R.shape[0] != m or pilot.y.shape[1] != m:
        raise InvalidParameterError(
            f"ex has {m} channels, region {R.shape[0]} pairs and the pilot "
            f"{pilot.y.shape[1]} outputs: give one of each per channel"
        )
    if not (isinstance(max_widening, int | float) and math.isfinite(max_widening)):
        raise InvalidParameterError(f"max_widening must be a number >= 0, got {max_widening!r}")
    if max_widening < 0:
        raise InvalidParameterError(f"max_widening must be >= 0, got {max_widening!r}")
    n = pilot.y.shape[0]
    if n > ex.signal.shape[0]:
        raise InvalidParameterError(
            f"the pilot has {n} samples, the excitation {ex.signal.shape[0]}: the pilot "
            "must be a log of (a first part of) this excitation"
        )
    sig = ex.signal.copy()
    stretch, logged, clipped = [], [], []
    for j in range(m):
        lo, hi = R[j]
        mid, span = 0.5 * (lo + hi), hi - lo
        pct = [PERCENTILES[0] / 100, PERCENTILES[1] / 100]
        got = np.quantile(pilot.y[:, j], pct)
        asked = np.quantile(ex.signal[:n, j], pct)
        if not (got[0] < mid or got[1] > mid):
            raise DataQualityError(
                f"the pilot's output {pilot.output_names[j]!r} stays at {got[0]:.4g}: it "
                "does not follow the reference (check the loop)",
                "no_excitation",
            )
        # per side, the loop's shortfall against what its reference asked in the pilot;
        # a side that followed (or overshot) keeps its levels: the map never narrows
        down = _factor(mid - asked[0], mid - got[0], 0.5 * span)
        up = _factor(asked[1] - mid, got[1] - mid, 0.5 * span)
        r = ex.signal[:, j]
        raw = mid + (r - mid) * np.where(r < mid, down, up)
        sig[:, j] = np.clip(raw, lo - max_widening * span, hi + max_widening * span)
        stretch.append((float(down), float(up)))
        logged.append((float(got[0]), float(got[1])))
        clipped.append(float(np.mean(sig[:, j] != raw)))
    wide = dataclasses.replace(ex, signal=sig)
    return ReferenceWidening(wide, tuple(R.tolist()), tuple(logged), tuple(stretch), tuple(clipped))
