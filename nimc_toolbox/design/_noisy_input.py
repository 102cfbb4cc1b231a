"""A controller with a fixed noise sequence added to its inputs: the identification's excitation."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from ..controllers import Controller, Instrumented, ReferenceShaping, StepFunction
from ..exceptions import NotCompilableError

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

    def casadi_step(self) -> StepFunction:
        """The wrapped controller's step with the noise added (the compiled loop).

        The noise rows after the ones :meth:`step` used are the step's ``data``
        (:class:`~nimc_toolbox.controllers.StepFunction`): row k - 1 enters at sample k,
        then u_k + noise is clipped to :attr:`limits`, as :meth:`step` does.

        Returns
        -------
        StepFunction

        Raises
        ------
        NotCompilableError
            If the wrapped controller has no ``casadi_step`` (or it raises), or its step
            reads data of its own.
        """
        make = getattr(self.controller, "casadi_step", None)
        if make is None:
            raise NotCompilableError(
                f"the wrapped {type(self.controller).__name__} has no casadi_step()"
            )
        inner = make()
        if inner.data is not None or inner.staged is not None:
            raise NotCompilableError(
                "the wrapped controller's step reads data of its own or is staged (the "
                "adaptive NIMC's C loop): the noisy loop runs on the Python path"
            )
        f = inner.function
        q = f.size1_out(1)
        x, r, y = (ca.MX.sym(name, f.size1_in(i)) for i, name in enumerate("xry"))
        w = ca.MX.sym("w", q)
        x_next, u, sig, fault = f(x, r, y)
        u = u + w
        if self.limits is not None:  # np.clip: min(max(u, low), high)
            low, high = (np.asarray(v, dtype=float).reshape(q) for v in self.limits)
            u = ca.fmin(ca.fmax(u, ca.DM(low)), ca.DM(high))
        step = ca.Function(
            "noisy_step",
            [x, r, y, w],
            [x_next, u, sig, fault],
            ["x", "r", "y", "w"],
            ["x_next", "u", "signals", "fault"],
        )
        return dataclasses.replace(inner, function=step, data=self.noise[self._k :].copy())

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
