"""§3.8's adaptive strategy with RLS on a fuzzy inverse, as CasADi blocks of the NIMC step.

The same per-sample decisions as :class:`~nimc_toolbox.controllers.AdaptiveStrategy`
(:class:`~nimc_toolbox.controllers.StabilityMonitor`,
:class:`~nimc_toolbox.controllers._learning.LearningPairs`, one
:func:`~nimc_toolbox.fuzzy.rls_update` step of every FBF model of a
:class:`~nimc_toolbox.controllers.FuzzyInverse`), written with ``if_else`` so that an
adaptive run is one ``mapaccum`` like a fixed one
(:func:`~nimc_toolbox.controllers._nimc_symbolic.nimc_step_function` composes them):

    before(s, d_{k-1}, y_{k-1}) -> (s', a_k, theta_k)   learning pair, monitor, RLS
    inverse(D_k, theta_k) -> (u_k, fault)               u_i = p_i(D_k)^T theta_i
    after(s', e_k, u_k, limited_k) -> s''               e_k and u_k kept for later

The law's state s, in order: the monitor (a, samples of hold left, "large", "adapting",
maxd, maxe), e_{k-1}, the learning window of measured outputs (oldest first, row by
row), the lead + 1 newest inputs (oldest first) and their "usable" flags (with
``Adaptation(pairs="filter")`` these three blocks are the state-variable filter's,
:mod:`~nimc_toolbox.controllers._pair_filter_symbolic`), then per FBF
model theta (L), the covariance Q (L x L, column by column: it is symmetric, and it is
updated by the very formula of ``rls_update``, ``(Q - a a^T) / lam`` with
``a = Q p / sqrt(lam + p^T Q p)``, so it stays as symmetric as the Python path keeps
it) and the counters ``n_updates_``, ``n_windup_``.

The RLS update runs only at samples that adapt (a CasADi ``conditional``), with its
wind-up safeguard (the constant-trace forgetting factor of ``rls_update``; no warning
is emitted per step on this path: ``n_windup_`` counts it, and the write-back warns once
after the run with the count). A covariance that lost positive
definiteness is a fault that ends the run at the sample where the Python path raises
:class:`~nimc_toolbox.exceptions.NumericalError`.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import casadi as ca
import numpy as np

from ..exceptions import NotCompilableError, RLSWindupWarning
from ..fuzzy import windup_message
from ._adaptation import Adaptation, Event, EventKind, ResetMode
from ._fuzzy_inverse import FuzzyInverse
from ._learning import LearningPairs
from ._pair_filter import FilteredPairs
from ._pair_filter_symbolic import SymbolicPairFilter
from ._step_function import RLSBlock, SignalSlot, split_state
from ._strategy import AdaptiveStrategy

__all__ = ["EVENT_PCF", "N_MONITOR", "SymbolicStrategy"]

N_MONITOR = 6
"""Entries of the monitor's state: a, hold left, large, adapting, maxd, maxe."""

EVENT_PCF = "_event_pcf"
"""A signal of the compiled step only: the pcf at the sample's decisions (before a reset
of the maxima), which :class:`~nimc_toolbox.controllers.Event` records; the write-back
(:meth:`SymbolicStrategy.write_back`) removes it from the recorded signals."""

RLS_FAULT = (
    "NumericalError: RLS breakdown: p^T Q p is negative or not finite (Q is no longer "
    "positive definite); reset Q (compiled step)"
)
"""Fault message of a covariance that lost positive definiteness."""


