"""Estimators by name, for :func:`~nimc_toolbox.compare`, sweeps and the command line."""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidParameterError
from ..plants import Plant
from ._ekf import ExtendedKalman
from ._kalman import KalmanDifferentiator
from ._protocol import StateEstimator
from ._window import SavitzkyGolay

__all__ = ["ESTIMATORS", "make_estimator"]

ESTIMATORS = ("finite-difference", "savitzky-golay", "kalman", "ekf")
"""The named estimators of :func:`make_estimator`."""

SAVGOL_WINDOW = 30
"""Samples of the named Savitzky–Golay window (benchmarks/noise_sensitivity.py: on the
Table 4.2 pendulum at sd 1e-3 rad it cut the exact NIMC's chatter from 0.85 to 0.43)."""

KALMAN_BANDWIDTH = 0.3
"""ωΔt of the named Kalman differentiator in a controller without an inner loop (the
NMPC: at sd 1e-3 rad on the Table 4.2 pendulum it kept MSE 6.0e-6 and the input peak
2.56, against 3.1e-5 and 6.33 with finite differences)."""

KALMAN_INNER_MULTIPLE = 2.0
"""In a NIMC the named Kalman differentiator follows the inner loop: ω = 2 λ
(docs/sensors.md: 3 and 4 times λ passed more noise, ω = λ diverged once the inverse
was accurate)."""


def make_estimator(
    name: str | StateEstimator | None,
    order: int,
    *,
    model: Plant | None = None,
    noise_sd: float | np.ndarray | None = None,
) -> StateEstimator | None:
    """A fresh estimator of a named kind (or the given one; None stays None).

    Parameters
    ----------
    name : {"finite-difference", "savitzky-golay", "kalman", "ekf"}, StateEstimator or None
        "finite-difference" and None give None: the controllers' own default, which is
        the finite difference.
    order : int
        Plant order.
    model : Plant, optional
        The design model ("ekf" needs it).
    noise_sd : float or array, optional
        The sensor's noise level ("ekf" needs it; e.g. from
        :func:`~nimc_toolbox.estimation.estimate_noise_sd`).

    Returns
    -------
    StateEstimator or None
    """
    if name is None or name == "finite-difference":
        return None
    if isinstance(name, StateEstimator):
        return name
    if name == "savitzky-golay":
        return SavitzkyGolay(order, SAVGOL_WINDOW)
    if name == "kalman":
        return KalmanDifferentiator(
            order, bandwidth_samples=KALMAN_BANDWIDTH, inner_multiple=KALMAN_INNER_MULTIPLE
        )
    if name == "ekf":
        if model is None or noise_sd is None:
            raise InvalidParameterError("estimator 'ekf' needs the design model and noise_sd")
        return ExtendedKalman(model, noise_sd)
    raise InvalidParameterError(
        f"estimator must be one of {list(ESTIMATORS)} or a StateEstimator, got {name!r}"
    )
