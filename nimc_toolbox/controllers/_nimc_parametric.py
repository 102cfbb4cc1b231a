"""The NIMC blocks with their numbers as inputs: one composed step per structure.

:func:`parametric_blocks` takes the blocks of one NIMC after ``reset``
(:class:`~nimc_toolbox.controllers._nimc_symbolic.NIMCBlocks`) apart into

* a *structure key*: each block function's structure (a
  :class:`~nimc_toolbox.filters.NumberedBlock`'s parametric function, one per shape:
  the filter and the feature map; else its
  :func:`~nimc_toolbox.controllers.lift_constants` form, one object per instruction
  sequence without the constants' values), which limits are finite, and the flags
  and sizes of the loop;
* its *numbers* c: each block's constants (in its instruction order), then a, the
  internal model's parameters, the smoother's pole and the limits (rate x dt, low,
  high where finite, channel by channel);
* a maker that, given a symbolic c, returns blocks that call the lifted functions on
  their slices of c and read the scalars from it.

:func:`~nimc_toolbox.controllers._nimc_symbolic.nimc_step_function` composes the step
from those blocks once per key; a run with another filter of the same order, other
gains, another plant parameter in the inverse or other limits finds it and builds
nothing. The lifted blocks perform the same operations on the same values as the
originals, the numbered ones add exact zeros where a constant entry is zero, and the
scalars enter the same operations they entered as constants, so the step's outputs
are the constant form's (``tests/controllers/test_parametric_step.py``
compares them bit for bit).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from ..filters import NumberedBlock
from ._lift import lift_constants
from ._limits import InputLimits, clipped

__all__ = ["BoundFunction", "SymbolicLimits", "parametric_blocks"]

_FUNCTION_FIELDS = (
    "filter_step",
    "features",
    "inverse",
    "model_step",
    "estimator",
    "limited_inverse",
)


class BoundFunction:
    """A lifted block called like the original: its numbers are a slice of c.

    Parameters
    ----------
    lifted : casadi.Function
        The block's :func:`~nimc_toolbox.controllers.lift_constants` function.
    c : casadi.MX
        Its numbers (the slice of the step's c).
    """

    def __init__(self, lifted: ca.Function, c: ca.MX) -> None:
        self.lifted, self.c = lifted, c

    def __call__(self, *args: Any) -> Any:
        return self.lifted(*args, self.c)

    def n_in(self) -> int:
        """Inputs of the original block."""
        return int(self.lifted.n_in()) - 1

    def size1_in(self, i: int) -> int:
        """Rows of input ``i``."""
        return int(self.lifted.size1_in(i))


class SymbolicLimits:
    """:class:`~nimc_toolbox.controllers._limits.InputLimits` with its numbers in c.

    The same operations as :meth:`InputLimits.apply_symbolic
    <nimc_toolbox.controllers._limits.InputLimits.apply_symbolic>`: u_prev -/+ rate dt
    (rate dt one number), then the bounds where finite.

    Parameters
    ----------
    pattern : tuple of (bool, bool, bool)
        Per channel: (rate finite, low finite, high finite).
    c : casadi.MX
        The finite numbers, channel by channel, in that order.
    """

    def __init__(self, pattern: tuple[tuple[bool, bool, bool], ...], c: ca.MX) -> None:
        self.pattern, self.c = pattern, c
        self.active = any(any(p) for p in pattern)

    def apply_symbolic(self, u: ca.MX, u_prev: ca.MX, dt: Any) -> tuple[ca.MX, ca.MX]:
        """(applied, limited) as :meth:`InputLimits.apply_symbolic`."""
        parts, flags, i = [], [], 0
        for j, (rate, low, high) in enumerate(self.pattern):
            lo: Any = None
            hi: Any = None
            if rate:
                lo, hi = u_prev[j] - self.c[i], u_prev[j] + self.c[i]
                i += 1
            if low:
                lo = self.c[i] if lo is None else ca.fmax(self.c[i], lo)
                i += 1
            if high:
                hi = self.c[i] if hi is None else ca.fmin(self.c[i], hi)
                i += 1
            parts.append(clipped(u[j], lo, hi))
            flags.append(parts[-1] != u[j])
        return ca.vertcat(*parts), ca.vertcat(*flags)


def _limit_numbers(limits: InputLimits, dt: float) -> tuple[tuple, list[float]]:
    """(finiteness pattern, numbers) of ``limits`` as :class:`SymbolicLimits` reads them."""
    pattern, numbers = [], []
    for j in range(limits.low.size):
        rate, low, high = (math.isfinite(v[j]) for v in (limits.rate, limits.low, limits.high))
        pattern.append((rate, low, high))
        if rate:
            numbers.append(float(limits.rate[j] * dt))
        if low:
            numbers.append(float(limits.low[j]))
        if high:
            numbers.append(float(limits.high[j]))
    return tuple(pattern), numbers


def parametric_blocks(b: Any) -> tuple[tuple, tuple, np.ndarray, Callable[[ca.MX], Any]] | None:
    """Split NIMC blocks into structure and numbers (see the module docstring).

    Parameters
    ----------
    b : NIMCBlocks
        Blocks without an adaptive law.

    Returns
    -------
    (key, refs, numbers, make) or None
        ``key`` hashable (it names the lifted functions by identity; ``refs`` holds
        them so that those identities stay theirs while the key is kept);
        ``numbers`` of shape (n_numbers,); ``make(c)`` the blocks on a symbolic c of
        that size. None where a block does not lift (an integrator call, an operation
        the rebuild does not know) or a law is present.
    """
    if b.law is not None:
        return None
    lifted: dict[str, Any] = {}
    parts: list[np.ndarray] = []
    sizes: list[int] = []
    for name in _FUNCTION_FIELDS:
        fn = getattr(b, name)
        if fn is None:
            continue
        if isinstance(fn, NumberedBlock):  # a block that keeps its numbers apart
            function, constants = fn.parametric, fn.numbers
        else:
            lf = lift_constants(fn)
            if lf is None:
                return None
            function, constants = lf.function, lf.constants
        lifted[name] = function
        parts.append(constants)
        sizes.append(constants.size)
    pattern, limit_numbers = _limit_numbers(b.limits, b.dt)
    model_p = None if b.model_p is None else np.asarray(b.model_p, dtype=float).ravel()
    scalars = [float(b.a)]
    if b.smoother_pole is not None:
        scalars.append(float(b.smoother_pole))
    tail = [np.asarray(scalars), np.zeros(0) if model_p is None else model_p]
    numbers = np.concatenate([*parts, *tail, np.asarray(limit_numbers, dtype=float)])
    numbers.setflags(write=False)
    flags = dataclasses.replace(
        b,
        **dict.fromkeys(_FUNCTION_FIELDS, None),
        limits=None,
        a=0.0,
        dt=0.0,
        model_p=None,
        inverse_fault="",
        smoother_pole=None,
    )
    key = (
        tuple((name, id(f)) for name, f in lifted.items()),
        tuple(sizes),
        pattern,
        -1 if model_p is None else model_p.size,
        b.smoother_pole is not None,
        flags,
    )
    refs = tuple(lifted.values())

    def make(c: ca.MX) -> Any:
        pos = 0
        bound: dict[str, Any] = {}
        for (name, fn), size in zip(lifted.items(), sizes, strict=True):
            bound[name] = BoundFunction(fn, c[pos : pos + size])
            pos += size
        a = c[pos]
        pos += 1
        pole = None
        if b.smoother_pole is not None:
            pole = c[pos]
            pos += 1
        mp = None
        if model_p is not None:
            mp = c[pos : pos + model_p.size]
            pos += model_p.size
        limits = SymbolicLimits(pattern, c[pos:])
        return dataclasses.replace(b, **bound, limits=limits, a=a, model_p=mp, smoother_pole=pole)

    return key, refs, numbers, make
