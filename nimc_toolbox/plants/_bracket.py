"""The single-input exact inverse as a bracketed, safeguarded search in straight-line SX.

For a plant with one input whose residual is not affine in u and whose ``input_range``
is finite on both sides, f(y, ..., y^(n), u) = 0 is a scalar equation on a known
interval [lo, hi]. :class:`~nimc_toolbox.plants.PlantInverse` solved it, like every
non-affine inverse, with CasADi's Newton from a list of starts; where the demand is out
of the input's reach (a saturation asked for more than tanh gives, a heater asked to
cool) every start fails, and the search cost ~22 ms a call (measured on a tanh stage).

:func:`bracket_inverse` decides the same question in a fixed number of operations:

1. f at ``BRACKET_CELLS + 1`` equally spaced inputs from lo to hi (the ends included);
2. no sign change and no grid value at the root tolerance: **out of reach** (status 0;
   the caller raises :class:`~nimc_toolbox.exceptions.NotInvertibleError`, and the NIMC
   saturates at the limit corner nearest to the demand, as after the multi-start search);
3. exactly one sign change: the root inside that cell by ``BRACKET_ITERATIONS``
   safeguarded Newton steps (a Newton step that leaves the current bracket, or is not
   finite, is replaced by bisection; the bracket shrinks by the sign of f every step;
   the iteration freezes once |f| <= 1e-12 or the step is below 1e-12, CasADi's
   root-finder's defaults), accepted by the root search's test
   |f| <= ROOT_RTOL (1 + max|d| + |u|) (status 1);
4. anything else (several sign changes, so several roots and a branch to choose; a grid
   value that is not finite; a root touched but not crossed; no convergence): status 2,
   **undecided**, and the caller runs the multi-start search as before.

A monotone residual (an input through tanh, sqrt, an odd power, any strictly monotone
actuator) has at most one root, which the multi-start search and the bracket both find
(to the solver tolerance); the bracket also finds it where Newton from every start
failed (a far root behind a flat tanh). What the bracket cannot see is a pair of roots
inside one cell of the grid (f dips below zero and back between two grid points).

The function is SX with no root-finder inside, so the compiled engines and the C export
evaluate the same expression as the Python path.
"""

from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ._inverse_newton import AGREEMENT_RTOL
from ._roots import ROOT_RTOL
from ._unrolled_newton import ABSTOL_STEP

if TYPE_CHECKING:
    from ._plant import Plant

__all__ = [
    "BRACKET_CELLS",
    "BRACKET_ITERATIONS",
    "OUT_OF_REACH",
    "ROOT_FOUND",
    "UNDECIDED",
    "BracketSolver",
    "bracket_check",
    "bracket_inverse",
    "bracketable",
]

BRACKET_CELLS = 16
"""Cells of the sign scan over [lo, hi] (BRACKET_CELLS + 1 residual evaluations)."""

BRACKET_ITERATIONS = 60
"""Safeguarded Newton steps inside the bracketing cell. Bisection alone halves the cell
(1/16 of the range) every step, which reaches 2^-64 of the range, round-off for any
double, within 60 steps; Newton steps inside the bracket converge in a handful."""

OUT_OF_REACH, ROOT_FOUND, UNDECIDED = 0, 1, 2
"""The status output: no input in range gives the demand / the root / ask the search."""


def bracketable(plant: Plant) -> bool:
    """Whether :func:`bracket_inverse` applies: one input, a finite ``input_range``.

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    bool
    """
    if plant.n_outputs != 1:
        return False
    lo, hi = plant.input_range[0]
    return math.isfinite(lo) and math.isfinite(hi) and lo < hi


def _count(flags: list) -> ca.SX:
    total = ca.SX(0)
    for flag in flags:
        total = total + flag
    return total


