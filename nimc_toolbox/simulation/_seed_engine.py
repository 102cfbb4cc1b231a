"""``integrator="backward_difference"`` on the compiled engines, checked after the run.

The seed stepper solves its implicit step with CasADi's Newton root-finder, for which
CasADi writes no C. For the compiled engines :func:`compiled_stepper` hands the runner
the same step unrolled into straight-line SX
(:class:`~nimc_toolbox.plants.NewtonSeedStepper`: a fixed number of Newton iterations
with the root-finder's guess and stopping rule). After the compiled run
:func:`converged` checks every sample against the root-finder's stopping rule
(:func:`~nimc_toolbox.plants.newton_unconverged`); where it fails, or where the unrolled
step left the finite numbers, the runner replays the run on the Python path with the
root-finder, which then also reports any failure with its sample and cause.
``meta["newton_check"]`` records the iterations, the unconverged samples and where the
run ran. On the Python path a single-output run steps the same unrolled step as Python
floats (:func:`python_seed_stepper`, bit for bit the root-finder's run where the check
passes, replayed with the root-finder where it fails; ``replayed`` says which).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..plants import NEWTON_ITERATIONS, NewtonSeedStepper, SeedStepper, Stepper, newton_unconverged

__all__ = ["ITERATIONS", "compiled_stepper", "converged", "python_seed_stepper"]

ITERATIONS = NEWTON_ITERATIONS
"""Newton iterations per sample of the compiled backward-difference step."""


def compiled_stepper(stepper: Stepper, engine: str, x0: np.ndarray) -> Stepper | None:
    """The compilable form of a backward-difference ``stepper``, reset to ``x0``, or None.

    Parameters
    ----------
    stepper : Stepper
        The run's stepper (only an input-output plant's seed stepper has one).
    engine : str
        ``"auto"``, ``"casadi"``, ``"python"`` or ``"numpy"`` (None for the last two).
    x0 : numpy.ndarray of shape (n_states,)
        The run's initial physical state.

    Returns
    -------
    Stepper or None
    """
    if engine in ("python", "numpy") or type(stepper) is not SeedStepper:
        return None
    fast = NewtonSeedStepper(stepper.plant, stepper.dt, ITERATIONS)
    fast.reset(x0)
    return fast


def python_seed_stepper(
    stepper: Stepper, compiled: Stepper | None, x0: np.ndarray
) -> Stepper | None:
    """The unrolled backward-difference step for a single-output run on the Python path.

    On a single-output plant the unrolled Newton step (straight-line Python floats) and
    the root-finder take the same steps bit for bit wherever the check
    (:func:`converged`) passes, at a fraction of the root-finder's call (about 100 µs a
    sample); the runner checks the run afterwards and replays it with the root-finder
    where it fails. A two-output plant's 2x2 solve rounds differently (6e-14 on the
    robot): it keeps the root-finder on the Python path.

    Parameters
    ----------
    stepper : Stepper
        The run's stepper.
    compiled : Stepper or None
        :func:`compiled_stepper`'s stepper, if it built one (reused).
    x0 : numpy.ndarray of shape (n_states,)

    Returns
    -------
    Stepper or None
        Reset to ``x0``; None where the run keeps ``stepper``.
    """
    if type(stepper) is not SeedStepper or stepper.plant.n_outputs != 1:
        return None
    fast = (
        compiled
        if compiled is not None
        else NewtonSeedStepper(stepper.plant, stepper.dt, ITERATIONS)
    )
    fast.reset(x0)
    return fast


def converged(
    stepper: Stepper,
    y: np.ndarray,
    u: np.ndarray,
    dist: np.ndarray,
    last: int,
    cause: str,
    x0: np.ndarray,
) -> tuple[bool, dict[str, Any]]:
    """Whether a compiled run on :func:`compiled_stepper`'s step is the root-finder's run.

    Parameters
    ----------
    stepper : Stepper
        The compiled stepper the run used.
    y, u : numpy.ndarray of shape (N + 1, q)
        The run's outputs (with output disturbances) and inputs.
    dist : numpy.ndarray of shape (N + 1, q)
        The output disturbances added to y.
    last : int
        The last sample the run kept.
    cause : str
        Why it stopped ("" if it did not).
    x0 : numpy.ndarray of shape (n_states,)
        The run's initial physical state.

    Returns
    -------
    (bool, dict)
        True where every kept sample meets the root-finder's stopping rule and the run
        did not stop on a non-finite state; the record for ``meta["newton_check"]``.
    """
    plant_y = y[: last + 1] - dist[: last + 1]
    bad = newton_unconverged(stepper, plant_y, u[1 : last + 1], x0)
    left_finite = cause.startswith("IntegrationError")  # the unrolled step gave inf/NaN
    ok = bad.size == 0 and not left_finite
    record = {
        "iterations": stepper.iterations,
        "unconverged_samples": int(bad.size),
        "first_unconverged": int(bad[0]) if bad.size else None,
        "not_finite": left_finite,
    }
    return ok, record
