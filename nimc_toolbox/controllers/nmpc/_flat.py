"""Keep the real-time iteration's linearisation point off a flat or kinked input bound.

Before that, every planned input where the model's sensitivity is not finite is moved to
where it is (:meth:`FlatInputGuard.step_off`, first step): an input through
``sqrt(fmax(u, 0))`` has d/du = inf at u = 0 and inf * 0 = NaN below it, so a warm start
there (the cold start from P = 0; a plan that cools while the input-disturbance estimate
d̂ < 0 puts the model's input P + d̂ below 0) gave the QP NaN data, CasADi's sqpmethod
answered "Non_Regular_Sensitivities" and the input stayed where it was (measured on a
second-order heater in hours: 200 failed solves of 200 from P = 0, MSE 2.4e3 against
IPOPT's 0.545; on its drifted twin, g = 8 for the model's 10, every sample that asked
to cool).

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
a step inside (:data:`STEP_OFF_FRACTIONS` of the input span: the smallest whose
sensitivity is nonzero and no longer growing, else the largest nonzero one). When the
one at the bound is below :data:`FLAT_RATIO` times the one inside, every planned input
on that bound is moved inside by that step: the QP is then linearised where the input
has an effect, and :func:`guarded_solve` iterates the SQP :data:`FLAT_ITERATIONS` times
more (each again off a flat bound), because a linearisation near a square's flat bottom
is poor (on a u**2 heater from rest the iterations reach IPOPT's first move to 1e-6;
one QP commanded 0.92 for its 0.75). A smooth
model (an input that enters linearly, like every plant of the dissertation) has a ratio
of 1 to within the step times its curvature, so its warm start, and its run, are left
exactly as they were.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from ...plants import Plant, make_stepper
from .._limits import InputLimits
from ._problem import OCPSolution, TrackingOCP

__all__ = [
    "BOUND_TOLERANCE",
    "FLAT_ITERATIONS",
    "FLAT_RATIO",
    "STEP_OFF_FRACTIONS",
    "FlatInputGuard",
    "guarded_disturbance",
    "guarded_solve",
]

FLAT_RATIO = 0.9
"""An input whose sensitivity at a bound is below this times the one a step inside is flat there."""

STEP_OFF_FRACTIONS = (1e-3, 4e-3, 1.6e-2, 6.4e-2, 0.256)
"""The steps inside tried, as fractions of the input's span (high - low), smallest first."""

FLAT_ITERATIONS = 4
"""Further SQP iterations (each again off a flat bound) after a real-time iteration whose
warm start was moved: a linearisation near a square's flat bottom is poor, and one QP
from it overshoots (on a u**2 heater from rest, 1.4 where 0.9 was needed)."""

