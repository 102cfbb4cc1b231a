"""What NMPC controllers of the same structure share: problems, previews, settling times.

Building a :class:`~.TrackingOCP` (the NLP, its Gauss-Newton Hessian and the CasADi
solver) takes 0.3-0.6 s, measuring the filter's settling time (a 20,001-point step
response through python-control) about 1 s and identifying the reference preview
0.1 s. :func:`~nimc_toolbox.experiments.compare` runs a fresh copy of one NMPC on the
nominal and on the drifted plant, the reproduction one per scenario and the sweeps one
per cell, each of which used to pay all three again for the same numbers. Here they are
built once per process and structure and handed to every controller that asks for the
same one:

* the problem by (the model's CasADi functions, serialised, and parameter values, dt,
  m, N, weights, limits, solver, Hessian, iterations, tolerance, solver options);
* the preview by (the filter's coefficients, dt, discretisation method, node offsets);
* the settling time by the continuous filter's coefficients.

A shared problem is solved under its own lock (:class:`~.TrackingOCP` keeps one CasADi
solver whose statistics belong to its last call). The caches keep at most
:data:`MAX_SHARED` entries each, oldest dropped first.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from ...filters import DiscreteFilter
from ...plants import Plant, StateSpacePlant
from .._limits import InputLimits
from ._design import ReferencePreview, filter_settling_time
from ._problem import Hessian, Solver, TrackingOCP

__all__ = ["MAX_SHARED", "clear_shared", "shared_ocp", "shared_preview", "shared_settling_time"]

MAX_SHARED = 32
"""Entries kept per cache."""

_OCPS: dict[tuple, TrackingOCP] = {}
_PREVIEWS: dict[tuple, ReferencePreview] = {}
_SETTLING: dict[tuple, float] = {}
_LOCK = threading.Lock()


def clear_shared() -> None:
    """Forget every shared problem, preview and settling time (tests, benchmarks)."""
    with _LOCK:
        _OCPS.clear()
        _PREVIEWS.clear()
        _SETTLING.clear()


def _keep(cache: dict[tuple, Any], key: tuple, value: Any) -> Any:
    with _LOCK:
        if len(cache) >= MAX_SHARED:
            cache.pop(next(iter(cache)))
        return cache.setdefault(key, value)


def _array_key(a: Any) -> tuple:
    arr = np.asarray(a, dtype=float)
    return (arr.shape, arr.tobytes())


def _model_key(model: Plant) -> tuple:
    """The model as the problem sees it: its CasADi functions and parameter values."""
    funcs = [model.ode_function]
    if isinstance(model, StateSpacePlant):
        funcs += [model.derivative_function, getattr(model, "output_function", None)]
    text = tuple(None if f is None else f.serialize() for f in funcs)
    return (
        type(model).__name__,
        model.casadi_name,
        model.order,
        model.n_outputs,
        model.n_states,
        text,
        _array_key(model.parameter_vector),
    )


def shared_ocp(
    model: Plant,
    dt: float,
    multiple: int,
    horizon: int,
    Q: np.ndarray,
    R: np.ndarray,
    P: np.ndarray,
    limits: InputLimits,
    solver: Solver,
    hessian: Hessian,
    max_iter: int,
    tol: float,
    options: dict[str, Any] | None = None,
) -> TrackingOCP:
    """The :class:`~.TrackingOCP` of these arguments, built on first use (same signature)."""
    options = dict(options or {})
    key = (
        _model_key(model),
        float(dt),
        int(multiple),
        int(horizon),
        _array_key(Q),
        _array_key(R),
        _array_key(P),
        _array_key(limits.low),
        _array_key(limits.high),
        _array_key(limits.rate),
        Solver(solver).value,
        Hessian(hessian).value,
        int(max_iter),
        float(tol),
        repr(sorted(options.items())),
    )
    ocp = _OCPS.get(key)
    if ocp is None:
        ocp = TrackingOCP(
            model, dt, multiple, horizon, Q, R, P, limits, solver, hessian, max_iter, tol, options
        )
        ocp = _keep(_OCPS, key, ocp)
    return ocp


def _filter_key(filt: DiscreteFilter) -> tuple:
    return tuple(
        (tuple(np.ravel(tf.num[0][0]).tolist()), tuple(np.ravel(tf.den[0][0]).tolist()))
        for tf in filt.continuous
    )


def shared_preview(filt: DiscreteFilter, offsets: np.ndarray) -> ReferencePreview:
    """:meth:`ReferencePreview.identify` of ``filt`` at ``offsets``, identified on first use."""
    offsets = np.asarray(offsets, dtype=int)
    key = (_filter_key(filt), float(filt.dt), str(filt.method.value), tuple(offsets.tolist()))
    preview = _PREVIEWS.get(key)
    if preview is None:
        preview = _keep(_PREVIEWS, key, ReferencePreview.identify(filt, offsets))
    return preview


def shared_settling_time(filt: DiscreteFilter) -> float:
    """:func:`~._design.filter_settling_time` of ``filt``, measured on first use."""
    key = _filter_key(filt)
    value = _SETTLING.get(key)
    if value is None:
        value = _keep(_SETTLING, key, filter_settling_time(filt))
    return value
