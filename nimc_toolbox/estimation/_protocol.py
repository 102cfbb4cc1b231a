"""The interchangeable state-estimator block: :class:`StateEstimator`."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["StateEstimator"]


@runtime_checkable
class StateEstimator(Protocol):
    """Estimates of a plant's output and its derivatives from measured samples.

    A controller calls :meth:`reset` at the start of a run and :meth:`update` once per
    sample with the newest measured output y_{k-1} and the input u_{k-1} that acted on
    the hold interval ending there (zero at the first sample). Model-free estimators
    ignore ``u``.

    An estimator may also have ``casadi_update(q) -> (f, x0)``: its update as a CasADi
    function ``f(x, y, u) -> (x_next, X)`` and the state :meth:`reset` left; then a
    NIMC with it compiles (the compiled loop, the C loop, the C export). And it may
    have ``match_bandwidth(lam)``, which a NIMC calls with its inner bandwidth (rad/s)
    before every reset (:class:`KalmanDifferentiator` with ``inner_multiple``).
    """

    order: int
    """n, the plant order: :meth:`update` returns the levels 0 ... n."""

    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Start a run at rest at ``y0`` (array of shape (q,)) with sampling period ``dt``."""
        ...

    def update(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Take the measurement ``y`` (q,) and the last input ``u`` (q,).

        Returns
        -------
        numpy.ndarray of shape (n + 1, q)
            Row i is the estimate of y^(i) at the time of ``y``.
        """
        ...