DISTURBANCE_HALVINGS = 12
"""At most this many halvings of an input disturbance estimate that would make the model flat."""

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
        self._mapped: dict[int, Any] = {}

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

    def _slopes(self, x: np.ndarray, U: np.ndarray) -> np.ndarray:
        """:meth:`_sensitivity` at (x, U[j]) for every row j of U (N, q): shape (N, q).

        One call of the step's input Jacobian mapped over the rows (expanded to SX).
        """
        if self._jac is None:
            self._sensitivity(x, U[0])
        m = U.shape[0]
        mapped = self._mapped.get(m)
        if mapped is None:
            mapped = self._mapped[m] = self._jac.map(m).expand()
        G = np.asarray(mapped(x, U.T), dtype=float)  # (n_states, q m)
        return np.sqrt(np.sum(G * G, axis=0)).reshape(m, U.shape[1])

    def _inside(
        self, x: np.ndarray, v: np.ndarray, i: int, corner: float, inward: float
    ) -> tuple[float, float] | None:
        """(step, sensitivity there) for input i, or None when it is zero at every step.

        The smallest step whose sensitivity is nonzero and at least :data:`FLAT_RATIO`
        times the next step's (it has stopped growing: a saturation's corner is behind
        it), else the largest step with a nonzero one (a square's slope grows with the
        step, and the one-step linearisation from a point near its flat bottom
        overshoots: from 0.1 % of the span it commanded 4.8 where 0.9 was needed).
        """
        steps = [f * self.span[i] for f in STEP_OFF_FRACTIONS]
        g = []
        for delta in steps:
            trial = v.copy()
            trial[i] = corner + inward * delta
            g.append(float(self._sensitivity(x, trial)[i]))
        nonzero = [j for j in range(len(g)) if g[j] > 0.0]
        if not nonzero:
            return None
        for j in nonzero[:-1]:
            if g[j] >= FLAT_RATIO * g[j + 1]:
                return steps[j], g[j]
        return steps[nonzero[-1]], g[nonzero[-1]]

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
        guess, fixed = self._finite(x, guess, disturbance)
        u = guess[1]
        u0 = u[0]
        tol = BOUND_TOLERANCE * (1.0 + np.abs(u0))
        at_low = np.isfinite(self.low) & (u0 <= self.low + tol)
        at_high = np.isfinite(self.high) & (u0 >= self.high - tol)
        if not (at_low.any() or at_high.any()):
            return guess, fixed
        d = np.zeros(u0.size) if disturbance is None else np.asarray(disturbance, dtype=float)
        g_bound = self._sensitivity(x, u0 + d)
        new_u = None
        moved = 0
        for i in np.flatnonzero(at_low | at_high):
            bound, inward = (self.low[i], 1.0) if at_low[i] else (self.high[i], -1.0)
            found = self._inside(x, u0 + d, i, bound + d[i], inward)
            if found is None:
                continue  # flat all the way in: moving would not help
            delta, g_inside = found
            if not g_bound[i] < FLAT_RATIO * g_inside:
                continue
            if new_u is None:
                new_u = u.copy()
            col = new_u[:, i]
            on = np.abs(col - bound) <= BOUND_TOLERANCE * (1.0 + abs(bound))
            col[on] = bound + inward * delta
            moved += 1
        if new_u is None:
            return guess, fixed
        return (guess[0], new_u), moved + fixed

    def _finite(
        self, x: np.ndarray, guess: tuple[np.ndarray, np.ndarray], disturbance: np.ndarray | None
    ) -> tuple[tuple[np.ndarray, np.ndarray], int]:
        """The warm start with inputs where the model's sensitivity is not finite moved.

        An input whose one-sample sensitivity at (x, u_j + d) is not finite
        (sqrt(u + d) at or below u + d = 0: d sqrt(fmax(v, 0))/dv is inf * 0 = NaN for
        every v <= 0) gives the QP NaN data. It is moved to the nearest point where the
        sensitivity is finite among the fractions :data:`STEP_OFF_FRACTIONS`, 1/2 and 1 of
        the way to either bound (left where there is none). Returns the guess (the same object
        when nothing moved) and how many of the q inputs moved (at some node).
        """
        u = guess[1]
        d = np.zeros(u.shape[1]) if disturbance is None else np.asarray(disturbance, dtype=float)
        finite = np.isfinite(self._slopes(x, u + d))  # (N, q), one call
        if finite.all():
            return guess, 0
        new_u, moved = u.copy(), 0
        fractions = np.array([*STEP_OFF_FRACTIONS, 0.5, 1.0])
        n = u.shape[0]
        for i in np.flatnonzero(~finite.all(axis=0)):  # input by input: every node, every step
            rows = ~finite[:, i]
            ui = u[:, i]
            ends = []
            for bound, sign in ((self.low[i], -1.0), (self.high[i], 1.0)):
                ends.append(bound if np.isfinite(bound) else ui + sign * self.span[i])
            # candidates towards either bound, (2 * steps) blocks of the N nodes
            cand = np.concatenate([ui + f * (end - ui) for end in ends for f in fractions])
            trials = np.tile(new_u, (2 * fractions.size, 1))
            trials[:, i] = cand
            ok = np.isfinite(self._slopes(x, trials + d)[:, i]).reshape(-1, n)
            dist = np.where(ok, np.abs(cand.reshape(-1, n) - ui), np.inf)
            best = np.argmin(dist, axis=0)  # the nearest candidate where it is finite
            take = rows & np.isfinite(dist.min(axis=0))
            new_u[take, i] = cand.reshape(-1, n)[best[take], np.flatnonzero(take)]
            moved += int(take.any())
        if moved == 0:
            return guess, 0
        return (guess[0], new_u), moved


