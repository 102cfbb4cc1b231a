"""The desired response y_d = F(r) of a controller that shapes its reference."""

from __future__ import annotations

import hashlib

import numpy as np

from ..filters import DiscreteFilter

__all__ = ["desired_response"]

_DONE: dict[tuple, np.ndarray] = {}
"""Responses already computed, by (filter coefficients, dt, method, r, y0): a tuner's
candidates share the filter and the reference, so y_d is computed once, not once a
candidate (about 8 ms of a 2,000-sample run)."""


def desired_response(filt: DiscreteFilter, r: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """F applied to r_1 ... r_N from rest at ``y0``, with a fresh copy of ``filt``.

    Parameters
    ----------
    filt : DiscreteFilter
        The controller's discretised filter (not disturbed).
    r : numpy.ndarray of shape (N + 1, q)
        Reference on the time grid (row 0 is not used: y_d,0 = y0).
    y0 : numpy.ndarray of shape (q,)

    Returns
    -------
    numpy.ndarray of shape (N + 1, q)
    """
    y0 = np.asarray(y0, dtype=float)
    if r.shape[0] < 2:
        return y0[None, :].copy()
    r = np.ascontiguousarray(r, dtype=float)
    coef = tuple(
        (np.ravel(f.num[0][0]).tobytes(), np.ravel(f.den[0][0]).tobytes()) for f in filt.continuous
    )
    key = (
        coef,
        float(filt.dt),
        str(filt.method),
        r.shape,
        hashlib.sha256(r.tobytes()).digest(),
        y0.tobytes(),
    )
    hit = _DONE.get(key)
    if hit is not None:
        return hit.copy()
    fresh = DiscreteFilter(filt.continuous, filt.dt, method=filt.method)
    fresh.reset(y0)
    # CasADi's kernel: fast, and the same rounding for every horizon
    out = np.vstack([y0, fresh.run_casadi(r[1:], from_rest=False)[:, :, 0]])
    if len(_DONE) >= 16:
        _DONE.pop(next(iter(_DONE)))
    _DONE[key] = out.copy()
    return out
