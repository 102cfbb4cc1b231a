"""PID-like fuzzy logic controllers (Fig. 1.4): PD-, PI- and PID-type Mamdani FLCs.

Inputs are the scaled error ``Ke e`` and its scaled rate ``Kd de/dt`` (or ``-Kd dy/dt``
with ``derivative_on="measurement"``, no derivative kick), each described by 7
complementary triangles NB ... PB on [-1, 1] (clipped outside). The default rule table
is the diagonal (MacVicar-Whelan) one, ``u is term(i + j - 3)``, with min inference,
max aggregation and centroid defuzzification; any :class:`MamdaniSystem` of two inputs
can be given instead. Per channel:

* PD-type: u = Ku FLC(Ke e, Kd de);
* PI-type: u_k = u_{k-1} + Ki dt FLC(Ke e, Kd de) (incremental, accumulated);
* PID-type: the sum of both, sharing one FLC evaluation.

The PI accumulator stops while the output is saturated in the direction it pushes
(anti-windup). The target is the filtered reference v = F(r) (see :mod:`.pid`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..exceptions import InvalidParameterError, NotCompilableError
from ..filters import FilterSpec
from ..fuzzy import LinguisticVariable, MamdaniSystem
from ._baseline_symbolic import PIDFLCBlocks, pidflc_step_function
from ._concurrency import exclusive
from ._limits import ULimit
from ._pid import FilteredReference
from ._step_function import StepFunction

__all__ = ["PIDFLC", "macvicar_whelan"]


def macvicar_whelan(**kwargs: Any) -> MamdaniSystem:
    """The 7 x 7 diagonal rule table on normalised universes (e, de -> u).

    Parameters
    ----------
    **kwargs
        Keyword arguments of :class:`~nimc_toolbox.fuzzy.MamdaniSystem`
        (``implication``, ``defuzzifier``, ...).

    Returns
    -------
    MamdaniSystem
        Inputs ``e`` and ``de``, output ``u``, seven triangles NB ... PB on [-1, 1] each
        and the rule ``u is term(i + j - 3)`` (clipped to the table).
    """
    e = LinguisticVariable.uniform("e", (-1.0, 1.0), 7)
    de = LinguisticVariable.uniform("de", (-1.0, 1.0), 7)
    u = LinguisticVariable.uniform("u", (-1.0, 1.0), 7)
    lab = e.labels
    rules = [
        f"IF e is {lab[i]} and de is {lab[j]} THEN u is {lab[min(6, max(0, i + j - 3))]}"
        for i in range(7)
        for j in range(7)
    ]
    return MamdaniSystem([e, de], u, rules, **kwargs)


@functools.cache
def _default_system() -> MamdaniSystem:
    """:func:`macvicar_whelan`'s table, built once and shared.

    Every PID-FLC without a ``system`` reads it (none writes it), so its compiled
    inference is built once per process.
    """
    return macvicar_whelan()


class PIDFLC(FilteredReference):
    """A PID-like fuzzy logic controller per output channel.

    Parameters
    ----------
    filter : control.TransferFunction or sequence of them
        Reference filter F (the y_d of the comparison).
    kind : {"pd", "pi", "pid"}, default "pid"
    ke, kd, ku, ki : float or sequence of float
        Scaling factors (one per channel or one for all): error, error rate, PD output
        gain, PI accumulation gain.
    n_outputs : int, default 1
    u_limit : float, sequence, or sequence of (low, high) pairs, optional
        Input saturation (:func:`~nimc_toolbox.controllers._limits.input_limits`).
    du_limit : float or sequence of float, optional
        Largest rate of change of each input (units per second).
    derivative_on : {"error", "measurement"}, default "measurement"
    system : MamdaniSystem, optional
        Two-input rule base (default :func:`macvicar_whelan`).
    """

    def __init__(
        self,
        filter: FilterSpec,
        *,
        kind: str = "pid",
        ke: float | Sequence[float] = 1.0,
        kd: float | Sequence[float] = 0.1,
        ku: float | Sequence[float] = 1.0,
        ki: float | Sequence[float] = 0.0,
        n_outputs: int = 1,
        u_limit: ULimit = None,
        du_limit: float | Sequence[float] | None = None,
        derivative_on: str = "measurement",
        system: MamdaniSystem | None = None,
    ) -> None:
        super().__init__(filter, n_outputs, u_limit, du_limit)
        if kind not in ("pd", "pi", "pid"):
            raise InvalidParameterError(f"kind must be 'pd', 'pi' or 'pid', got {kind!r}")
        if derivative_on not in ("error", "measurement"):
            raise InvalidParameterError(
                f"derivative_on must be 'error' or 'measurement', got {derivative_on!r}"
            )
        self.kind = kind
        self.ke, self.kd = self._channels(ke, "ke"), self._channels(kd, "kd")
        self.ku, self.ki = self._channels(ku, "ku"), self._channels(ki, "ki")
        self.derivative_on = derivative_on
        self.system = system if system is not None else _default_system()
        if len(self.system.inputs) != 2:
            raise InvalidParameterError("a PID-like FLC needs a two-input (e, de) rule base")

    def rules_text(self) -> list[str]:
        """The rule base as linguistic rules."""
        return self.system.rules_text()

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
        self._y_prev = y0.copy()
        self._e_prev = None
        self._acc = np.zeros(self.q)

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
        if self.derivative_on == "measurement":
            rate = -(y - self._y_prev) / self.dt
        else:
            rate = (e - (self._e_prev if self._e_prev is not None else e)) / self.dt
        self._y_prev, self._e_prev = y, e
        out = self.system.evaluate(np.column_stack([self.ke * e, self.kd * rate]))
        pd = self.ku * out if self.kind in ("pd", "pid") else 0.0
        acc_new = self._acc + self.ki * self.dt * out if self.kind in ("pi", "pid") else self._acc
        u_raw = pd + acc_new
        u_raw = np.asarray(u_raw, dtype=float) * np.ones(self.q)
        u = self._limit(u_raw)
        limited = u != u_raw
        pushing = limited & (np.sign(acc_new - self._acc) == np.sign(u_raw - u))
        self._acc = np.where(pushing, self._acc, acc_new)
        self._last = {"v": v, "e": e, "u_unsat": u_raw, "saturated": limited}
        return u

    def casadi_step(self) -> StepFunction:
        """Return the step as one CasADi function, from the state the last step left.

        The compiled loop (``simulate(..., engine="casadi")``) and the C export use it;
        the equations are :meth:`step`'s, the rule base's inference is
        :meth:`MamdaniSystem.casadi_function
        <nimc_toolbox.fuzzy.MamdaniSystem.casadi_function>`
        (:mod:`~nimc_toolbox.controllers._baseline_symbolic`).

        Returns
        -------
        StepFunction
            State (xi, y_{k-2}, e_{k-1}, started, accumulator, u_{k-1}, then the gains
            ke, kd, ku, ki); signals ``v``,
            ``e``, ``u_unsat``, ``saturated``; fault 1 where no rule fires (where
            :meth:`step` raises :class:`~nimc_toolbox.exceptions.NumericalError`).

        Raises
        ------
        NotCompilableError
            Before the first :meth:`reset`, or for a rule base with a membership
            function that has no symbolic form.
        """
        if self.discrete_filter is None:
            raise NotCompilableError("casadi_step needs a reset(dt, y0) first")
        started = self._e_prev is not None
        x0 = np.concatenate(
            [
                self.discrete_filter.state,
                self._y_prev,
                self._e_prev if started else np.zeros(self.q),
                [1.0 if started else 0.0],
                self._acc,
                self._u_prev,
            ]
        )
        blocks = PIDFLCBlocks(
            filter_step=self.discrete_filter.casadi_step(),
            inference=self.system.casadi_function("mamdani"),
            ke=self.ke,
            kd=self.kd,
            ku=self.ku,
            ki=self.ki,
            kind=self.kind,
            derivative_on=self.derivative_on,
            dt=self.dt,
            limits=self.limits,
            fault=(
                "NumericalError: no rule of the PID-FLC fires at e = {e} (the output set "
                "is empty); add rules or set default= (compiled step)"
            ),
        )
        return pidflc_step_function(blocks, x0)

    def __repr__(self) -> str:
        limits = f", {self.limits.describe()}" if self.limits.active else ""
        return (
            f"PIDFLC(kind={self.kind!r}, ke={self.ke.tolist()}, kd={self.kd.tolist()}, "
            f"ku={self.ku.tolist()}, ki={self.ki.tolist()}{limits})"
        )
