"""The state-variable filter's learning pairs as CasADi blocks of the adaptive NIMC's step.

The same arithmetic as :class:`~nimc_toolbox.controllers._pair_filter.FilteredPairs`
(``add_output``, ``add_input``), written with ``if_else`` for
:class:`~nimc_toolbox.controllers._strategy_symbolic.SymbolicStrategy`. The pair window's
three blocks of the law's state (where the difference window keeps outputs, inputs and
their flags):

* outputs: ξ of the output filter (k x q, column by column), then y_{k-1};
* inputs: ξ of the input filter (k x q), then the input held now;
* flags: samples left to wait, and whether an input has acted.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ._pair_filter import FilteredPairs

__all__ = ["SymbolicPairFilter"]


class SymbolicPairFilter:
    """:class:`FilteredPairs` for the compiled step (module docstring).

    Parameters
    ----------
    pairs : FilteredPairs
        The run's pairs after the law's ``reset`` (matrices, w^i, memory).
    q : int
        Number of outputs.
    """

    def __init__(self, pairs: FilteredPairs, q: int) -> None:
        self.q, self.k, self.n = q, pairs.k, pairs.order
        self.Phi, self.G0, self.G1 = (ca.DM(m) for m in pairs.matrices)
        self.scale = pairs.scale
        self.memory = float(pairs.memory)

    @property
    def sizes(self) -> list[int]:
        """Sizes of the outputs, inputs and flags blocks."""
        kq = self.k * self.q
        return [kq + self.q, kq + self.q, 2]

    def initial(self, pairs: FilteredPairs) -> list[np.ndarray]:
        """The three blocks from the pairs' state (:meth:`FilteredPairs.state`)."""
        s = pairs.state()
        a, b = self.sizes[0], self.sizes[0] + self.sizes[1]
        return [s[:a], s[a:b], s[b:]]

    def observe(
        self, ybuf: Any, ubuf: Any, ok: Any, y: Any
    ) -> tuple[tuple[Any, Any, Any], Any, Any, Any]:
        """``add_output(y)``: both filters over the last interval, the pair at its end.

        Returns
        -------
        (ybuf, ubuf, ok), D (q x (n + 1)), u_f (q), pair_ok
        """
        kq = self.k * self.q
        xy, yp = ca.reshape(ybuf[:kq, 0], self.k, self.q), ybuf[kq:, 0]
        xu, up = ca.reshape(ubuf[:kq, 0], self.k, self.q), ubuf[kq:, 0]
        wait, acted = ok[0], ok[1]
        xy_next = (
            ca.mtimes(self.Phi, xy) + ca.mtimes(self.G0, yp.T) + ca.mtimes(self.G1, (y - yp).T)
        )
        xu_next = ca.mtimes(self.Phi, xu) + ca.mtimes(self.G0, up.T)
        started = acted > 0.5
        xy = ca.if_else(started, xy_next, xy)
        xu = ca.if_else(started, xu_next, xu)
        pair_ok = ca.logic_and(started, wait <= 0)
        wait = ca.if_else(ca.logic_and(started, wait > 0), wait - 1, wait)
        D = (xy[: self.n + 1, :] * ca.DM(np.tile(self.scale[:, None], (1, self.q)))).T
        blocks = (ca.vertcat(ca.vec(xy), y), ca.vertcat(ca.vec(xu), up), ca.vertcat(wait, acted))
        return blocks, D, xu[0, :].T, pair_ok

    def keep_input(self, ubuf: Any, ok: Any, u: Any, usable: Any) -> tuple[Any, Any]:
        """``add_input(u, usable)``: the input filter at rest at the first input."""
        kq = self.k * self.q
        xu = ca.reshape(ubuf[:kq, 0], self.k, self.q)
        rest = ca.vertcat(u.T, ca.DM.zeros(self.k - 1, self.q))
        xu = ca.if_else(ok[1] > 0.5, xu, rest)
        wait = ca.if_else(usable, ok[0], ca.fmax(ok[0], self.memory))
        return ca.vertcat(ca.vec(xu), u), ca.vertcat(wait, 1.0)
