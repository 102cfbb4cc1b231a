"""State estimators and sensor models.

* :class:`StateEstimator`: the protocol (``reset(dt, y0)``, ``update(y, u)`` -> the
  output and its derivatives up to the plant order), interchangeable in
  :class:`~nimc_toolbox.controllers.NIMC` and :class:`~nimc_toolbox.controllers.NMPC`;
* :class:`FiniteDifference` (the polynomial through the newest n + 1 samples, the
  controllers' default), :class:`SavitzkyGolay` (a least-squares window),
  :class:`KalmanDifferentiator` (model-free, a stationary Kalman filter on a chain of
  integrators) and :class:`ExtendedKalman` (on the plant's CasADi model);
* :func:`estimate_noise_sd`: the noise level of a measured signal;
* :func:`measurement_noise`, :func:`quantize`: the sensor model of
  :func:`~nimc_toolbox.simulate`.
"""

from ._ekf import ExtendedKalman
from ._kalman import KalmanDifferentiator, chain_model, kalman_gain
from ._names import ESTIMATORS, make_estimator
from ._noise import MAD_TO_SD, estimate_noise_sd
from ._protocol import StateEstimator
from ._sensor import NoiseSpec, measurement_noise, quantization_steps, quantize
from ._window import FiniteDifference, SavitzkyGolay, polynomial_weights, window_error_bound

__all__ = [
    "ESTIMATORS",
    "MAD_TO_SD",
    "ExtendedKalman",
    "FiniteDifference",
    "KalmanDifferentiator",
    "NoiseSpec",
    "SavitzkyGolay",
    "StateEstimator",
    "chain_model",
    "estimate_noise_sd",
    "kalman_gain",
    "make_estimator",
    "measurement_noise",
    "polynomial_weights",
    "quantization_steps",
    "quantize",
    "window_error_bound",
]
