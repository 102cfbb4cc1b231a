"""The Python path on the controller's own symbolic step, translated to Python floats.

A controller with a symbolic step (``casadi_step()``, what the compiled engines run)
is stepped on the Python path through that step translated once per *structure* into
straight-line Python on floats (:func:`~nimc_toolbox.plants.python_function` of the
step's SX form with its numbers as an input: one translation for every run of the
structure, whatever its filter, gains or inverse's parameters). It performs the
compiled engine's operations in the compiled engine's order, so its numbers are the
compiled engine's (``tests/simulation/test_translated.py`` compares them), and costs
0.3-0.5 of a hand-written Python RK4 loop with the same law
(``benchmarks/bench_python_path.py``), where the controller's numpy ``step`` costs 1-3
times that loop.

Its numbers are not the numpy ``step``'s bit for bit: numpy's small products round in
another order (measured: up to 4e-16 relative per step; see benchmarks/README.md). The
numpy path stays ``engine="numpy"``; ``engine="python"`` takes the translated step
where one exists (no symbolic step, a staged step (the adaptive NIMC, whose covariance
update would be L^2 scalar lines) or an operation the translator does not know: the
numpy path). ``engine="auto"`` on a plant whose step is not straight-line code
(CVODES, ``integrator="cvodes"``) keeps the numpy path (:data:`AUTO_TRANSLATES`).

Where a sample raises in Python but not in CasADi (a division by zero, a domain error
or an overflow inside a branch that ``if_else`` discards, where CasADi's IEEE
arithmetic gives inf or NaN) that sample is evaluated by the CasADi function itself.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from ..controllers import Compilable, Controller, StepFunction
from ..estimation import quantize
from ..exceptions import IntegrationError, NotCompilableError, NumericalError
from ..plants import python_function

__all__ = [
    "AUTO_TRANSLATES",
    "TranslatedStep",
    "loop_translated",
    "run_translated",
    "translated_step",
]

AUTO_TRANSLATES = False
"""Whether ``engine="auto"`` runs a non-compiled plant (CVODES) with the translated step.
False: the figures of ``nimc reproduce`` and ``compare`` that run on CVODES stay the
numpy path's bit for bit; ``engine="python"`` asks for the translated step."""

CACHE_SIZE = 64
"""Translated structures kept (the oldest dropped first)."""

_CACHE: dict[int, tuple[ca.Function, Callable[..., Any] | None]] = {}


class TranslatedStep:
    """A step function translated to Python floats, with its numbers.

    Parameters
    ----------
    function : casadi.Function
        The step as CasADi evaluates it (the parametric form where the step has one).
    python : callable
        Its :func:`~nimc_toolbox.plants.python_function` translation.
    numbers : list of float
        The trailing input c of a parametric step (empty: none).
    """

    def __init__(self, function: ca.Function, python: Callable[..., Any], numbers: list[float]):
        self.function, self.python, self.numbers = function, python, numbers

    def __call__(self, *args: list[float]) -> tuple[list[float], ...]:
        """(x_next, u, signals, fault) for (x, r, y[, w]) as lists of floats."""
        full = (*args, self.numbers) if self.numbers else args
        try:
            return self.python(*full)
        except NumericalError:  # CasADi's IEEE arithmetic decides this sample
            out = self.function(*full)
            return tuple(np.asarray(o, dtype=float).ravel().tolist() for o in out)


def _translate(fn: ca.Function) -> Callable[..., Any] | None:
    """``python_function`` of ``fn``'s SX form, once per function object (None: cannot)."""
    hit = _CACHE.get(id(fn))
    if hit is not None and hit[0] is fn:
        return hit[1]
    try:
        fs = fn if fn.is_a("SXFunction") else fn.expand()
        python: Callable[..., Any] | None = python_function(fs)
    except (RuntimeError, NotImplementedError, ValueError, TypeError):
        python = None
    if len(_CACHE) >= CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[id(fn)] = (fn, python)  # the function kept: its id stays its own
    return python


def translated_step(step: StepFunction) -> TranslatedStep | None:
    """The step as Python floats, or None where the numpy path must run it.

    Parameters
    ----------
    step : StepFunction
        A controller's symbolic step after ``reset``.

    Returns
    -------
    TranslatedStep or None
        None for a staged step (the adaptive NIMC), a step that must not be expanded,
        or one with an operation the translator does not know.
    """
    if step.staged is not None or not step.expand:
        return None
    par = step.parametric
    fn = step.function if par is None else par.function
    python = _translate(fn)
    if python is None:
        return None
    numbers = [] if par is None else np.asarray(par.numbers, dtype=float).tolist()
    return TranslatedStep(fn, python, numbers)


