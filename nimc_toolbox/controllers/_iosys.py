"""Controllers as python-control systems: a discrete-time ``NonlinearIOSystem`` per controller.

:func:`controller_iosys` wraps a :class:`~nimc_toolbox.controllers.Compilable`
controller's symbolic step (:class:`~nimc_toolbox.controllers.StepFunction`) as

    x[j + 1] = f(x[j], r[j], y[j]),      u[j] = g(x[j], r[j], y[j])

with sample time dt, inputs ``r_<output>`` and the plant's output names, outputs the
plant's input names, and the controller's whole state (filter, past outputs, previous
command; for an adaptive controller its parameters too) as the system state. Placed in
``control.interconnect`` with a sampled plant (:meth:`Stepper.to_iosys
<nimc_toolbox.plants.Stepper.to_iosys>`), it closes the same loop as
:func:`~nimc_toolbox.simulate`, with one difference of bookkeeping: the toolbox's sample
k feeds r_k with y_{k-1}, so python-control's step j gets the reference of sample
j + 1 (``U = r[1:]``).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import control
import numpy as np

from ..exceptions import (
    InvalidParameterError,
    NotCompilableError,
    NotInvertibleError,
    NumericalError,
)
from ..plants import python_function
from ._protocols import Compilable

__all__ = ["IOSystemExport", "controller_iosys"]


def controller_iosys(
    controller: Any,
    dt: float,
    y0: Sequence[float] | np.ndarray | None = None,
    *,
    outputs: Sequence[str] | None = None,
    inputs: Sequence[str] | None = None,
    name: str | None = None,
) -> control.NonlinearIOSystem:
    """A controller as a discrete-time python-control system (see the module docstring).

    The controller itself is not touched: a copy is reset at ``dt`` and ``y0``.

    Parameters
    ----------
    controller : Compilable
        A controller with ``casadi_step()`` (NIMC, PID, PID-FLC).
    dt : float
        Sampling period (s).
    y0 : array_like of shape (q,), optional
        The outputs the controller starts at rest at (default zeros).
    outputs : sequence of str, optional
        The plant's output names (the controller's measured inputs); default
        ``y[0]``, ``y[1]``, ...
    inputs : sequence of str, optional
        The plant's input names (the controller's outputs); default ``u[0]``, ...
    name : str, optional
        The system's name; default the controller's class name.

    Returns
    -------
    control.NonlinearIOSystem
        Discrete-time (``dt``); its attribute ``initial_state`` (numpy.ndarray of shape
        (n_states,)) is the state after the reset, to pass as its part of ``X0``.

    Raises
    ------
    NotCompilableError
        If the controller has no symbolic step.
    InvalidParameterError
        If the names do not match the controller's number of channels.
    """
    if not isinstance(controller, Compilable):
        raise NotCompilableError(
            f"{type(controller).__name__} has no casadi_step(), so it has no python-control form"
        )
    c = copy.deepcopy(controller)
    if y0 is None:
        q = getattr(c, "q", None)
        if not isinstance(q, int):
            raise InvalidParameterError(
                f"give y0: the number of channels of {type(controller).__name__} is not known"
            )
        start = np.zeros(q)
    else:
        start = np.asarray(y0, dtype=float).ravel()
        q = getattr(c, "q", None)
        if isinstance(q, int) and start.size != q:
            raise InvalidParameterError(
                f"y0 must hold one value per output ({q}), got {np.asarray(y0).tolist()!r}"
            )
    c.reset(dt, start)
    step = c.casadi_step()
    if step.check is not None:  # e.g. the unrolled Newton inverse of a non-affine plant
        raise NotCompilableError(
            f"{type(controller).__name__}'s compiled step is checked against the Python path "
            "after every run (an exact inverse that solves f = 0 by Newton's method); it has "
            "no python-control form"
        )
    if step.data is not None:
        raise NotCompilableError(
            f"{type(controller).__name__}'s step reads a recorded sequence; it has no "
            "python-control form"
        )
    q = step.function.size1_in(1)
    outputs = [f"y[{j}]" for j in range(q)] if outputs is None else list(outputs)
    inputs = [f"u[{j}]" for j in range(q)] if inputs is None else list(inputs)
    if len(outputs) != q or len(inputs) != q:
        raise InvalidParameterError(
            f"the controller has {q} channel{'s' if q > 1 else ''}: give {q} output and "
            f"{q} input name{'s' if q > 1 else ''}, got "
            f"outputs={outputs!r}, inputs={inputs!r}"
        )
    f = step.function
    if step.expand:  # not for the adaptive step, whose L x L update is slower as SX
        try:
            f = f.expand()
        except RuntimeError:  # a block that is not SX (an integrator in the internal model)
            pass

    fast = _python_step(f)
    last: list[Any] = [None, None]  # python-control asks for the update and the output
    # at the same (x, w), and for the outputs more than once a step: evaluated once

    def evaluate(x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float).ravel()
        w = np.asarray(w, dtype=float).ravel()
        key = (x.tobytes(), w.tobytes())
        if last[0] == key:
            return last[1]
        try:
            if fast is None:
                raise NumericalError("no translated step")
            wl = w.tolist()
            x_next, u, signals, (fault,) = fast(x.tolist(), wl[:q], wl[q:])
        except NumericalError:  # e.g. a division by zero: CasADi's call flags the fault
            x_next, u, signals, fault = f(x, w[:q], w[q:])
        code = int(fault)
        if code:
            raise NotInvertibleError(step.fault_message(code, np.asarray(signals).ravel()))
        out = np.asarray(x_next, dtype=float).ravel(), np.asarray(u, dtype=float).ravel()
        last[0], last[1] = key, out
        return out

    def updfcn(t: float, x: np.ndarray, w: np.ndarray, params: dict) -> np.ndarray:
        return evaluate(x, w)[0]

    def outfcn(t: float, x: np.ndarray, w: np.ndarray, params: dict) -> np.ndarray:
        return evaluate(x, w)[1]

    system = control.nlsys(
        updfcn,
        outfcn,
        inputs=[f"r_{n}" for n in outputs] + outputs,
        outputs=inputs,
        states=step.state_labels(outputs, inputs),
        dt=dt,
        name=name or type(controller).__name__,
    )
    system.initial_state = step.x0.copy()
    return system


def _python_step(f: Any) -> Any:
    """The step as straight-line Python (``plants``' translation of SX), or None.

    A CasADi call from Python costs 10-25 µs; the translated step skips it. Steps that
    are not SX or use an operation the translation lacks keep the CasADi call.
    """
    if not f.is_a("SXFunction"):
        return None
    try:
        return python_function(f)
    except (NotImplementedError, TypeError, ValueError):
        return None


class IOSystemExport:
    """Adds ``to_iosys(dt)`` to a :class:`~nimc_toolbox.controllers.Compilable` controller."""

    def to_iosys(
        self,
        dt: float,
        y0: Sequence[float] | np.ndarray | None = None,
        *,
        outputs: Sequence[str] | None = None,
        inputs: Sequence[str] | None = None,
    ) -> control.NonlinearIOSystem:
        """Return the controller as a discrete-time ``control.NonlinearIOSystem``.

        See :func:`controller_iosys` (inputs ``r_<output>`` and the outputs, output the
        inputs, the controller's state).

        Parameters
        ----------
        dt : float
            Sampling period (s).
        y0 : array_like of shape (q,), optional
            Outputs at rest at the start (default zeros).
        outputs, inputs : sequence of str, optional
            The plant's output and input names.

        Returns
        -------
        control.NonlinearIOSystem
        """
        name = type(self).__name__.lower()
        return controller_iosys(self, dt, y0, outputs=outputs, inputs=inputs, name=name)
