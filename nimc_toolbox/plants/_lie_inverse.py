"""The input-output inverse of a state-space plant: u from the state and y^(r).

:class:`LieInverse` solves y^(r) = phi_r(x, u) = w for u, with phi_r the Lie-derivative
chain of :mod:`._lie` built by :class:`~nimc_toolbox.plants.StateSpacePlant`: in closed
form for an input-affine plant, by CasADi's Newton otherwise.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import NotInvertibleError
from ._pyfunc import python_function

__all__ = ["LieInverse", "input_starts"]

_NEWTON = {"error_on_fail": False, "max_iter": 100, "show_eval_warnings": False}
_ROOT_RTOL = 1e-9


def input_starts(input_range: tuple[tuple[float, float], ...]) -> list[np.ndarray]:
    """Input starts for Newton, most preferred first (the middle of a finite range)."""
    cols = []
    for lo, hi in input_range:
        if math.isfinite(lo) and math.isfinite(hi):
            c = [lo + (hi - lo) * t for t in (0.5, 0.25, 0.75, 0.05, 0.95)]
        elif math.isfinite(lo):
            c = [lo + t for t in (1.0, 0.1, 10.0, 100.0)]
        elif math.isfinite(hi):
            c = [hi - t for t in (1.0, 0.1, 10.0, 100.0)]
        else:
            c = [0.0, 1.0, -1.0, 10.0, -10.0]
        cols.append(c)
    m = max(len(c) for c in cols)
    return [np.array([c[min(k, len(c) - 1)] for c in cols]) for k in range(m)]


class LieInverse:
    """u = phi(x, w): the input that gives y^(r) = w at state x (Lie derivatives).

    For an input-affine plant phi = B(x)^-1 (w - L_f^r h(x)) with B the decoupling
    matrix (closed form); otherwise CasADi's Newton on phi_r(x, u) = w started from the
    last solution, then the equilibrium input, then a spread inside ``input_range``.

    Parameters
    ----------
    plant : StateSpacePlant

    Attributes
    ----------
    affine : bool
    function : casadi.Function
        ``(x, w, p) -> (u, authority)`` with authority = |det B| (the affine form; the
        root-finding one starts from the middle of the input range).
    threshold : float
        Authority below which a call raises NotInvertibleError (default 0: only a
        singular matrix; :class:`~nimc_toolbox.controllers.ExactInverse` sets it
        relative to the authority over the operating range).
    """

    def __init__(self, plant: Any) -> None:
        self.plant = plant
        x, u, p = plant.state_symbol, plant.input_symbol, plant.parameter_symbol
        q = plant.n_outputs
        top = plant.top_expression
        B = ca.jacobian(top, u)
        self.affine = not ca.depends_on(B, u)
        self.threshold = 0.0
        w = ca.SX.sym("w", q)
        if self.affine:
            zero = ca.DM.zeros(q)
            B0 = ca.substitute(B, u, zero)
            a0 = ca.substitute(top, u, zero)
            sol = (w - a0) / B0 if q == 1 else ca.solve(B0, w - a0)
            self.function = ca.Function(
                f"{plant.casadi_name}_lie_inverse",
                [x, w, p],
                [ca.densify(sol), ca.fabs(ca.det(B0))],
                ["x", "w", "p"],
                ["u", "authority"],
            )
            self._fast = python_function(self.function)
        else:
            g = ca.Function("g", [u, ca.vertcat(x, w, p)], [top - w])
            self._solver = ca.rootfinder(f"{plant.casadi_name}_lie_newton", "newton", g, _NEWTON)
            self._g = g
            self._auth = ca.Function("auth", [x, u, p], [ca.fabs(ca.det(B))])
            start = ca.DM(input_starts(plant.input_range)[0])
            us = self._solver(start, ca.vertcat(x, w, p))
            self.function = ca.Function(
                f"{plant.casadi_name}_lie_inverse",
                [x, w, p],
                [us, ca.fabs(ca.det(ca.substitute(B, u, us)))],
                ["x", "w", "p"],
                ["u", "authority"],
            )
            self._fast = None
            self._last: np.ndarray | None = None
        self._p = plant.p.tolist()

    def derivatives(self, x: ArrayLike) -> np.ndarray:
        """The output derivatives (y, y', ..., y^(r-1)) a state implies.

        Parameters
        ----------
        x : array_like of shape (n,)

        Returns
        -------
        numpy.ndarray of shape (q, r)
        """
        plant = self.plant
        xi = np.asarray(plant.derivative_function(np.asarray(x, dtype=float), plant.p)).ravel()
        return xi.reshape(plant.order, plant.n_outputs).T

    def __call__(self, x: ArrayLike, w: ArrayLike) -> np.ndarray:
        """The input u that gives y^(r) = w at state x.

        Parameters
        ----------
        x : array_like of shape (n,)
        w : array_like of shape (q,)
            The commanded highest derivative y^(r).

        Returns
        -------
        numpy.ndarray of shape (q,)

        Raises
        ------
        NotInvertibleError
            Where |det B(x)| is below :attr:`threshold`, u is not finite, or (root
            solve) no input inside ``input_range`` gives w.
        """
        plant = self.plant
        x = np.asarray(x, dtype=float).reshape(plant.n_states)
        w = np.asarray(w, dtype=float).reshape(plant.n_outputs)
        if self.affine:
            u, (auth,) = self._fast(x.tolist(), w.tolist(), self._p)
            u = np.array(u)
        else:
            u, auth = self._solve(x, w)
        if not (auth > self.threshold and np.all(np.isfinite(u))):
            raise NotInvertibleError(
                f"{plant.name}: no finite input gives y^({plant.order}) = {w.tolist()} at "
                f"x = {x.tolist()}: |det d y^({plant.order})/du| = {auth:.3g} (threshold "
                f"{self.threshold:.3g}), u = {np.asarray(u).tolist()}"
            )
        return u

    def _solve(self, x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, float]:
        plant = self.plant
        arg = np.concatenate([x, w, plant.p])
        lo, hi = np.array(plant.input_range).T
        starts = [] if self._last is None else [self._last]
        starts += input_starts(plant.input_range)
        for s in starts:
            u = np.asarray(self._solver(s, arg)).ravel()
            if not np.all(np.isfinite(u)):
                continue
            res = float(np.abs(np.asarray(self._g(u, arg))).max())
            if res > _ROOT_RTOL * (1.0 + float(np.abs(w).max()) + float(np.abs(u).max())):
                continue
            if np.any(u < lo - 1e-10) or np.any(u > hi + 1e-10):
                continue
            self._last = u
            return u, float(self._auth(x, u, plant.p))
        return np.full(plant.n_outputs, np.nan), 0.0

    def __repr__(self) -> str:
        return f"LieInverse({self.plant.name!r}, relative_degree={self.plant.order})"
