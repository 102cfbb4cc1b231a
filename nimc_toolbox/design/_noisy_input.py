"""A controller with a fixed noise sequence added to its inputs: the identification's excitation."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..controllers import Controller, Instrumented, ReferenceShaping

__all__ = ["NoisyInput"]


class NoisyInput:
    """Wrap a controller and add a fixed noise sequence to its inputs (a Controller too).

    Parameters
    ----------
    controller : Controller
        The wrapped controller; its desired output and signals are passed through.
    noise : numpy.ndarray of shape (N, q)
        Added to the wrapped controller's input at steps 1 ... N.
    limits : (low, high) of numpy.ndarray of shape (q,), optional
        The noisy input is clipped to them (the input limits in force).
    """

    def __init__(
        self,
        controller: Controller,
        noise: np.ndarray,
        limits: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self.controller = controller
        self.noise = np.asarray(noise, dtype=float)
        self.limits = limits

    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Reset the wrapped controller; the noise starts again at its first row.

        Parameters
        ----------
        dt : float
            Sampling period (s).
        y0 : array_like of shape (q,)
            Initial outputs.
        """
        self.controller.reset(dt, y0)
        self._k = 0

    def step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The wrapped controller's input plus this step's noise.

        Parameters
        ----------
        r : array_like of shape (q,)
            Reference r_k.
        y : array_like of shape (q,)
            Last measured outputs y_{k-1}.

        Returns
        -------
        numpy.ndarray of shape (q,)
            The wrapped controller's u_k plus row k - 1 of :attr:`noise`.

        Raises
        ------
        IndexError
            After more steps than :attr:`noise` has rows.
        """
        u = self.controller.step(r, y) + self.noise[self._k]
        self._k += 1
        if self.limits is not None:
            u = np.clip(u, *self.limits)
        return u

    def desired_output(self, r: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """The wrapped controller's y_d (r if it does not shape its reference).

        Parameters
        ----------
        r : array_like of shape (N + 1, q)
            The reference on the run's time grid.
        y0 : array_like of shape (q,)
            The outputs at rest at the start.

        Returns
        -------
        numpy.ndarray of shape (N + 1, q)
        """
        if isinstance(self.controller, ReferenceShaping):
            return self.controller.desired_output(r, y0)
        return np.array(r, dtype=float)

    def signals(self) -> Mapping[str, Any]:
        """The wrapped controller's signals of the last step (empty if it has none)."""
        return self.controller.signals() if isinstance(self.controller, Instrumented) else {}