def loop_translated(
    stepper: Any,
    step: StepFunction,
    f: TranslatedStep,
    r: np.ndarray,
    dist: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    band: tuple[np.ndarray, np.ndarray],
    sensor: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    bound_cause: Callable[[tuple[np.ndarray, np.ndarray], np.ndarray], str] | None = None,
    progress: str | None = None,
) -> tuple[int, str, float | None, dict[str, np.ndarray]]:
    """The Python loop on a translated step: fills y, u in place.

    The controller's verdicts are the compiled loop's (its fault codes and messages,
    a non-finite input), the plant's and the bound's the Python loop's.

    ``progress``: the plant's name for a progress bar (None: none).

    Returns
    -------
    (last, cause, t_bad, signals)
        As the runner's Python loop; the step's ``finish`` is called with the state
        after the last kept sample.
    """
    N, q = r.shape[0] - 1, r.shape[1]
    dt = stepper.dt
    lows, highs = band[0].tolist(), band[1].tolist()
    channels = range(q)
    add_dist = bool(np.any(dist != 0.0))
    R = r.tolist()
    data = step.data
    W = None if data is None else data.tolist()
    finite = math.isfinite
    x = np.asarray(step.x0, dtype=float).tolist()
    seen = (y[0] if sensor is None else sensor[2]).tolist()
    rows: list[list[float]] = []
    plant_step = stepper.step
    last, cause, t_bad = N, "", None
    steps: Any = range(1, N + 1)
    if progress is not None:  # the plant's name: a progress bar
        from tqdm.auto import tqdm  # optional display, imported only when asked for

        steps = tqdm(steps, desc=progress, unit="step", leave=False)
    for k in steps:
        if W is None:
            x_next, uk, sig, fault = f(x, R[k], seen)
        else:
            x_next, uk, sig, fault = f(x, R[k], seen, W[k - 1])
        rows.append(sig)
        if fault[0] != 0:
            last, t_bad = k - 1, k * dt
            cause = step.fault_message(round(fault[0]), np.asarray(sig))
            break
        if not all(map(finite, uk)):
            last, t_bad = k - 1, k * dt
            cause = f"the controller returned a non-finite input u = {uk}"
            break
        ua = np.array(uk)
        u[k] = ua
        try:
            yk = plant_step(ua)
        except (IntegrationError, NumericalError) as exc:
            last, cause, t_bad = k - 1, f"{type(exc).__name__}: {exc}", k * dt
            break
        x = x_next  # the state after the last kept sample (the compiled loop's)
        if add_dist:
            yk = yk + dist[k]
        y[k] = yk
        if sensor is None:
            seen = yk.tolist()
        else:
            seen = quantize(yk + sensor[0][k], sensor[1]).tolist()
        yl = yk.tolist()
        for j in channels:
            if not lows[j] <= yl[j] <= highs[j]:  # NaN fails too
                break
        else:
            continue
        last, t_bad = k, k * dt
        cause = "" if bound_cause is None else bound_cause(band, y[k])
        break
    signals = (
        step.unpack(np.asarray(rows[:last], dtype=float).reshape(last, -1))
        if step.signals and last > 0
        else {}
    )
    if step.finish is not None:
        step.finish(np.asarray(x, dtype=float), signals)
    return last, cause, t_bad, signals


def run_translated(
    stepper: Any,
    controller: Controller,
    r: np.ndarray,
    dist: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    band: tuple[np.ndarray, np.ndarray],
    sensor: bool,
    noise: np.ndarray,
    qsteps: np.ndarray,
    y0_meas: np.ndarray,
    x0: np.ndarray,
    progress: str | None = None,
    bound_cause: Callable[[tuple[np.ndarray, np.ndarray], np.ndarray], str] | None = None,
) -> tuple[int, str, float | None, dict[str, np.ndarray]] | None:
    """The runner's Python loop on the translated symbolic step, or None.

    None where the controller has no symbolic step that translates, where its data end
    before the run, or where the step's own check refuses the run (then y, u, the
    plant's stepper and the controller are put back for the numpy path).
    """
    if not isinstance(controller, Compilable):
        return None
    try:
        step = controller.casadi_step()
    except NotCompilableError:
        return None
    N = r.shape[0] - 1
    if step.data is not None and step.data.shape[0] < N:
        return None
    f = translated_step(step)
    if f is None:
        return None
    sense = (noise, qsteps, y0_meas) if sensor else None
    last, cause, t_bad, signals = loop_translated(
        stepper, step, f, r, dist, y, u, band, sense, bound_cause, progress
    )
    if step.check is not None and step.check(signals, last, cause) is not None:
        y[1:] = 0.0
        u[:] = 0.0
        y[0] = stepper.reset(x0) + dist[0]
        controller.reset(stepper.dt, y0_meas.copy())
        return None
    return last, cause, t_bad, signals