class SymbolicStrategy:
    """The adaptive strategy's blocks for the NIMC step (see the module docstring).

    Parameters
    ----------
    law : AdaptiveStrategy
        The law after its ``reset`` (its monitor, learning window and last e are read).
    inverse : FuzzyInverse
        The run's adapted copy of the inverse (its theta and Q are the start).
    q, n : int
        Outputs and plant order.
    """

    def __init__(self, law: AdaptiveStrategy, inverse: FuzzyInverse, q: int, n: int) -> None:
        self.settings: Adaptation = law.effective_settings  # one scale folded in
        self.q, self.n = q, n
        pairs = law.pairs
        self.filtered: SymbolicPairFilter | None = None
        if isinstance(pairs, FilteredPairs):
            self.filtered = SymbolicPairFilter(pairs, q)
        elif not isinstance(pairs, LearningPairs):
            raise NotCompilableError(
                f"learning pairs {type(pairs).__name__} are not part of the compiled step"
            )
        else:
            self.W = pairs.weights
            self.lead = pairs.lead
            self.window = self.W.shape[1]
        self.can_learn = law.can_learn
        self.input_range = getattr(law, "input_range", None)  # input_guard's (q, 2)
        self.rules = [int(L) for L in inverse.n_rules]
        self.lam = float(self.settings.forgetting)
        self.scale = np.asarray(law.scale, dtype=float)  # the run's output scale s_i
        self.inverse_scale = np.asarray(law.inverse_scale, dtype=float)
        self.max_trace = [m.max_trace_ for m in inverse.models]
        self.structure = inverse.structure
        D = ca.SX.sym("D", q, n + 1)
        self.basis = [
            ca.Function(
                f"fbf_basis_{i}",
                [D],
                [m.basis_symbolic(ca.vertcat(*[D[j, lv] for j, lv in s]))],
                ["D"],
                ["p"],
            )
            for i, (m, s) in enumerate(zip(inverse.models, self.structure, strict=True))
        ]
        self.x0 = self._initial_state(law, inverse)
        self._monitor = self._monitor_function()
        self._rls = [self._rls_function(i) for i in range(len(self.rules))]

    # ------------------------------------------------------------------ layout
    @property
    def n_states(self) -> int:
        """Size of the law's state."""
        return int(self.x0.size)

    def _sizes(self, staged: bool = False) -> list[int]:
        if self.filtered is not None:
            sizes = [N_MONITOR, self.q, *self.filtered.sizes]
        else:
            q, m = self.q, self.lead + 1
            sizes = [N_MONITOR, q, self.window * q, m * q, m]
        for L in self.rules:
            sizes += [L, 0 if staged else L * L, 2]
        return sizes

    def _split(self, s: Any, staged: bool = False) -> list[Any]:
        return split_state(s, self._sizes(staged))

    def staged_layout(self, offset: int, full_offset: int) -> tuple[np.ndarray, list[RLSBlock]]:
        """Where the staged state (the law's state without the covariances) sits.

        Parameters
        ----------
        offset, full_offset : int
            Where the law's state starts in the step's staged and in its full state.

        Returns
        -------
        kept : numpy.ndarray of int
            Indices (in the full state) of the law's staged entries.
        blocks : list of RLSBlock
            The models' RLS blocks (request offsets as :meth:`observe` lays them out).
        """
        sizes = self._sizes()
        head = sum(sizes[:5])
        kept = list(range(full_offset, full_offset + head))
        pos, full, cov, req = offset + head, full_offset + head, 0, 0
        blocks = []
        for i, L in enumerate(self.rules):
            kept += range(full, full + L)
            kept += range(full + L + L * L, full + L + L * L + 2)
            blocks.append(
                RLSBlock(
                    n_params=L,
                    forgetting=self.lam,
                    max_trace=float(self.max_trace[i]),
                    theta_at=pos,
                    counts_at=pos + L,
                    request_at=req,
                    cov_at=cov,
                    full_at=full + L,
                )
            )
            pos += L + 2
            full += L + L * L + 2
            cov += L * L
            req += L + 2
        return np.asarray(kept, dtype=int), blocks

    def _initial_state(self, law: AdaptiveStrategy, inverse: FuzzyInverse) -> np.ndarray:
        mon = law.monitor
        parts = [
            np.array([mon.a, mon.hold_left, mon.large, mon.adapting, mon.maxd, mon.maxe], float),
            law.last_error.reshape(self.q),
        ]
        if self.filtered is not None:
            parts += self.filtered.initial(law.pairs)
        else:
            m = self.lead + 1
            recent = ([None] * m + law.pairs.inputs)[-m:]
            parts += [
                law.pairs.outputs.ravel(),
                np.concatenate([np.zeros(self.q) if u is None else u for u in recent]),
                np.array([0.0 if u is None else 1.0 for u in recent]),
            ]
        for model in inverse.models:
            parts += [
                np.asarray(model.theta_, dtype=float).ravel(),
                np.asarray(model.Q_, dtype=float).ravel(order="F"),
                np.array([model.n_updates_, model.n_windup_], dtype=float),
            ]
        return np.concatenate(parts)

    # ------------------------------------------------------------------ monitor
    def _monitor_function(self) -> ca.Function:
        """StabilityMonitor.observe and updated() as one SX function."""
        s, q = self.settings, self.q
        mon = ca.SX.sym("mon", N_MONITOR)
        d, e = ca.SX.sym("d", q), ca.SX.sym("e", q)
        pair_ok = ca.SX.sym("pair_ok")
        a, hold, large_prev, adapting_prev, maxd, maxe = (mon[i] for i in range(N_MONITOR))
        floor = s.maxe_floor or 0.0
        unit = bool(np.all(self.inverse_scale == 1.0))
        w = ca.DM(self.inverse_scale)  # relative units (Adaptation.scale), as the Python path
        dn = d if unit else d * w
        en = e if unit else e * w
        dmax = _max_abs(dn)
        maxd = ca.fmax(maxd, dmax)
        maxe = ca.fmax(maxe, _max_abs(en))
        pcf = maxd / ca.fmax(maxe, floor)
        holding = hold > 0
        hold = ca.if_else(holding, hold - 1, hold)
        a = ca.if_else(ca.logic_and(holding, hold == 0), 1.0, a)
        limit = ca.if_else(holding, 1.0 + 1e-9, 1.0)
        if s.reduce_a:
            check = 1 if s.recheck else ca.logic_not(holding)
            fail = ca.logic_and(check, a * pcf * s.K >= limit)
            a = ca.if_else(fail, 1.0 / (pcf * s.K), a)
            hold = ca.if_else(fail, float(s.hold_steps), hold)
        else:
            fail = ca.SX(0)
        if s.error_threshold is not None:
            large = dmax > s.error_threshold
        else:
            large = ca.SX(0)
        new_large = ca.logic_and(large, ca.logic_not(large_prev))
        adapt = ca.logic_and(s.learn, ca.logic_or(large, hold > 0))
        if s.dead_zone is not None:  # within the noise level: nothing to learn
            adapt = ca.logic_and(adapt, dmax > s.dead_zone)
        end = ca.logic_and(ca.logic_and(adapting_prev, ca.logic_not(adapt)), hold == 0)
        mask = (
            fail * EventKind.STABILITY.bit
            + new_large * EventKind.LARGE_ERROR.bit
            + end * EventKind.EPISODE_END.bit
        )
        event_pcf = pcf
        reset = end if s.reset is ResetMode.EPISODE else ca.SX(0)
        update = ca.logic_and(adapt, pair_ok) if self.can_learn else ca.SX(0)
        if s.reset is ResetMode.UPDATE:
            reset = ca.logic_or(reset, update)
        maxd = ca.if_else(reset, s.maxd0, maxd)
        maxe = ca.if_else(reset, s.maxe0, maxe)
        pcf = maxd / ca.fmax(maxe, floor)
        mon_next = ca.vertcat(a, hold, large, adapt, maxd, maxe)
        return ca.Function(
            "adaptive_monitor",
            [mon, d, e, pair_ok],
            [mon_next, a, pcf, adapt, mask, event_pcf, update],
            ["mon", "d", "e", "pair_ok"],
            ["mon_next", "a", "pcf", "adapting", "event_mask", "event_pcf", "update"],
        )

    # ------------------------------------------------------------------ RLS
    def _rls_function(self, i: int) -> ca.Function:
        """``rls_update`` of model i, or the unchanged model when not updating (a switch)."""
        L, lam, max_trace = self.rules[i], self.lam, self.max_trace[i]
        theta = ca.MX.sym("theta", L)
        Q = ca.MX.sym("Q", L, L)
        p = ca.MX.sym("p", L)
        y = ca.MX.sym("y")
        qp = ca.mtimes(Q, p)
        r = ca.dot(p, qp)
        acted: Any = ca.MX(0)
        lam_t: Any = ca.MX(lam)
        if lam < 1.0 and math.isfinite(max_trace):
            tr = ca.trace(Q)
            qq = ca.dot(qp, qp)
            T = max_trace
            acted = (tr - qq / (lam + r)) / lam > T
            b = T * r - tr
            disc = b * b - 4.0 * T * (qq - tr * r)
            root = (-b + ca.sqrt(ca.fmax(disc, 0.0))) / (2.0 * T)
            lam_t = ca.if_else(acted, ca.fmin(1.0, ca.fmax(lam, root)), lam)
        den = lam_t + r
        err = y - ca.dot(p, theta)
        theta_next = theta + qp * (err / den)
        a = qp * (1.0 / ca.sqrt(den))
        Q_next = ca.mac(-a, a.T, Q)
        if lam < 1.0:
            Q_next = Q_next * (1.0 / lam_t)
        bad = ca.logic_not(ca.logic_and(r >= 0, r - r == 0))
        names_in = ["theta", "Q", "p", "y"]
        names_out = ["theta_next", "Q_next", "acted", "bad"]
        update = ca.Function(
            f"rls_update_{i}",
            [theta, Q, p, y],
            [theta_next, Q_next, acted, bad],
            names_in,
            names_out,
        )
        keep = ca.Function(
            f"rls_keep_{i}",
            [theta, Q, p, y],
            [theta, Q, ca.MX(0), ca.MX(0)],
            names_in,
            names_out,
        )
        return ca.Function.conditional(f"rls_{i}", [keep], update)

    # ------------------------------------------------------------------ the step
    def observe(
        self, s: ca.MX, d: ca.MX, y: ca.MX, staged: bool = False
    ) -> tuple[ca.MX, ca.MX, dict[str, Any], ca.MX]:
        """Learning pair and monitor of sample k: everything of :meth:`before` but RLS.

        Parameters
        ----------
        s : casadi.MX of shape (n_states, 1)
            The law's state (without the covariances if ``staged``).
        d, y : casadi.MX of shape (q, 1)
            d_{k-1} and y_{k-1}.
        staged : bool, default False
            The state layout of :class:`~nimc_toolbox.controllers._step_function.StagedStep`.

        Returns
        -------
        s_mid : casadi.MX
            The state with the monitor and the learning window moved on (the models as
            they were).
        a : casadi.MX
            The gain for e_k.
        signals : dict of str to casadi.MX
            ``pcf``, ``adapting``, ``event_mask``, :data:`EVENT_PCF` and ``rls_update``
            (an RLS step was asked for).
        request : casadi.MX
            Per model (flag, target, p (L)): the RLS step to take (flag 1: update).
        """
        mon, e_prev, ybuf, ubuf, ok, *models = self._split(s, staged)
        if self.filtered is not None:
            (ybuf, ubuf, ok), D_pair, u_pair, pair_ok = self.filtered.observe(ybuf, ubuf, ok, y)
            window = ybuf
        else:
            q, w = self.q, self.window
            Y = ca.reshape(ybuf, q, w).T  # (window, q), oldest first
            Y = ca.vertcat(Y[1:, :], y.T) if w > 1 else y.T
            D_pair = ca.mtimes(ca.DM(self.W), Y).T  # (q, n + 1)
            u_pair = ubuf[:q]
            pair_ok = ok[0]
            window = ca.vec(Y.T)
        mon_next, a, pcf, adapting, mask, event_pcf, update = self._monitor(mon, d, e_prev, pair_ok)
        flag = ca.if_else(update, 1, 0)
        request = ca.vertcat(
            *[ca.vertcat(flag, u_pair[i], self.basis[i](D_pair)) for i in range(len(self.rules))]
        )
        s_mid = ca.vertcat(mon_next, e_prev, window, ubuf, ok, *models)
        signals = {
            "pcf": pcf,
            "adapting": adapting,
            "event_mask": mask,
            EVENT_PCF: event_pcf,
            "rls_update": update,
        }
        return s_mid, a, signals, request

    def learn(self, s: ca.MX, request: ca.MX) -> tuple[ca.MX, ca.MX]:
        """The RLS steps :meth:`observe` asked for, with CasADi's matrix operations.

        Parameters
        ----------
        s : casadi.MX of shape (n_states, 1)
            :meth:`observe`'s ``s_mid`` (full layout).
        request : casadi.MX
            :meth:`observe`'s request.

        Returns
        -------
        s_next : casadi.MX
        fault : casadi.MX
            1 where an RLS step broke down, else 0.
        """
        head, *models = split_state(s, [sum(self._sizes()[:5]), *self._sizes()[5:]])
        parts = [head]
        fault: Any = ca.MX(0)
        pos = 0
        for i, L in enumerate(self.rules):
            theta, Q_flat, counts = models[3 * i : 3 * i + 3]
            flag, target, p = request[pos], request[pos + 1], request[pos + 2 : pos + 2 + L]
            pos += L + 2
            Q = ca.reshape(Q_flat, L, L)
            theta_n, Q_n, acted, bad = self._rls[i](flag, theta, Q, p, target)
            counts_n = counts + ca.vertcat(flag, acted)
            parts += [theta_n, ca.vec(Q_n), counts_n]
            fault = ca.logic_or(fault, bad)
        return ca.vertcat(*parts), fault

    def before(self, s: ca.MX, d: ca.MX, y: ca.MX) -> tuple[ca.MX, ca.MX, dict[str, Any], Any]:
        """Learning pair, monitor and RLS of sample k (:meth:`observe`, then :meth:`learn`).

        Parameters
        ----------
        s : casadi.MX of shape (n_states, 1)
        d, y : casadi.MX of shape (q, 1)
            d_{k-1} and y_{k-1}.

        Returns
        -------
        s_mid : casadi.MX
            The state after the update (e and u of this sample not yet stored).
        a : casadi.MX
            The gain for e_k.
        signals : dict of str to casadi.MX
            ``pcf``, ``adapting``, ``event_mask``, :data:`EVENT_PCF` and ``rls_update``
            (an RLS step was asked for).
        fault : casadi.MX
            1 where an RLS step broke down, else 0.
        """
        s_mid, a, signals, request = self.observe(s, d, y)
        s_next, fault = self.learn(s_mid, request)
        return s_next, a, signals, fault

    def inverse(self, s: ca.MX, D: ca.MX, staged: bool = False) -> tuple[ca.MX, ca.MX]:
        """u_i = p_i(D)^T theta_i with the thetas of ``s`` (after :meth:`before`).

        Parameters
        ----------
        s : casadi.MX of shape (n_states, 1)
        D : casadi.MX of shape (q, n + 1)

        Returns
        -------
        u : casadi.MX of shape (q, 1)
        fault : casadi.MX
            1 where an entry of u is not finite.
        """
        models = self._split(s, staged)[5:]
        outs = [ca.dot(self.basis[i](D), models[3 * i]) for i in range(len(self.rules))]
        u = ca.vertcat(*outs)
        bad = ca.logic_not(ca.sum1(u - u) == 0)
        return u, ca.if_else(bad, 1, 0)

    def after(self, s: ca.MX, e: ca.MX, u: ca.MX, limited: ca.MX, staged: bool = False) -> ca.MX:
        """Keep e_k for the monitor and u_k (usable unless a limit acted) for learning.

        With ``input_guard`` a u_k outside the plant's input range is not usable either.

        Parameters
        ----------
        s : casadi.MX of shape (n_states, 1)
        e, u : casadi.MX of shape (q, 1)
        limited : casadi.MX of shape (q, 1)
            1 where a limit acted on u_k.

        Returns
        -------
        casadi.MX of shape (n_states, 1)
        """
        q = self.q
        mon, _, ybuf, ubuf, ok, *models = self._split(s, staged)
        usable = ca.logic_not(ca.sum1(limited) > 0)
        rng = self.input_range
        if rng is not None:  # input_guard: an input outside the plant's range is not learned
            for j in range(q):  # finite sides only (no inf constant in generated C)
                lo, hi = float(rng[j, 0]), float(rng[j, 1])
                if np.isfinite(lo):
                    usable = ca.logic_and(usable, u[j] >= lo)
                if np.isfinite(hi):
                    usable = ca.logic_and(usable, u[j] <= hi)
        if self.filtered is not None:
            ubuf, ok = self.filtered.keep_input(ubuf, ok, u, usable)
        else:
            # [i:, 0], not [i:]: CasADi slices a 1 x 1 MX with [1:] to 1 x 0 (a window of one)
            ubuf = ca.vertcat(ubuf[q:, 0], u)
            ok = ca.vertcat(ok[1:, 0], usable)
        return ca.vertcat(mon, e, ybuf, ubuf, ok, *models)

    @staticmethod
    def slots() -> list[SignalSlot]:
        """The law's signal slots, in the order of :meth:`before`'s signals."""
        return [
            SignalSlot("pcf", ()),
            SignalSlot("adapting", (), "bool"),
            SignalSlot("event_mask", (), "int"),
            SignalSlot(EVENT_PCF, ()),
            SignalSlot("rls_update", (), "bool"),
        ]

    # ------------------------------------------------------------------ write-back
    def write_back(
        self,
        s: np.ndarray,
        signals: dict[str, np.ndarray],
        law: AdaptiveStrategy,
        inverse: FuzzyInverse,
        dt: float,
    ) -> None:
        """Leave the law and the adapted inverse where the compiled run left them.

        Parameters
        ----------
        s : numpy.ndarray of shape (n_states,)
            The law's state after the last recorded sample.
        signals : dict of str to numpy.ndarray
            The run's recorded signals; :data:`EVENT_PCF` is removed from it.
        law : AdaptiveStrategy
            Its monitor gets the run's events and final state.
        inverse : FuzzyInverse
            Its models get theta, Q (exactly symmetric as stored), ``n_updates_`` and
            ``n_windup_``.
        dt : float
            Sampling period (event times).
        """
        mon, _, _, _, _, *models = self._split(np.asarray(s, dtype=float))
        for i, (model, L) in enumerate(zip(inverse.models, self.rules, strict=True)):
            theta, Q, counts = models[3 * i : 3 * i + 3]
            windups = round(float(counts[1])) - model.n_windup_
            model.theta_ = theta.copy()
            model.Q_ = np.ascontiguousarray(Q.reshape(L, L, order="F"))
            model.n_updates_ = round(float(counts[0]))
            model.n_windup_ = round(float(counts[1]))
            if windups > 0:  # the Python path warns at the first such step; here after the run
                warnings.warn(
                    f"{windup_message(self.max_trace[i])} [{windups} times in the compiled run]",
                    RLSWindupWarning,
                    stacklevel=2,
                )
        event_pcf = signals.pop(EVENT_PCF, None)
        masks = signals.get("event_mask")
        events: list[Event] = []
        if masks is not None and event_pcf is not None:
            a = signals.get("a")
            for k in np.flatnonzero(masks):
                for kind in EventKind:
                    if int(masks[k]) & kind.bit:
                        ak = float(a[k]) if a is not None else float(mon[0])
                        kk = int(k) + 1
                        events.append(Event(kk, kk * dt, kind, ak, float(event_pcf[k])))
        last_mask = int(masks[-1]) if masks is not None and masks.size else 0
        law.monitor.restore(
            a=mon[0],
            hold_left=round(float(mon[1])),
            large=bool(mon[2] > 0.5),
            adapting=bool(mon[3] > 0.5),
            maxd=mon[4],
            maxe=mon[5],
            events=events,
            event_mask=last_mask,
        )


def _max_abs(v: ca.SX) -> ca.SX:
    out = ca.fabs(v[0])
    for j in range(1, v.size1()):
        out = ca.fmax(out, ca.fabs(v[j]))
    return out
