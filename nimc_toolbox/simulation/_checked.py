"""``integrator="rk_checked"``: RK4 under the zero-order hold, checked against CVODES.

CVODES (abstol = reltol = 1e-12) was the default integrator, and CasADi writes no C for
it, so every default run was on the Python path. RK4 compiles. :func:`run_checked`
runs the loop with :data:`~nimc_toolbox.plants.RK_SUBSTEPS` [0] RK4 steps per sample
(``engine="auto"`` compiles it when the controller has a symbolic step), then measures
on the run itself how far each RK4 step is from a CVODES step from the same state under
the same input (:func:`~nimc_toolbox.plants.rk_step_error`; a compiled run hands over the
plant states it advanced, a Python run's are replayed). The CVODES steps are taken once
per plant step, parameters and region (:func:`~nimc_toolbox.plants.checked_step_error`):
a later run whose states and inputs stay inside the box an earlier passing check's run
covered, and move no faster in a sample, reuses that check's measured differences
(divided by its own state ranges; ``"reused": True`` in its attempt), and is checked on
its own samples wherever it leaves it. Above
:data:`~nimc_toolbox.plants.RK_CHECK_TOLERANCE` it runs again with the next count of
substeps from a copy of the controller taken before the first attempt, and past the
last count on CVODES itself. ``meta["integrator_check"]`` records the substeps, the
measured error and the attempts (each with ``substeps``, ``step_error``, ``reused``).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np

from ..controllers import Controller
from ..plants import RK_CHECK_TOLERANCE, RK_SUBSTEPS, Plant, checked_step_error, make_stepper
from ..references import initial_state
from ._result import SimResult

__all__ = ["run_checked"]

Attempt = Callable[[Controller, str, dict[str, Any]], tuple[SimResult, np.ndarray | None]]


def run_checked(
    attempt: Attempt,
    controller: Controller,
    plant: Plant,
    dt: float,
    x0: np.ndarray | None,
    options: dict[str, Any],
) -> SimResult:
    """Run with RK4, checked against CVODES (see the module docstring).

    Parameters
    ----------
    attempt : callable
        ``attempt(controller, integrator, options) -> (SimResult, states)``: one run
        of the loop with that integrator name and CasADi options, and the plant's
        internal states s_0 ... s_N the run advanced (None: the check replays them).
    controller : Controller
        The user's controller. Every attempt runs it; before a second attempt it is
        put back to the state it had before the first (from a deep copy), so its state
        after the call is that of the accepted run.
    plant : Plant
        The simulated plant.
    dt : float
        Sampling period (s).
    x0 : numpy.ndarray, optional
        The run's initial physical state (None: rest at r(0), the runner's default).
    options : dict
        The caller's integrator options; a ``number_of_finite_elements`` given there
        is the first count tried.

    Returns
    -------
    SimResult
        With ``meta["integrator"] == "rk_checked"`` and ``meta["integrator_check"]``.
    """
    counts = list(RK_SUBSTEPS)
    given = options.get("number_of_finite_elements")
    if given is not None:
        counts = [int(given)] + [c for c in counts if c > int(given)]
    try:
        pristine = copy.deepcopy(controller)
    except Exception:  # a controller that cannot be copied cannot be run a second time
        pristine = None
    tried: list[dict[str, float]] = []
    for i, m in enumerate(counts):
        if i:
            _restore(controller, pristine)
        opts = {**options, "number_of_finite_elements": m}
        res, states = attempt(controller, "rk", opts)
        start = initial_state(plant, res.r[0]) if x0 is None else np.asarray(x0, dtype=float)
        stepper = make_stepper(plant, dt, "rk", **opts)
        check = checked_step_error(stepper, res.u[1:], start, states=states)
        err = check.error
        tried.append(
            {"substeps": m, "step_error": err, "reused": check.reused, "samples": check.samples}
        )
        if err <= RK_CHECK_TOLERANCE:
            return _mark(res, tried, "rk")
        if pristine is None:
            return _mark(res, tried, "rk (the check failed; the controller cannot be copied)")
    _restore(controller, pristine)
    rest = {k: v for k, v in options.items() if k != "number_of_finite_elements"}
    return _mark(attempt(controller, "cvodes", rest)[0], tried, "cvodes")


def _restore(controller: Controller, pristine: Controller) -> None:
    """Put ``controller`` back to the state it had before the first attempt."""
    controller.__dict__.update(copy.deepcopy(pristine).__dict__)


def _mark(res: SimResult, tried: list[dict[str, float]], used: str) -> SimResult:
    """``res`` with the check's record in its meta (``res`` is the runner's own)."""
    res.meta["integrator"] = "rk_checked"
    res.meta["integrator_check"] = {
        "tolerance": RK_CHECK_TOLERANCE,
        "attempts": tried,
        "ran_on": used,
        "substeps": tried[-1]["substeps"] if used == "rk" else None,
    }
    return res
