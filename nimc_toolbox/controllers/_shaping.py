"""The desired response y_d = F(r) of a controller that shapes its reference."""

from __future__ import annotations

import numpy as np

from ..filters import DiscreteFilter

__all__ = ["desired_response"]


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
    fresh = DiscreteFilter(filt.continuous, filt.dt, method=filt.method)
    fresh.reset(y0)
    # CasADi's kernel: fast, and the same rounding for every horizon
    return np.vstack([y0, fresh.run_casadi(r[1:], from_rest=False)[:, :, 0]])
