"""Inverses of state-space plants, evaluated on a state: u = phi(x, y^(r)).

A plant with internal states is not inverted from (y, y', ..., y^(r)) alone: the input
that gives a commanded y^(r) depends on the whole state. The NIMC evaluates these
inverses on the state of its internal model (the classic structure of Fig. 3.3, which
simulates the model alongside the plant), with the commanded highest derivative of the
robust formulation computed from the model's exact output derivatives
(:func:`state_command`).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import casadi as ca
import numpy as np

from .._validation import check_finite_scalar
from ..exceptions import InvalidParameterError, NotCompilableError
from ..plants import StateSpacePlant
from ._features import error_gains, taylor_matrix

__all__ = ["StateCommand", "StateInverse", "StateInverseModel", "state_command"]

RELATIVE_AUTHORITY = 1e-3


@runtime_checkable
class StateInverseModel(Protocol):
    """u = C(x, w): an inverse that needs the plant's state x and the commanded y^(r)."""

    n_outputs: int
    order: int
    n_states: int
    needs_state: bool

    def at_state(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The input at a state for a commanded highest derivative.

        Parameters
        ----------
        x : numpy.ndarray of shape (n,)
        w : numpy.ndarray of shape (q,)

        Returns
        -------
        numpy.ndarray of shape (q,)
        """
        ...


def state_command(
    V: np.ndarray,
    xi: np.ndarray,
    w_prev: np.ndarray,
    gains: np.ndarray,
    full: tuple[np.ndarray, np.ndarray],
) -> np.ndarray:
    """The commanded y^(r) from the filter and the output derivatives a state implies.

    The robust formulation's inner loop (:func:`~nimc_toolbox.controllers._features.
    robust_features`) with the estimated derivatives replaced by exact ones:
    x_pred = Phi xi + Gamma w_prev, w = v^(r) + K (v^(0..r-1) - x_pred).

    Parameters
    ----------
    V : numpy.ndarray of shape (q, r + 1)
        Filter output and its derivatives at sample k.
    xi : numpy.ndarray of shape (q, r)
        (y, y', ..., y^(r-1)) at t_{k-1}, from the state.
    w_prev : numpy.ndarray of shape (q,)
    gains : numpy.ndarray of shape (r,)
    full : (Phi, Gamma)
        :func:`~nimc_toolbox.controllers._features.taylor_matrix` for h = dt.

    Returns
    -------
    numpy.ndarray of shape (q,)
    """
    r = xi.shape[1]
    x_pred = full[0] @ xi.T + np.outer(full[1], w_prev)  # (r, q)
    return V[:, r] + gains @ (V[:, :r].T - x_pred)


class StateCommand:
    """:func:`state_command` with its gains and Taylor matrices fixed for a run."""

    def __init__(self, r: int, dt: float, lam: float) -> None:
        self.gains = error_gains(r, lam)
        self.full = taylor_matrix(r, dt)
        self.r = r

    def __call__(self, V: np.ndarray, xi: np.ndarray, w_prev: np.ndarray) -> np.ndarray:
        """The commanded y^(r) (q,), see :func:`state_command`."""
        return state_command(V, xi, w_prev, self.gains, self.full)


class StateInverse:
    """The exact input-output inverse of a :class:`~nimc_toolbox.plants.StateSpacePlant`.

    ``ExactInverse(plant)`` returns one for a state-space plant. Built only where the
    inversion is admissible: the relative degree is well defined and the zero dynamics
    are stable at every operating point (:meth:`StateSpacePlant.check_invertible
    <nimc_toolbox.plants.StateSpacePlant.check_invertible>`).

    Parameters
    ----------
    plant : StateSpacePlant
    scale : float, default 1.0
        Multiplies the input (model mismatch studies).
    authority_threshold : float, optional
        |det d y^(r)/du| below which a call raises NotInvertibleError; default 1e-3 of
        the largest value over the operating range.

    Raises
    ------
    NonMinimumPhaseError
        If the zero dynamics are unstable at some operating point (the message gives
        the points and the zeros).
    NotInvertibleError
        If the relative degree is not well defined somewhere in the operating range.

    Attributes
    ----------
    zero_dynamics : list of ZeroDynamics
        At the operating points checked.
    threshold : float
    """

    needs_state = True

    def __init__(
        self,
        plant: StateSpacePlant,
        scale: float = 1.0,
        *,
        authority_threshold: float | None = None,
    ) -> None:
        if not isinstance(plant, StateSpacePlant):
            raise InvalidParameterError(
                f"plant must be a StateSpacePlant, got {type(plant).__name__}"
            )
        self.plant = plant
        self.scale = check_finite_scalar(scale, "scale")
        if self.scale == 0.0:
            raise InvalidParameterError("scale must be non-zero, got 0.0")
        self.n_outputs, self.order, self.n_states = plant.n_outputs, plant.order, plant.n_states
        self.zero_dynamics = plant.check_invertible()
        self._phi = plant.inverse()
        if authority_threshold is None:
            top = max(
                abs(float(np.linalg.det(np.asarray(plant.decoupling_function(z.x, z.u, plant.p)))))
                for z in self.zero_dynamics
            )
            self.threshold = RELATIVE_AUTHORITY * top
        else:
            value = check_finite_scalar(authority_threshold, "authority_threshold")
            if value < 0:
                raise InvalidParameterError(f"authority_threshold must be >= 0, got {value!r}")
            self.threshold = value
        self._phi.threshold = self.threshold

    def at_state(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The input scale * phi(x, w).

        Parameters
        ----------
        x : numpy.ndarray of shape (n,)
            The state (the internal model's).
        w : numpy.ndarray of shape (q,)
            The commanded y^(r).

        Returns
        -------
        numpy.ndarray of shape (q,)
        """
        u = self._phi(x, w)
        return u * self.scale if self.scale != 1.0 else u

    def casadi_function(self) -> ca.Function:
        """The inverse as a CasADi function (the compiled loop, C export).

        Returns
        -------
        casadi.Function
            ``state_inverse(x, w) -> (u, fault)``: x (n,), w (q,), u (q,), fault 1 where
            a call would raise (authority at or below :attr:`threshold`, or a
            non-finite input).

        Raises
        ------
        NotCompilableError
            For a plant that is not affine in u (a multi-start Newton search).
        """
        if not self._phi.affine:
            raise NotCompilableError(
                f"the inverse of {self.plant.name} solves y^(r) = w by a multi-start Newton "
                "search (not affine in u); it has no symbolic step"
            )
        x, w = ca.SX.sym("x", self.n_states), ca.SX.sym("w", self.n_outputs)
        u, authority = self._phi.function(x, w, ca.DM(self.plant.p))
        if self.scale != 1.0:
            u = u * self.scale
        bad = ca.logic_not(authority > self.threshold)
        for j in range(self.n_outputs):
            bad = ca.logic_or(bad, ca.logic_not(ca.fabs(u[j]) < ca.inf))
        return ca.Function(
            "state_inverse", [x, w], [u, ca.if_else(bad, 1, 0)], ["x", "w"], ["u", "fault"]
        )

    def derivatives(self, x: np.ndarray) -> np.ndarray:
        """The output derivatives (y, ..., y^(r-1)) at a state.

        Parameters
        ----------
        x : numpy.ndarray of shape (n,)

        Returns
        -------
        numpy.ndarray of shape (q, r)
        """
        return self._phi.derivatives(x)

    def __call__(self, D: np.ndarray) -> np.ndarray:
        """Refused: the input of a plant with internal states depends on the whole state.

        Parameters
        ----------
        D : numpy.ndarray
            Ignored.

        Raises
        ------
        InvalidParameterError
            Always; use :meth:`at_state`.
        """
        raise InvalidParameterError(
            f"the inverse of the state-space plant {self.plant.name!r} needs its state, not "
            "only (y, ..., y^(r)): run it in NIMC(..., structure='classic', model=<the "
            "StateSpacePlant>) (the internal model supplies the state) or call "
            "at_state(x, w)"
        )

    def __repr__(self) -> str:
        extra = f", scale={self.scale:g}" if self.scale != 1.0 else ""
        return f"ExactInverse({self.plant.name}, {self.plant.values}{extra})"