def guarded_solve(
    ocp: TrackingOCP,
    guard: FlatInputGuard,
    x0: np.ndarray,
    y_ref: np.ndarray,
    x_ref: np.ndarray,
    u_prev: np.ndarray,
    guess: tuple[np.ndarray, np.ndarray],
    disturbance: np.ndarray | None,
) -> tuple[OCPSolution, tuple[np.ndarray, np.ndarray], int]:
    """One real-time iteration off flat bounds; a few more SQP iterations when it moved.

    Parameters
    ----------
    ocp : TrackingOCP
    guard : FlatInputGuard
    x0, y_ref, x_ref, u_prev, guess, disturbance
        As :meth:`TrackingOCP.solve`.

    Returns
    -------
    solution : OCPSolution
        The last iteration's, with the solve time and iterations of all of them.
    guess : tuple
        The warm start of the first iteration (the controller's fallback plan).
    moved : int
        Inputs the guard moved off a bound before the first iteration (0: one plain
        real-time iteration, the same numbers as without the guard).
    """
    guess, moved = guard.step_off(x0, guess, disturbance)
    sol = ocp.solve(x0, y_ref, x_ref, u_prev, guess, disturbance)
    if not moved:
        return sol, guess, 0
    elapsed, iterations = sol.solve_time, sol.iterations
    for _ in range(FLAT_ITERATIONS):
        if not sol.ok:
            break
        nxt, _ = guard.step_off(x0, (sol.x, sol.u), disturbance)
        trial = ocp.solve(x0, y_ref, x_ref, u_prev, nxt, disturbance)
        elapsed += trial.solve_time
        iterations += trial.iterations
        if not trial.ok:
            break
        sol = trial
    return replace(sol, solve_time=elapsed, iterations=iterations), guess, moved


def guarded_disturbance(
    ocp: TrackingOCP,
    x: np.ndarray,
    u: np.ndarray,
    d: np.ndarray,
    step: np.ndarray,
    G: np.ndarray,
) -> np.ndarray:
    """The input disturbance estimate after its update, kept where the model responds.

    The NMPC's d̂ moves by ``step`` to explain the last miss; the model then sees
    U + d̂. A step that carries u + d̂ past a saturation inside the model (measured: sensor
    noise of 1.25 % of the span moved d̂ by 0.7 input units, 2.69 into ``fmin(u, 2)``)
    leaves the model flat in the input, where the plan has no effect and d̂ no
    information (its next update divides by the same zero sensitivity): both freeze.
    So the new estimate is halved towards 0 (at most :data:`DISTURBANCE_HALVINGS`
    times) while the sensitivity of the hold step at u + d̂ is below :data:`FLAT_RATIO`
    times ``G``'s (the one at the old estimate) or, when ``G`` is zero, below the one
    at u itself. For a model whose sensitivity does not drop (an input that enters
    smoothly) it is ``d + step``, exactly.

    Parameters
    ----------
    ocp : TrackingOCP
        Its :meth:`~TrackingOCP.hold` gives the sensitivity.
    x : numpy.ndarray of shape (n_states,)
        The state the hold interval started from.
    u : numpy.ndarray of shape (q,)
        The input applied over it.
    d, step : numpy.ndarray of shape (q,)
        The estimate and its update.
    G : numpy.ndarray of shape (q, q)
        The hold step's Jacobian in the input at u + d.

    Returns
    -------
    numpy.ndarray of shape (q,)
    """
    candidate = d + step
    ref = float(np.linalg.norm(G))
    if ref == 0.0:
        ref = float(np.linalg.norm(ocp.hold(x, u)[1]))
        if ref == 0.0:
            return candidate  # flat at the plain input too: nothing to keep it from
    for _ in range(DISTURBANCE_HALVINGS):
        if float(np.linalg.norm(ocp.hold(x, u + candidate)[1])) >= FLAT_RATIO * ref:
            return candidate
        candidate = 0.5 * candidate
    return candidate
