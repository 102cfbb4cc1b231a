"""Closed-loop runs: :func:`simulate`.

Timing: sample k is at t_k = k dt; at sample k the controller computes u_k from r_k and
y_0 ... y_{k-1}; the plant holds u_k over (t_{k-1}, t_k] and produces y_k. y_d is the
controller's own discretised filter applied to r (started at rest at y_0) when it
shapes its reference (:class:`~nimc_toolbox.controllers.ReferenceShaping`), else r.
MSE is the mean of (y_k - y_d,k)^2 over k = 1 ... N, per output channel.

A run that goes bad (the integrator fails, the inverse hits a singular point, the
controller returns a non-finite input, an output leaves ``bound`` or stops being
finite) ends there: the result keeps every sample up to the last good one, with
``diverged=True``, the time and the cause, and ``mse`` is infinite (``mse_until`` has
the value over the samples it has).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .._validation import check_positive
from ..controllers.adaptation import EventKind
from ..controllers.protocols import Controller, Instrumented, ReferenceShaping
from ..exceptions import (
    IntegrationError,
    InvalidParameterError,
    NotInvertibleError,
    NumericalError,
    ShapeError,
)
from ..plants import Plant, make_stepper
from ..references import initial_state, reference_signal
from .recorder import Recorder
from .result import SimResult

__all__ = ["MAX_SAMPLES", "simulate"]

MAX_SAMPLES = 10_000_000
"""The longest run :func:`simulate` accepts (about 80 MB per recorded signal channel)."""


def simulate(
    plant: Plant,
    controller: Controller,
    reference: str | np.ndarray | Callable[[float], Any],
    dt: float,
    t_final: float,
    integrator: str = "cvodes",
    *,
    x0: np.ndarray | None = None,
    output_disturbance: np.ndarray | Callable[[float], Any] | None = None,
    bound: float = 1e6,
    progress: bool = False,
    **integrator_options: Any,
) -> SimResult:
    """Run a controller against a plant in closed loop.

    Parameters
    ----------
    plant : Plant
        The simulated plant (the "true" one; the controller may be designed for another).
    controller : Controller
        E.g. :class:`~nimc_toolbox.controllers.NIMC`.
    reference : str, array or callable
        A standard reference's name (:mod:`nimc_toolbox.references`), an array over the
        time grid of shape (N + 1,) or (N + 1, q), or a callable of t.
    dt : float
        Sampling period (s), handed to the controller through ``reset``.
    t_final : float
        Horizon (s); N = round(t_final / dt) samples (at most :data:`MAX_SAMPLES`).
    integrator : str, default "cvodes"
        How the plant is advanced (see :func:`~nimc_toolbox.plants.make_stepper`); the
        default pairs with NIMC's default "robust" formulation.
    x0 : array_like of shape (n_states,), optional
        Initial plant state; default rest at the reference's start r(0) (every
        derivative zero, :func:`~nimc_toolbox.references.initial_state`), which is the
        middle of the plant's operating range for the named references.
    output_disturbance : array or callable, optional
        Added to the measured output (shape (N + 1,) / (N + 1, q), or a callable of t).
    bound : float, default 1e6
        A run whose output leaves ``|y| <= bound`` is stopped as diverged.
    progress : bool, default False
        Show a progress bar (tqdm).
    **integrator_options
        Passed to the plant's CasADi integrator.

    Returns
    -------
    SimResult
    """
    dt = check_positive(dt, "dt")
    t_final = check_positive(t_final, "t_final")
    bound = check_positive(bound, "bound")
    if not isinstance(plant, Plant):
        raise InvalidParameterError(f"plant must be a Plant, got {type(plant).__name__}")
    if not isinstance(controller, Controller):
        raise InvalidParameterError(
            "controller must implement reset(dt, y0) and step(r, y) -> u, got "
            f"{type(controller).__name__}"
        )
    N = round(t_final / dt)
    if N < 1:
        raise InvalidParameterError(f"t_final = {t_final} is shorter than one sample dt = {dt}")
    if N > MAX_SAMPLES:
        raise InvalidParameterError(
            f"t_final / dt = {N} samples exceeds the limit of {MAX_SAMPLES}; "
            "use a shorter t_final or a larger dt"
        )
    t = np.arange(N + 1) * dt
    q = plant.n_outputs
    r = reference_signal(reference, plant, t)
    if x0 is None:
        x0 = initial_state(plant, r[0])
    dist = (
        np.zeros((N + 1, q))
        if output_disturbance is None
        else reference_signal(output_disturbance, plant, t)
    )
    stepper = make_stepper(plant, dt, integrator, **integrator_options)
    y = np.zeros((N + 1, q))
    u = np.zeros((N + 1, q))
    y[0] = stepper.reset(x0) + dist[0]
    controller.reset(dt, y[0].copy())
    recorder = Recorder() if isinstance(controller, Instrumented) else None
    last, cause, t_bad = N, "", None
    steps = range(1, N + 1)
    if progress:
        from tqdm.auto import tqdm  # optional display, imported only when asked for

        steps = tqdm(steps, desc=f"{plant.name}", unit="step", leave=False)
    for k in steps:
        try:
            uk = np.asarray(controller.step(r[k], y[k - 1]), dtype=float)
            if uk.shape != (q,) and uk.size == q:
                uk = uk.reshape(q)
            if uk.shape != (q,):
                raise ShapeError(
                    f"controller {type(controller).__name__} returned an input of shape "
                    f"{uk.shape}; the plant {plant.name!r} has {q} inputs"
                )
            if recorder is not None:
                recorder.record(controller.signals())
            if not np.all(np.isfinite(uk)):
                last, t_bad = k - 1, k * dt
                cause = f"the controller returned a non-finite input u = {uk.tolist()}"
                break
            u[k] = uk
            y[k] = stepper.step(uk) + dist[k]
        except (IntegrationError, NotInvertibleError, NumericalError) as exc:
            last, cause, t_bad = k - 1, f"{type(exc).__name__}: {exc}", k * dt
            break
        if not np.all(np.abs(y[k]) <= bound):
            last, t_bad = k, k * dt
            cause = f"output left the bound |y| <= {bound:g}: y = {y[k].tolist()}"
            break
    diverged = bool(cause)
    keep = last + 1
    t, r, y, u = t[:keep], r[:keep], y[:keep], u[:keep]
    signals = recorder.arrays(keep - 1) if recorder is not None else {}
    if isinstance(controller, ReferenceShaping):
        y_d = controller.desired_output(r, y[0])
    else:
        y_d = r.copy()
    v = _with_first(signals.get("v"), y[0], y_d)
    y_model = signals.get("y_model")
    d = y - y_d if y_model is None else np.vstack([np.zeros(q), y[1:] - y_model])
    a_sig = signals.get("a")
    a = np.ones(keep) if a_sig is None else np.concatenate([a_sig[:1], a_sig])
    signals.update(_events(signals.get("event_mask"), dt))
    err = (y[1:] - y_d[1:]) ** 2
    mse_until = err.mean(axis=0) if keep > 1 else np.zeros(q)
    mse = np.full(q, math.inf) if diverged else mse_until
    meta = {
        "plant": plant.name,
        "parameters": plant.values,
        "controller": repr(controller),
        "integrator": str(integrator),
        "dt": dt,
        "t_final": t_final,
        "outputs": list(plant.outputs),
        "inputs": list(plant.inputs),
    }
    return SimResult(
        t=t,
        r=r,
        y_d=y_d,
        v=v,
        y=y,
        u=u,
        d=d,
        a=a,
        mse=mse,
        mse_until=mse_until,
        diverged=diverged,
        t_diverged=t_bad,
        cause=cause,
        signals=signals,
        meta=meta,
    )


def _with_first(s: np.ndarray | None, first: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """A signal over k = 1..N as a full (N + 1, q) array with row 0 = ``first``."""
    if s is None:
        return fallback
    return np.vstack([first[None, :], s])


def _events(mask: np.ndarray | None, dt: float) -> dict[str, np.ndarray]:
    """``event_time``, ``event_kind`` (codes 1, 2, 3) from per-sample event bit masks."""
    if mask is None:
        return {"event_time": np.array([], dtype=float), "event_kind": np.array([], dtype=int)}
    times, kinds = [], []
    for k in np.flatnonzero(mask):
        for kind in EventKind:
            if int(mask[k]) & kind.bit:
                times.append((k + 1) * dt)
                kinds.append(kind.code)
    return {"event_time": np.array(times, dtype=float), "event_kind": np.array(kinds, dtype=int)}
