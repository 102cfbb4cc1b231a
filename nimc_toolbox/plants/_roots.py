"""Root finding for plants: the Newton searches behind equilibria and the exact inverse.

A plant's steady input (:meth:`~nimc_toolbox.plants.Plant.equilibrium`) and its exact
inverse (:class:`~nimc_toolbox.plants.PlantInverse`) both solve f = 0 for u with
CasADi's Newton from a list of starts (:func:`start_candidates`), keep the first root
inside the plant's ``input_range`` (:class:`RootSearch`), and measure the input's
authority |det df/du| / |det df/dy^(n)| against :data:`SINGULAR_TOLERANCE`. The array
helpers shared by both (:func:`point`, :func:`derivative_columns`, :func:`frozen`) are
here too.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_float_array
from ..exceptions import ShapeError

if TYPE_CHECKING:
    from ._plant import Plant

__all__ = [
    "NEWTON_OPTIONS",
    "ROOT_RTOL",
    "SINGULAR_TOLERANCE",
    "RestSolver",
    "RootSearch",
    "default_start",
    "derivative_columns",
    "frozen",
    "in_range",
    "point",
    "regular_columns",
    "screen",
    "start_candidates",
]

SINGULAR_TOLERANCE = 1e-12
"""df/du counts as singular where |det df/du| / |det df/dy^(n)| < SINGULAR_TOLERANCE**q."""

# CasADi's Newton: failures come back as non-converged or NaN values, which every
# caller checks itself (error_on_fail does not catch NaN iterates); no console noise
NEWTON_OPTIONS: dict[str, Any] = {
    "error_on_fail": False,
    "max_iter": 50,
    "show_eval_warnings": False,
}
ROOT_RTOL = 1e-9  # |f| <= ROOT_RTOL * (1 + max|D| + max|u|) counts as a root


def frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def point(value: ArrayLike, name: str, q: int) -> np.ndarray:
    """One vector of length q (a scalar when q = 1), finite."""
    arr = as_float_array(value, name)
    if arr.shape == () and q == 1:
        arr = arr.reshape(1)
    if arr.shape != (q,):
        raise ShapeError(f"{name} must have shape ({q},), got {arr.shape}")
    return arr


def derivative_columns(plant: Plant, D: ArrayLike) -> tuple[np.ndarray, bool]:
    """Derivative array(s) as CasADi columns (level-major), and whether it was one."""
    D = as_float_array(D, "D")
    q, n = plant.n_outputs, plant.order
    if D.shape == (q, n + 1):
        return D.T.reshape(-1, 1), True
    if D.ndim == 3 and D.shape[1:] == (q, n + 1):
        return D.transpose(0, 2, 1).reshape(D.shape[0], -1).T, False
    raise ShapeError(
        f"D must have shape ({q}, {n + 1}) or (n_samples, {q}, {n + 1}): "
        f"rows are outputs {list(plant.outputs)}, columns the derivatives 0..{n}; got {D.shape}"
    )


def default_start(input_range: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Per input: the middle of its range if finite, else 0 moved into the range."""
    return np.array(
        [
            0.5 * (lo + hi) if math.isfinite(lo) and math.isfinite(hi) else min(max(0.0, lo), hi)
            for lo, hi in input_range
        ]
    )


def start_candidates(
    input_range: tuple[tuple[float, float], ...], first: np.ndarray | None = None
) -> np.ndarray:
    """Newton starts, most preferred first: shape (n_starts, q).

    ``first`` (or the default start), then per input a spread inside its range
    (fractions of a finite range, offsets of 0.1 .. 1000 from a single finite bound,
    ±0.1 .. ±1000 otherwise); for several inputs the product of the first four per
    input, then the remaining ones side by side.
    """
    per = []
    for j, (lo, hi) in enumerate(input_range):
        c = [float(default_start(input_range)[j])]
        if math.isfinite(lo) and math.isfinite(hi):
            c += [lo + (hi - lo) * t for t in (0.25, 0.75, 0.05, 0.95, 0.0, 1.0)]
        elif math.isfinite(lo):
            c += [lo + t for t in (1.0, 0.1, 10.0, 100.0, 1000.0)]
        elif math.isfinite(hi):
            c += [hi - t for t in (1.0, 0.1, 10.0, 100.0, 1000.0)]
        else:
            c += [s * t for t in (1.0, 0.1, 10.0, 100.0, 1000.0) for s in (1.0, -1.0)]
        per.append(list(dict.fromkeys(c)))
    if len(per) == 1:
        rows = [[v] for v in per[0]]
    else:
        rows = [list(r) for r in itertools.product(*(c[:4] for c in per))]
        longest = max(len(c) for c in per)
        rows += [[c[min(k, len(c) - 1)] for c in per] for k in range(4, longest)]
    out = np.array(rows, dtype=float)
    if first is not None:
        out = np.vstack([first[None, :], out])
    return out