def bracket_inverse(
    plant: Plant, cells: int = BRACKET_CELLS, iterations: int = BRACKET_ITERATIONS
) -> ca.Function:
    """The bracketed inverse ``(d, p) -> (u, authority, status)`` (module docstring).

    Parameters
    ----------
    plant : Plant
        One input, residual not affine in u, ``input_range`` finite (:func:`bracketable`).
    cells : int, default :data:`BRACKET_CELLS`
    iterations : int, default ``BRACKET_ITERATIONS``

    Returns
    -------
    casadi.Function
        d of shape (n + 1,) (y, y', ..., y^(n)), p the parameters; u (1,), the authority
        |df/du| / |df/dy^(n)| at u, and the status :data:`ROOT_FOUND` (u the root),
        :data:`OUT_OF_REACH` (u the end of the range with the smaller |f|) or
        :data:`UNDECIDED` (u NaN).

    Raises
    ------
    ValueError
        If the plant is not :func:`bracketable`.
    """
    if not bracketable(plant):
        raise ValueError(f"{plant.name}: the bracketed inverse needs one input and a finite range")
    n = plant.order
    lo, hi = (float(b) for b in plant.input_range[0])
    d = ca.SX.sym("d", n + 1)
    p = ca.SX.sym("p", plant.parameter_symbol.numel())
    us = ca.SX.sym("u")
    f_s = plant.residual_function(d, us, p)
    df_s = ca.jacobian(f_s, us)
    f_and_df = ca.Function("f_df", [us, d, p], [f_s, df_s])
    scale = 1.0 + ca.mmax(ca.fabs(d))

    width = (hi - lo) / cells
    grid = [lo + width * k for k in range(cells)] + [hi]
    fk = [f_and_df(u_k, d, p)[0] for u_k in grid]
    finite = ca.SX(1)
    for f in fk:
        finite = ca.logic_and(finite, ca.fabs(f) < ca.inf)
    pos = [f > 0 for f in fk]
    change = [ca.ne(pos[k], pos[k + 1]) for k in range(cells)]
    changes = _count(change)
    touched = ca.SX(0)  # a grid value at the root tolerance: a root touched, maybe not crossed
    for u_k, f in zip(grid, fk, strict=True):
        touched = ca.logic_or(touched, ca.fabs(f) <= ROOT_RTOL * (scale + abs(u_k)))

    # the one bracketing cell (the sums pick it where exactly one change)
    a, b, fa = ca.SX(0), ca.SX(0), ca.SX(0)
    for k in range(cells):
        a = a + ca.if_else(change[k], grid[k], 0)
        b = b + ca.if_else(change[k], grid[k + 1], 0)
        fa = fa + ca.if_else(change[k], fk[k], 0)
    a_pos = fa > 0
    x = 0.5 * (a + b)
    done = ca.SX(0)
    for _ in range(iterations):
        fx, dfx = f_and_df(x, d, p)
        same = ca.eq(fx > 0, a_pos)  # the root lies in [x, b]
        a = ca.if_else(same, x, a)
        b = ca.if_else(same, b, x)
        newton = x - fx / dfx
        inside = ca.logic_and(newton > a, newton < b)  # False for NaN
        nxt = ca.if_else(inside, newton, 0.5 * (a + b))
        done = ca.logic_or(done, ca.fabs(nxt - x) <= ABSTOL_STEP)
        x = ca.if_else(done, x, nxt)
    fx, dfx = f_and_df(x, d, p)
    root = ca.logic_and(ca.fabs(fx) <= ROOT_RTOL * (scale + ca.fabs(x)), ca.fabs(x) < ca.inf)
    found = ca.logic_and(ca.logic_and(finite, changes == 1), root)
    reach = ca.logic_and(ca.logic_and(finite, changes == 0), ca.logic_not(touched))
    status = ca.if_else(found, ROOT_FOUND, ca.if_else(reach, OUT_OF_REACH, UNDECIDED))
    nearer = ca.if_else(ca.fabs(fk[0]) <= ca.fabs(fk[-1]), lo, hi)
    u = ca.if_else(found, x, ca.if_else(reach, nearer, math.nan))
    jtop = ca.jacobian(f_s, d[n])
    authority = ca.Function("authority", [us, d, p], [ca.fabs(df_s) / ca.fabs(jtop)])
    return ca.Function(
        f"{plant.casadi_name}_phi_bracket",
        [d, p],
        [u, authority(u, d, p), status],
        ["d", "p"],
        ["u", "authority", "status"],
    )


_BUILT: dict[tuple, tuple] = {}
"""Bracketed inverses already built, by (id of the plant's residual function, range,
cells, iterations); the residual function is kept with its entry so its id stays its own
(a plant and its ``with_parameters`` copies share one)."""


def _shared(plant: Plant) -> ca.Function:
    """:func:`bracket_inverse` of ``plant``, built once per residual function and range."""
    res = plant.residual_function
    key = (id(res), tuple(plant.input_range[0]), BRACKET_CELLS, BRACKET_ITERATIONS)
    hit = _BUILT.get(key)
    if hit is not None and hit[0] is res:
        return hit[1]
    fn = bracket_inverse(plant)
    if len(_BUILT) >= 64:
        _BUILT.pop(next(iter(_BUILT)))
    _BUILT[key] = (res, fn)
    return fn


