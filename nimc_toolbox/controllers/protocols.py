"""The two small interfaces that make blocks interchangeable (as do-mpc's ``make_step``).

* An :class:`InverseModel` maps a derivative array ``D`` (shape (q, n + 1): row j is
  (y_j, y_j', ..., y_j^(n))) to the plant input u (shape (q,)): the controller C of the
  NIMC structure. :class:`~nimc_toolbox.controllers.ExactInverse` and
  :class:`~nimc_toolbox.controllers.FuzzyInverse` implement it.
* A :class:`Controller` is reset with the sampling period and the initial outputs, then
  called once per sample with r_k and the last measured outputs y_{k-1} (DESIGN.md:
  "Sampling and timing"), and closed with the final outputs, when it returns its
  internal signals for plots. A controller that shapes its reference with a filter
  exposes it as ``discrete_filter`` after ``reset``, so the run's y_d is that filter
  applied to r.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Controller", "InverseModel"]


@runtime_checkable
class InverseModel(Protocol):
    """u = C(D): an exact or learned inverse of the plant (eq 3.8, 3.26)."""

    n_outputs: int
    """q, the number of plant outputs (and inputs)."""
    order: int
    """n, the highest output derivative the model takes."""

    def __call__(self, D: np.ndarray) -> np.ndarray:
        """Input for derivative array ``D`` of shape (q, n + 1); returns shape (q,)."""
        ...


@runtime_checkable
class Controller(Protocol):
    """A discrete controller run by :func:`~nimc_toolbox.simulate`."""

    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Start a run with sampling period ``dt`` and initial outputs ``y0`` (shape (q,))."""
        ...

    def step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Input u_k from the reference r_k and the last measured outputs y_{k-1}."""
        ...

    def finish(self, y: np.ndarray) -> dict[str, np.ndarray]:
        """End the run with the last measured outputs y_N; return the internal signals
        recorded since ``reset``, one row per step (k = 1 ... N)."""
        ...
