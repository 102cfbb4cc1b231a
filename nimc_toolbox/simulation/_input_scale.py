"""The scale of a plant's inputs, against which a run's input can be called a runaway.

An input that grows without bound while the plant's output stays in its region (an
input through ``tanh`` or a saturation, a learned inverse that keeps pushing where the
plant has no gain) is not a working loop, yet no output measure sees it. The verdict
compares |u| with :data:`~nimc_toolbox.simulation._verdict.INPUT_RUNAWAY` times this
scale, per input:

* the span of the plant's ``input_range`` where both ends are finite;
* else the inputs that hold the outputs at rest over the operating range (the
  equilibria at its low end, middle and high end): the largest of their magnitudes and
  their spread;
* None (no check) where neither exists: no operating range given, or no equilibrium
  found.
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np

__all__ = ["input_scale"]

_CACHE: weakref.WeakKeyDictionary[Any, list[float] | None] = weakref.WeakKeyDictionary()
"""Plant -> its scale: every run of a tuner or a sweep cell simulates the same plant
object (a plant's values never change: ``with_parameters`` makes a new one), and the
equilibria cost ~1.5 ms a call."""


def input_scale(plant: Any) -> list[float] | None:
    """Per input, the size of the inputs the plant is operated with (module docstring).

    Parameters
    ----------
    plant : Plant
        Any plant with ``input_range``, ``operating_range`` (and
        ``operating_range_given``) and ``equilibrium(y)``.

    Returns
    -------
    list of float of length p, or None
        Positive scales, or None where one input has none.
    """
    try:
        if plant in _CACHE:
            scale = _CACHE[plant]
            return None if scale is None else list(scale)
    except TypeError:  # not weakly referenceable: compute every time
        return _input_scale(plant)
    scale = _CACHE[plant] = _input_scale(plant)
    return None if scale is None else list(scale)


def _input_scale(plant: Any) -> list[float] | None:
    ranges = np.asarray(plant.input_range, dtype=float).reshape(-1, 2)
    spans = ranges[:, 1] - ranges[:, 0]
    scale = [float(s) if math.isfinite(s) and s > 0 else math.nan for s in spans]
    if all(math.isfinite(s) for s in scale):
        return scale
    if not getattr(plant, "operating_range_given", False):
        return None
    op = np.asarray(plant.operating_range, dtype=float).reshape(-1, 2)
    held = []
    for y in (op[:, 0], op.mean(axis=1), op[:, 1]):
        try:
            held.append(np.asarray(plant.equilibrium(y).u, dtype=float).reshape(-1))
        except Exception:  # no equilibrium there (e.g. no authority): that point says nothing
            continue
    if not held:
        return None
    u_eq = np.vstack(held)
    size = np.maximum(np.abs(u_eq).max(axis=0), np.ptp(u_eq, axis=0))
    out = [s if math.isfinite(s) else float(e) for s, e in zip(scale, size, strict=True)]
    if not all(math.isfinite(s) and s > 0 for s in out):
        return None
    return out
