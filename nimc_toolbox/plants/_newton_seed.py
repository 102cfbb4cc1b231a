"""The backward-difference step as straight-line SX: a fixed number of Newton iterations.

The dissertation's discretisation (:class:`~nimc_toolbox.plants.SeedStepper`) solves
f(y_k, ∇y_k/Δt, ..., ∇ⁿy_k/Δtⁿ, u_k) = 0 for y_k at every sample with CasADi's Newton
root-finder, for which CasADi writes no C: a run on it stays on the Python path.
:class:`NewtonSeedStepper` unrolls the same Newton iteration :data:`NEWTON_ITERATIONS`
times into one straight-line SX expression, so the compiled engines can run it: the
same guess (the extrapolation ∇ⁿy = 0), full steps y ← y − J⁻¹f, and the root-finder's
stopping rule (no further step once max|f| ≤ 1e-12 or max|J⁻¹f| ≤ 1e-12, CasADi's
defaults), as ``if_else`` branches. Wherever the root-finder stops within that many
iterations both take the same steps: on the dissertation's single-output plants the
runs agree bit for bit, on the two-output robot to 6e-14 after 2,000 samples (its 2x2
solve rounds differently).

A fixed count cannot know whether it converged, so the run checks it afterwards
(:func:`newton_unconverged`, as ``rk_checked`` checks RK4 against CVODES): at every
sample the stopping rule at the y_k the run took. Where it fails anywhere
:func:`~nimc_toolbox.simulate` runs again on the Python path with the root-finder.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from ..exceptions import InvalidParameterError
from ._plant import Plant
from ._pyfunc import python_function
from ._state_space import StateSpacePlant
from ._steppers import SeedStepper
from ._unrolled_newton import ABSTOL, ABSTOL_STEP, unrolled_newton

__all__ = [
    "NEWTON_ITERATIONS",
    "NewtonSeedStepper",
    "newton_unconverged",
]

NEWTON_ITERATIONS = 8
"""Newton iterations per sample of :class:`NewtonSeedStepper` (at most). On the
dissertation's four plants at Δt = 0.01 s under random inputs the root-finder stopped
within 3 (3 gave the same runs as 8, 2 did not); 8 leaves a margin for stiffer plants or
larger steps, and the check catches the rest."""

_BUILT: dict[tuple, tuple] = {}
"""SX steps already built, by (the plant's residual function, dt, iterations); the
function is kept with its entry so its id stays its own."""


def _nabla(seq: list, order: int) -> Any:
    """∇^order of the newest element of ``seq`` (newest first), as the seed stepper's."""
    return sum((-1) ** m * math.comb(order, m) * seq[m] for m in range(order + 1))


def _seed_expressions(plant: Plant, dt: float) -> tuple[Any, ...]:
    """Symbols and expressions of one backward-difference sample (the seed stepper's)."""
    q, n = plant.n_outputs, plant.order
    hist = ca.SX.sym("h", q * n)  # y_k, y_{k-1}, ..., y_{k-n+1}
    u = ca.SX.sym("u", q)
    p = ca.SX.sym("p", plant.parameter_symbol.numel())
    y = ca.SX.sym("y", q)
    seq = [y] + [hist[m * q : (m + 1) * q] for m in range(n)]
    d = [_nabla(seq, i) / dt**i for i in range(n + 1)]
    f = plant.residual_function(ca.vertcat(*d), u, p)
    jac = ca.jacobian(f, y)
    delta = f / jac if q == 1 else ca.solve(jac, f)
    guess = sum((-1) ** (m + 1) * math.comb(n, m) * seq[m] for m in range(1, n + 1))
    return hist, u, p, y, f, delta, guess


def _built(plant: Plant, dt: float, iterations: int) -> tuple[ca.Function, ca.Function, Any]:
    """(step, its check (f, J⁻¹f), its Python translation) for ``plant`` and ``dt`` (cached)."""
    key = (id(plant.residual_function), float(dt), int(iterations))
    hit = _BUILT.get(key)
    if hit is not None and hit[0] is plant.residual_function:
        return hit[1], hit[2], hit[3]
    q, n = plant.n_outputs, plant.order
    hist, u, p, y, f, delta, guess = _seed_expressions(plant, dt)
    check = ca.Function("newton_check", [y, hist, u, p], [f, delta])
    yk = unrolled_newton(check, guess, [hist, u, p], iterations)  # the root-finder's steps
    shifted = ca.vertcat(yk, hist[: q * (n - 1)]) if n > 1 else yk
    step = ca.Function("step", [hist, u, p], [shifted])
    fast = python_function(step)
    if len(_BUILT) >= 64:
        _BUILT.pop(next(iter(_BUILT)))
    _BUILT[key] = (plant.residual_function, step, check, fast)
    return step, check, fast


class NewtonSeedStepper(SeedStepper):
    """The seed stepper with a fixed number of Newton iterations in SX (compilable).

    Same internal state (the output history) and the same guess as
    :class:`~nimc_toolbox.plants.SeedStepper`; its :attr:`step_function` is straight-line
    SX, so ``engine="auto"`` compiles a loop on it. Check a run with
    :func:`newton_step_error`.

    Parameters
    ----------
    plant : Plant
        An input-output plant (not a :class:`~nimc_toolbox.plants.StateSpacePlant`).
    dt : float
        Sampling period, > 0.
    iterations : int, default :data:`NEWTON_ITERATIONS`
        Newton iterations per sample, ≥ 1.

    Raises
    ------
    InvalidParameterError
        For a state-space plant, a dt that is not positive or fewer than 1 iteration.
    """

    def __init__(self, plant: Plant, dt: float, iterations: int = NEWTON_ITERATIONS) -> None:
        if isinstance(plant, StateSpacePlant):
            raise InvalidParameterError(
                f"NewtonSeedStepper takes an input-output plant; {plant.name!r} is a "
                "state-space plant (its backward difference is the implicit Euler stepper)"
            )
        if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
            raise InvalidParameterError(f"iterations must be an int >= 1, got {iterations!r}")
        super().__init__(plant, dt)
        self.iterations = iterations
        self.step_function, _, self._fast = _built(plant, self.dt, iterations)
        self._run_cache = {}


def newton_unconverged(
    stepper: SeedStepper, Y: np.ndarray, U: np.ndarray, x0: np.ndarray
) -> np.ndarray:
    """The samples of a run whose y_k the root-finder would not have accepted.

    At each sample k the run's y_k is checked against the root-finder's stopping rule:
    max|f(y_k)| <= abstol or max|J⁻¹f(y_k)| <= abstolStep (both 1e-12, CasADi's
    defaults, which the seed stepper uses). Where it holds the root-finder, started
    from the same guess, stops at the same y_k (the unrolled iteration takes the same
    steps); where it does not, the fixed count ran out first.

    Parameters
    ----------
    stepper : SeedStepper
        A seed stepper of the run's plant and dt.
    Y : numpy.ndarray of shape (n_samples + 1, n_outputs)
        The plant's outputs y_0 ... y_N of the run (without output disturbances).
    U : numpy.ndarray of shape (n_samples, n_inputs)
        Its inputs u_1 ... u_N.
    x0 : numpy.ndarray of shape (n_states,)
        Its initial physical state.

    Returns
    -------
    numpy.ndarray of int
        The samples k (1 ... N) where neither rule holds (empty: every y_k is the
        root-finder's); a non-finite f or step counts as not converged.
    """
    Y = np.asarray(Y, dtype=float)
    U = np.asarray(U, dtype=float)
    N = U.shape[0]
    if N == 0:
        return np.zeros(0, dtype=int)
    plant = stepper.plant
    q, n = plant.n_outputs, plant.order
    check = _built(plant, stepper.dt, NEWTON_ITERATIONS)[1]
    h0 = stepper.internal_from_physical(np.asarray(x0, dtype=float))
    older = [h0[m * q : (m + 1) * q] for m in range(n - 1, 0, -1)]  # y_{-n+1} ... y_{-1}
    seq = np.vstack([*older, Y[: N + 1]]) if older else Y[: N + 1]
    # the history before sample k: (y_{k-1}, ..., y_{k-n}), newest first
    H = np.hstack([seq[n - 1 - m : n - 1 - m + N] for m in range(n)])
    p = np.tile(np.asarray(plant.p, dtype=float).reshape(-1, 1), (1, N))
    f, step = (np.asarray(a).T for a in check.map(N)(Y[1 : N + 1].T, H.T, U.T, p))
    with np.errstate(invalid="ignore"):
        ok = (np.max(np.abs(f), axis=1) <= ABSTOL) | (np.max(np.abs(step), axis=1) <= ABSTOL_STEP)
    return np.flatnonzero(~ok) + 1
