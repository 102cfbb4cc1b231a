"""Keep the real-time iteration's linearisation point off a flat or kinked input bound.

The real-time iteration (``solver="sqp-rti"``) takes one QP step linearised at the
warm start, the previous plan shifted by one sample. When a planned input sits on a
bound (the QP's active set puts it there exactly) and the model's input passes through
a saturation at that bound (``fmin(fmax(u, 0), 2)``) or a square (``k u**2`` at
``u = 0``), the model's sensitivity to that input at the warm start is zero (CasADi
differentiates ``fmin``/``fmax`` to 0 beyond the corner and 1/2 on it): the QP sees the
input as having no effect, the move penalty holds it where it is, and the iteration
never leaves the bound. The input disturbance estimate makes this the rule under noise:
the model sees U + d̂, so any d̂ > 0 puts an input at the upper bound of
``fmin(u, 2)`` on the flat side (measured on a dosing plant: u = 2 on every sample from
sensor noise of sd 1e-9, the output left its region at 6.1 min; noise-free the corner's
slope 1/2 started the run bang-bang, u = 2, 0, 2).

:class:`FlatInputGuard` checks, before the solve, each input of the warm start's first
move that sits on a bound: it compares the model's one-sample sensitivity to that input
(the Jacobian of the next state, the column's 2-norm) at the bound with the sensitivity
a step inside, the step growing from :data:`STEP_OFF_FRACTIONS` of the input span
until the sensitivity inside is nonzero. When the one at the bound is below
:data:`FLAT_RATIO` times the one inside, every planned input on that bound is moved
inside by that step: the QP is then linearised where the input has an effect. A smooth
model (an input that enters linearly, like every plant of the dissertation) has a ratio
of 1 to within the step times its curvature, so its warm start, and its run, are left
exactly as they were.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ...plants import Plant, make_stepper
from .._limits import InputLimits

__all__ = ["BOUND_TOLERANCE", "FLAT_RATIO", "STEP_OFF_FRACTIONS", "FlatInputGuard"]

FLAT_RATIO = 0.9
"""An input whose sensitivity at a bound is below this times the one a step inside is flat there."""

STEP_OFF_FRACTIONS = (1e-3, 4e-3, 1.6e-2, 6.4e-2, 0.256)
"""The steps inside tried, as fractions of the input's span (high - low), smallest first."""

BOUND_TOLERANCE = 1e-9
"""A planned input within this times (1 + |bound|) of a bound sits on it."""


class FlatInputGuard:
    """Moves a warm start's inputs off bounds where the model is flat in them (module doc).

    Parameters
    ----------
    model : Plant
        The prediction model.
    dt : float
        The sample interval (the sensitivity is that of one ZOH step over dt).
    limits : InputLimits
        The bounds of the planned inputs.
    """

    def __init__(self, model: Plant, dt: float, limits: InputLimits) -> None:
        self.model, self.dt = model, dt
        self.low = np.asarray(limits.low, dtype=float)
        self.high = np.asarray(limits.high, dtype=float)
        span = self.high - self.low
        self.span = np.where(np.isfinite(span), span, np.maximum(1.0, np.abs(self.low)))
        self.span = np.where(np.isfinite(self.span), self.span, np.maximum(1.0, np.abs(self.high)))
        self.active = bool(np.any(np.isfinite(self.low) | np.isfinite(self.high)))
        self._jac: Any = None

    def _sensitivity(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Column 2-norms of d x_{k+1} / d u at (x, u), shape (q,)."""
        if self._jac is None:
            stepper = make_stepper(self.model, self.dt, "rk").step_function
            xs = ca.SX.sym("x", stepper.size1_in(0))
            us = ca.SX.sym("u", stepper.size1_in(1))
            nxt = stepper(xs, us, ca.DM(self.model.parameter_vector))
            self._jac = ca.Function("nmpc_input_sensitivity", [xs, us], [ca.jacobian(nxt, us)])
        G = np.asarray(self._jac(x, u), dtype=float)
        return np.sqrt(np.sum(G * G, axis=0))

    def step_off(
        self,
        x: np.ndarray,
        guess: tuple[np.ndarray, np.ndarray],
        disturbance: np.ndarray | None = None,
    ) -> tuple[tuple[np.ndarray, np.ndarray], int]:
        """The warm start with its flat bound inputs moved inside, and how many inputs moved.

        Parameters
        ----------
        x : numpy.ndarray of shape (n_states,)
            The plan's start state (the warm start's node 0).
        guess : (numpy.ndarray of shape (N + 1, n_states), numpy.ndarray of shape (N, q))
            The warm start (states, inputs); not modified.
        disturbance : numpy.ndarray of shape (q,), optional
            Added to the inputs inside the model (the NMPC's input disturbance estimate).

        Returns
        -------
        guess : tuple
            The same object when nothing moved, else (states, a new input array).
        moved : int
            The number of inputs moved off a bound.
        """
        if not self.active:
            return guess, 0
        u = guess[1]
        u0 = u[0]
        tol = BOUND_TOLERANCE * (1.0 + np.abs(u0))
        at_low = np.isfinite(self.low) & (u0 <= self.low + tol)
        at_high = np.isfinite(self.high) & (u0 >= self.high - tol)
        if not (at_low.any() or at_high.any()):
            return guess, 0
        d = np.zeros(u0.size) if disturbance is None else np.asarray(disturbance, dtype=float)
        g_bound = self._sensitivity(x, u0 + d)
        new_u = None
        moved = 0
        for i in np.flatnonzero(at_low | at_high):
            bound, inward = (self.low[i], 1.0) if at_low[i] else (self.high[i], -1.0)
            for fraction in STEP_OFF_FRACTIONS:
                delta = fraction * self.span[i]
                trial = u0 + d
                trial[i] = bound + inward * delta + d[i]
                g_inside = self._sensitivity(x, trial)[i]
                if g_inside > 0.0:
                    break
            else:
                continue  # flat all the way in: moving would not help
            if not g_bound[i] < FLAT_RATIO * g_inside:
                continue
            if new_u is None:
                new_u = u.copy()
            col = new_u[:, i]
            on = np.abs(col - bound) <= BOUND_TOLERANCE * (1.0 + abs(bound))
            col[on] = bound + inward * delta
            moved += 1
        if new_u is None:
            return guess, 0
        return (guess[0], new_u), moved