def in_range(U: np.ndarray, input_range: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Columns of U (q, m) inside the ranges (with a round-off margin): shape (m,)."""
    lo, hi = np.array(input_range).T
    slack_lo = 1e-10 * (1.0 + np.where(np.isfinite(lo), np.abs(lo), 0.0))
    slack_hi = 1e-10 * (1.0 + np.where(np.isfinite(hi), np.abs(hi), 0.0))
    with np.errstate(invalid="ignore"):
        inside = (U >= (lo - slack_lo)[:, None]) & (U <= (hi + slack_hi)[:, None])
    return inside.all(axis=0)


def screen(f: ca.SX, u: ca.SX, args: list[ca.SX]) -> ca.Function:
    """``args -> (|det df/du|, f)``: where a Newton start is worth trying.

    Starting CasADi's Newton where df/du is singular (u = 0 for an input that enters
    squared) fails slowly (milliseconds per start), so such starts are skipped.
    """
    return ca.Function("screen", args, [ca.fabs(ca.det(ca.jacobian(f, u))), f])


def regular_columns(screened: Sequence[Any]) -> np.ndarray:
    """Columns where the screened |det df/du| is nonzero and everything is finite."""
    det, f = (np.asarray(v) for v in screened)
    det = det.reshape(-1)
    with np.errstate(invalid="ignore"):
        return (det > 0.0) & np.isfinite(det) & np.isfinite(f.reshape(-1, det.size)).all(axis=0)


class RootSearch:
    """Newton from several starts, vectorised over m columns; the first good root wins.

    ``function(u0, *args) -> (u, f, authority)`` and ``screen(u0, *args) ->
    (|det df/du|, f)`` are CasADi Functions; ``columns`` are the per-column arguments
    (arrays with m columns), ``fixed`` the shared ones. A root is good when u is finite,
    |f| is at round-off level, u lies inside ``input_range`` and the authority reaches
    ``threshold``.
    """

    def __init__(
        self,
        function: ca.Function,
        screen: ca.Function,
        columns: list[np.ndarray],
        fixed: list[np.ndarray],
        input_range: tuple[tuple[float, float], ...],
        threshold: float,
    ) -> None:
        self.function, self.screen = function, screen
        self.columns, self.fixed = columns, fixed
        self.input_range, self.threshold = input_range, threshold
        q, m = len(input_range), columns[0].shape[1]
        self.scale = np.max([np.abs(c).max(axis=0) for c in columns], axis=0)
        self.U = np.full((q, m), np.nan)
        self.done = np.zeros(m, dtype=bool)
        self.outside: list[np.ndarray | None] = [None] * m
        self.singular: list[tuple[np.ndarray, float] | None] = [None] * m
        self.best = np.full(m, np.inf)
        self.starts = 0

    def todo(self) -> np.ndarray:
        return np.flatnonzero(~self.done)

    def attempt(self, G: np.ndarray, idx: np.ndarray) -> None:
        """Newton from the columns of G (q, len(idx)) for the columns ``idx``."""
        if idx.size == 0:
            return
        self.starts += 1
        args = [c[:, idx] for c in self.columns]
        keep = regular_columns(self.screen(G, *args, *self.fixed))
        if not keep.any():
            return
        idx, G, args = idx[keep], G[:, keep], [a[:, keep] for a in args]
        us, fs, auth = self.function(G, *args, *self.fixed)
        q = self.U.shape[0]
        us, fs = np.asarray(us).reshape(q, -1), np.asarray(fs).reshape(q, -1)
        auth = np.asarray(auth).ravel()
        with np.errstate(invalid="ignore"):
            size = np.abs(fs).max(axis=0)
            tol = ROOT_RTOL * (1.0 + self.scale[idx] + np.abs(us).max(axis=0))
            root = np.isfinite(us).all(axis=0) & (size <= tol)
            regular = auth >= self.threshold
        inside = in_range(us, self.input_range)
        ok = root & inside & regular
        self.best[idx] = np.minimum(self.best[idx], np.where(np.isfinite(size), size, np.inf))
        for k, i in enumerate(idx):
            if root[k] and not inside[k] and self.outside[i] is None:
                self.outside[i] = us[:, k].copy()
            elif root[k] and inside[k] and not regular[k] and self.singular[i] is None:
                self.singular[i] = (us[:, k].copy(), float(auth[k]))
        self.U[:, idx[ok]] = us[:, ok]
        self.done[idx[ok]] = True

    def report(self, i: int) -> str:
        """What the search found for column i, for an error message."""
        text = f"Newton from {self.starts} start(s)"
        if self.singular[i] is not None:
            u, a = self.singular[i]
            return (
                f"{text} found only roots where the inputs have no authority, e.g. "
                f"u = {u.tolist()} with |det df/du| / |det df/dy^(n)| = {a:.3g} below the "
                f"threshold {self.threshold:g}"
            )
        if self.outside[i] is not None:
            return f"{text} found only roots outside it, e.g. u = {self.outside[i].tolist()}"
        return f"{text} found no root; the smallest |f| reached was {self.best[i]:.3g}"


class RestSolver:
    """Newton on f(y, 0, ..., 0, u) = 0 for u, vectorised over columns of y."""

    def __init__(self, plant: Plant) -> None:
        q, n = plant.n_outputs, plant.order
        d, u, p = plant.derivative_symbols, plant.input_symbol, plant.parameter_symbol
        y = ca.SX.sym("y", q)
        rest = ca.vertcat(y, ca.DM.zeros(q * n))
        f_rest = ca.substitute(plant.residual_expression, ca.vertcat(*d), rest)
        self.problem: str | None = None
        self.threshold = SINGULAR_TOLERANCE**q
        if not ca.depends_on(f_rest, u):
            self.problem = (
                f"at rest (every derivative of the outputs zero) its residual does not "
                f"depend on the inputs {list(plant.inputs)}, so no constant input holds "
                "the outputs"
            )
            return
        ju = ca.jacobian(f_rest, u)
        if ca.sprank(ju) < q:
            self.problem = (
                f"at rest df/du is structurally singular (inputs {list(plant.inputs)}): "
                "not every input acts on the plant at rest, so the steady input is not "
                "determined"
            )
            return
        jtop = ca.substitute(ca.jacobian(plant.residual_expression, d[-1]), ca.vertcat(*d), rest)
        yp = ca.vertcat(y, p)
        g = ca.Function("g", [u, yp], [f_rest])
        measure = ca.Function("authority", [u, yp], [ca.fabs(ca.det(ju)) / ca.fabs(ca.det(jtop))])
        self.solver = ca.rootfinder(f"{plant.casadi_name}_rest", "newton", g, NEWTON_OPTIONS)
        u0m, ypm = ca.MX.sym("u0", q), ca.MX.sym("yp", q + p.numel())
        us = self.solver(u0m, ypm)
        self.function = ca.Function("rest_newton", [u0m, ypm], [us, g(us, ypm), measure(us, ypm)])
        self.screen = screen(f_rest, u, [u, yp])

    def search(
        self,
        Y: np.ndarray,
        p: np.ndarray,
        starts: np.ndarray,
        input_range: tuple[tuple[float, float], ...],
    ) -> RootSearch:
        """Steady inputs for the outputs Y of shape (q, m).

        Each column takes the first start (row of ``starts``) whose root is good (see
        :class:`RootSearch`).
        """
        m = Y.shape[1]
        YP = np.vstack([Y, np.tile(p[:, None], (1, m))])
        found = RootSearch(self.function, self.screen, [YP], [], input_range, self.threshold)
        for s in starts:
            idx = found.todo()
            if idx.size == 0:
                break
            found.attempt(np.tile(s[:, None], (1, idx.size)), idx)
        return found