class BracketSolver:
    """:func:`bracket_inverse` of a plant, called through CasADi's buffer interface.

    A plain call of a CasADi Function from Python converts every argument and result
    (~100 µs for this one on a loaded 2-core machine); the buffer call writes into
    preallocated arrays (~15 µs). Built on first use; copies and pickles rebuild their
    own buffer (the function itself is shared).

    Parameters
    ----------
    plant : Plant
        :func:`bracketable`, residual not affine in u.
    """

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.cells = BRACKET_CELLS
        self._function: ca.Function | None = None
        self._call: tuple | None = None

    @property
    def function(self) -> ca.Function:
        """``(d, p) -> (u, authority, status)`` (:func:`bracket_inverse`)."""
        if self._function is None:
            self._function = _shared(self.plant)
        return self._function

    def __call__(self, d: np.ndarray, p: np.ndarray) -> tuple[float, float, int]:
        """(u, authority, status) at one point.

        Parameters
        ----------
        d : numpy.ndarray of shape (n + 1,)
            (y, y', ..., y^(n)).
        p : numpy.ndarray
            The plant's parameter vector.

        Returns
        -------
        (float, float, int)
        """
        if self._call is None:
            buffer, trigger = self.function.buffer()
            d_in, p_in, out = np.zeros(d.size), np.zeros(p.size), np.zeros(3)
            buffer.set_arg(0, memoryview(d_in))
            buffer.set_arg(1, memoryview(p_in))
            for k in range(3):
                buffer.set_res(k, memoryview(out[k : k + 1]))
            self._call = (buffer, trigger, d_in, p_in, out)
        _, trigger, d_in, p_in, out = self._call
        d_in[:] = d
        p_in[:] = p
        trigger()
        return float(out[0]), float(out[1]), int(out[2])

    def batch(self, cols: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, ...]:
        """(u, authority, status) for m points at once.

        Parameters
        ----------
        cols : numpy.ndarray of shape (n + 1, m)
            The points as columns.
        p : numpy.ndarray
            The plant's parameter vector.

        Returns
        -------
        (u, authority, status) : numpy.ndarray of shape (m,) each (status as int)
        """
        m = cols.shape[1]
        u, a, s = self.function.map(m)(cols, p)
        return (
            np.asarray(u, dtype=float).ravel(),
            np.asarray(a, dtype=float).ravel(),
            np.asarray(s, dtype=float).ravel().astype(int),
        )

    def __getstate__(self) -> dict:
        return {"plant": self.plant, "cells": self.cells, "_function": None, "_call": None}

    def __deepcopy__(self, memo: dict) -> BracketSolver:
        other = BracketSolver(copy.deepcopy(self.plant, memo))
        other.cells = self.cells
        if self._function is not None:  # immutable: shared; the buffer is its own
            other.share(self._function)
        return other

    def share(self, function: ca.Function) -> None:
        """Use ``function`` (another solver's, of the same plant) instead of building it."""
        self._function = function


def bracket_check(
    inverse: Any,
    signals: dict[str, np.ndarray],
    last: int,
    cause: str,
    scale: float,
    lost_signal: np.ndarray | None,
) -> str | None:
    """Why a compiled run on the bracketed inverse is not the Python path's run.

    The compiled step and the Python path evaluate the same expression, with no state
    carried between samples, so they take the same roots wherever the scan decided;
    where it is undecided the Python path runs its multi-start search, which the
    compiled step does not have. The run's samples are evaluated again as one batch.

    Parameters
    ----------
    inverse : PlantInverse
        The inverse (its ``bracket`` set).
    signals : dict
        The run's signals (``features`` (m, 1, n + 1), ``u_command`` (m, 1)).
    last : int
        The last sample the run kept.
    cause : str
        Why it stopped ("" if it did not).
    scale : float
        The exact inverse's scale (``u_command`` is scale times the root).
    lost_signal : numpy.ndarray or None
        The step's ``inverse_lost`` (1 where it saturated instead).

    Returns
    -------
    str or None
        None where every sample was decided and the roots agree to
        :data:`~nimc_toolbox.plants.AGREEMENT_RTOL`; else the reason (the run is then
        replayed on the Python path).
    """
    if cause.startswith("NotInvertibleError"):  # the replay names the point and why
        return f"the bracketed inverse found no input at sample {last + 1}"
    if last == 0:
        return None
    D = np.asarray(signals["features"], dtype=float)[:last]
    cols = D.transpose(0, 2, 1).reshape(last, -1).T
    U, _, S = inverse.bracket.batch(cols, inverse.plant.p)
    undecided = np.flatnonzero(S == UNDECIDED)
    if undecided.size:
        return f"the bracketed inverse's scan was undecided at sample {undecided[0] + 1}"
    command = np.asarray(signals["u_command"], dtype=float)[:last, 0] / scale
    lost = (
        np.zeros(last, dtype=bool)
        if lost_signal is None
        else np.asarray(lost_signal)[:last].ravel() != 0
    )
    found = (S == ROOT_FOUND) & ~lost
    with np.errstate(invalid="ignore"):
        off = ~(np.abs(command - U) <= AGREEMENT_RTOL * (1.0 + np.abs(U)))
    bad = np.flatnonzero(found & off)
    if bad.size:
        return f"the compiled bracketed inverse left the Python path's root at sample {bad[0] + 1}"
    inverse.last_root = U[found][-1:] if found.any() else inverse.last_root
    return None
