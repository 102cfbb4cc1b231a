"""Baselines: a discrete PID and the PID-like fuzzy logic controllers of Fig. 1.4.

Both track the *filtered* reference v = F(r), the same y_d the NIMC loop is judged by:
an NIMC loop is asked to follow y_d, so a fair baseline is asked the same (tracking r
itself would judge it against a target the NIMC loop was never given). They implement
the :class:`~nimc_toolbox.controllers.Controller` protocol, one independent loop per
output channel (output j driven by input j).

Timing: at sample k the controller sees y_{k-1} and v_k and returns u_k, held over
(t_{k-1}, t_k] (the sampling convention, docs/theory/structure.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .._validation import as_real_array, check_int, check_positive
from ..exceptions import InvalidParameterError, NotCompilableError
from ..filters import DiscreteFilter, FilterSpec, transfer_functions
from ._baseline_symbolic import pid_step_function
from ._concurrency import exclusive
from ._iosys import IOSystemExport
from ._limits import ULimit, input_limits
from ._shaping import desired_response
from ._step_function import StepFunction

__all__ = ["PID", "FilteredReference"]


class FilteredReference(IOSystemExport):
    """Shared machinery: the reference filter, per-channel gains, saturation, signals.

    Parameters
    ----------
    filter : FilterSpec
        Reference filter F.
    n_outputs : int
        Number of channels q, >= 1.
    u_limit : float, sequence, or sequence of (low, high) pairs, or None
        Input saturation (:func:`~nimc_toolbox.controllers._limits.input_limits`).
    du_limit : float or sequence of float, optional
        Largest rate of change of each input (units per second).
    """

    def __init__(
        self,
        filter: FilterSpec,
        n_outputs: int,
        u_limit: ULimit,
        du_limit: float | Sequence[float] | None = None,
    ) -> None:
        self._filter_spec = filter
        self.q = check_int(n_outputs, "n_outputs", minimum=1)
        self.limits = input_limits(u_limit, self.q, du_limit)
        self.discrete_filter: DiscreteFilter | None = None

    def _limit(self, u_raw: np.ndarray) -> np.ndarray:
        """The applied input: ``u_raw`` through the magnitude and rate limits."""
        u, _ = self.limits.apply(u_raw, self._u_prev, self.dt)
        self._u_prev = u
        return u

    def _channels(self, value: float | Sequence[float], name: str) -> np.ndarray:
        if value is None:
            raise InvalidParameterError(f"{name} must be a number or one per channel, got None")
        arr = as_real_array(value, name)
        if arr.ndim > 1 or arr.size not in (1, self.q):
            raise InvalidParameterError(
                f"{name} must be one number or one per channel ({self.q}), got shape {arr.shape}"
            )
        return np.broadcast_to(arr.reshape(-1), (self.q,)).copy()

    def _reset_filter(self, dt: float, y0: np.ndarray) -> None:
        spec = self._filter_spec
        if isinstance(spec, DiscreteFilter):
            self.discrete_filter = DiscreteFilter(spec.continuous, dt, method=spec.method)
        else:
            self.discrete_filter = DiscreteFilter(transfer_functions(spec, self.q), dt)
        self.discrete_filter.reset(y0)
        self._last: dict[str, Any] = {}
        self._u_prev = np.zeros(self.q)

    def signals(self) -> Mapping[str, Any]:
        """Signals of the last step.

        ``v`` (the filtered reference), ``e`` = v - y, ``u_unsat`` (the input before the
        limits) and ``saturated`` (a limit acted, per input).
        """
        return self._last

    def desired_output(self, r: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """Compute y_d = F(r) from rest at ``y0``, with a fresh copy of the discretised filter.

        Parameters
        ----------
        r : array_like of shape (N + 1, q)
            The reference on the run's time grid (row 0 is not used).
        y0 : array_like of shape (q,)
            The outputs at rest at the start.

        Returns
        -------
        numpy.ndarray of shape (N + 1, q)
            y_d; row 0 is ``y0``.

        Raises
        ------
        InvalidParameterError
            Before the first :meth:`reset` (the filter is discretised there).
        """
        if self.discrete_filter is None:
            raise InvalidParameterError("desired_output needs a reset(dt, y0) first")
        return desired_response(self.discrete_filter, r, y0)


class PID(FilteredReference):
    """Discrete PID per channel with a filtered derivative, anti-windup and saturation.

    ``u = Kp e + I + D`` with e_k = v_k - y_{k-1}:

    * I_k = I_{k-1} + Ki dt e_k, frozen while the output is saturated and e would push
      it further (conditional integration, an anti-windup);
    * D is on the measurement (no derivative kick): D_k = a D_{k-1} - Kd (1 - a)
      (y_{k-1} - y_{k-2}) / dt with a = Tf / (Tf + dt), a first-order filter of time
      constant ``tf`` (default 5 dt);
    * u is clipped to ``u_limit`` (and its rate to ``du_limit``).

    Parameters
    ----------
    filter : control.TransferFunction or sequence of them
        Reference filter F (the y_d of the comparison).
    kp, ki, kd : float or sequence of float
        Gains, one per channel or one for all.
    n_outputs : int, default 1
    tf : float, optional
        Derivative filter time constant (s).
    u_limit : float, sequence, or sequence of (low, high) pairs, optional
        Input saturation (:func:`~nimc_toolbox.controllers._limits.input_limits`).
    du_limit : float or sequence of float, optional
        Largest rate of change of each input (units per second).
    anti_windup : bool, default True
        Conditional integration while saturated (False: the plain integrator).
    """

    def __init__(
        self,
        filter: FilterSpec,
        kp: float | Sequence[float],
        ki: float | Sequence[float] = 0.0,
        kd: float | Sequence[float] = 0.0,
        *,
        n_outputs: int = 1,
        tf: float | None = None,
        u_limit: ULimit = None,
        du_limit: float | Sequence[float] | None = None,
        anti_windup: bool = True,
    ) -> None:
        super().__init__(filter, n_outputs, u_limit, du_limit)
        self.anti_windup = bool(anti_windup)
        self.kp = self._channels(kp, "kp")
        self.ki = self._channels(ki, "ki")
        self.kd = self._channels(kd, "kd")
        self.tf = None if tf is None else check_positive(tf, "tf")
        if not isinstance(anti_windup, bool):
            raise InvalidParameterError(f"anti_windup must be True or False, got {anti_windup!r}")

    @exclusive
    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Start a run at rest at ``y0``.

        Parameters
        ----------
        dt : float
            Sampling period (s).
        y0 : array_like of shape (q,)
            Initial outputs.
        """
        self.dt = float(dt)
        y0 = np.asarray(y0, dtype=float).reshape(self.q)
        self._reset_filter(self.dt, y0)
        tf = self.tf if self.tf is not None else 5.0 * self.dt
        self._alpha = tf / (tf + self.dt)
        self._i = np.zeros(self.q)
        self._d = np.zeros(self.q)
        self._y_prev = y0.copy()

    @exclusive
    def step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Compute u_k from r_k and y_{k-1}.

        Parameters
        ----------
        r : array_like of shape (q,)
            Reference r_k.
        y : array_like of shape (q,)
            Last measured outputs y_{k-1}.

        Returns
        -------
        numpy.ndarray of shape (q,)
            The input u_k applied to the plant (after the limits).
        """
        y = np.asarray(y, dtype=float).reshape(self.q)
        v = self.discrete_filter.step_unchecked(np.asarray(r, dtype=float).reshape(self.q))[:, 0]
        e = v - y
        a = self._alpha
        self._d = a * self._d - self.kd * (1 - a) * (y - self._y_prev) / self.dt
        self._y_prev = y
        i_new = self._i + self.ki * self.dt * e
        u_raw = self.kp * e + i_new + self._d
        u = self._limit(u_raw)
        limited = u != u_raw
        pushing = limited & (np.sign(e * self.ki) == np.sign(u_raw - u)) & self.anti_windup
        self._i = np.where(pushing, self._i, i_new)  # conditional integration
        self._last = {"v": v, "e": e, "u_unsat": u_raw, "saturated": limited}
        return u

    def casadi_step(self) -> StepFunction:
        """Return the step as one CasADi function, from the state the last step left.

        The compiled loop (``simulate(..., engine="casadi")``) and the C export use it;
        the equations are :meth:`step`'s (:mod:`~nimc_toolbox.controllers._baseline_symbolic`).

        Returns
        -------
        StepFunction
            State (xi, I, D, y_{k-2}, u_{k-1}); signals ``v``, ``e``, ``u_unsat``,
            ``saturated``; no fault.

        Raises
        ------
        NotCompilableError
            Before the first :meth:`reset`.
        """
        if self.discrete_filter is None:
            raise NotCompilableError("casadi_step needs a reset(dt, y0) first")
        x0 = np.concatenate(
            [self.discrete_filter.state, self._i, self._d, self._y_prev, self._u_prev]
        )
        return pid_step_function(
            self.discrete_filter.casadi_step(),
            (self.kp, self.ki, self.kd),
            self._alpha,
            self.dt,
            self.limits,
            self.anti_windup,
            x0,
        )

    def __repr__(self) -> str:
        limits = f", {self.limits.describe()}" if self.limits.active else ""
        return f"PID(kp={self.kp.tolist()}, ki={self.ki.tolist()}, kd={self.kd.tolist()}{limits})"
