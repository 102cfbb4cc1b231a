"""A learned inverse of a plant with internal states: u = C(x, w), an FBF expansion per input.

The exact inverse of a state-space plant is a function of the whole state and the
commanded y^(r) (:mod:`._state_inverse`); the learned one approximates that map with
the FBF expansions of a :class:`~nimc_toolbox.controllers.FuzzyInverse` whose derivative
array has one row per input, (x_1, ..., x_n, w_j), evaluated on the internal model's
state like the exact one. ``design.identify_state`` fits it.

On line (§3.8) it is adapted from the learning pairs of
:class:`~nimc_toolbox.controllers._learning.LearningPairs`: their realised y^(r) (from the
measured outputs over the interval an input acted on) replaces the commanded w at the
model state the inverse was evaluated at for that input.
"""

from __future__ import annotations

import copy
import dataclasses
from collections import deque

import numpy as np

from ..exceptions import InvalidParameterError
from ..plants import StateSpacePlant
from ._domain import DomainEvent
from ._fuzzy_inverse import FuzzyInverse

__all__ = ["StateFuzzyInverse"]

_MEMORY = 8
"""Evaluations remembered for the learning pairs (the pair of an input comes one or two
samples after it)."""


class StateFuzzyInverse:
    """u_j = C_j(x, w_j): FBF expansions on the state and the commanded y^(r).

    Parameters
    ----------
    fuzzy : FuzzyInverse
        With ``n_outputs`` = q and ``order`` = n_states: row j of its derivative array is
        (x_1, ..., x_n, w_j).
    plant : StateSpacePlant
        The model whose state the inverse is evaluated on (and whose output derivatives
        the NIMC's inner loop uses).

    Raises
    ------
    InvalidParameterError
        If the shapes do not match.
    """

    needs_state = True

    def __init__(self, fuzzy: FuzzyInverse, plant: StateSpacePlant) -> None:
        if not isinstance(plant, StateSpacePlant):
            raise InvalidParameterError(
                f"plant must be a StateSpacePlant, got {type(plant).__name__}"
            )
        if not isinstance(fuzzy, FuzzyInverse) or (fuzzy.n_outputs, fuzzy.order) != (
            plant.n_outputs,
            plant.n_states,
        ):
            raise InvalidParameterError(
                f"fuzzy must be a FuzzyInverse with n_outputs={plant.n_outputs} and "
                f"order={plant.n_states} (rows (x_1, ..., x_n, w_j)), got {fuzzy!r}"
            )
        self.fuzzy = fuzzy
        self.plant = plant
        self.n_outputs, self.order, self.n_states = plant.n_outputs, plant.order, plant.n_states
        self._lie = plant.inverse()
        self._memory: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=_MEMORY)
        self.updates = 0
        """RLS steps taken by :meth:`update`."""

    def state_features(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The fuzzy inverse's derivative array: row j is (x, w_j), shape (q, n + 1).

        Parameters
        ----------
        x : numpy.ndarray of shape (n,)
        w : numpy.ndarray of shape (q,)

        Returns
        -------
        numpy.ndarray of shape (q, n + 1)
        """
        q = self.n_outputs
        x = np.asarray(x, dtype=float).reshape(self.n_states)
        w = np.asarray(w, dtype=float).reshape(q)
        return np.column_stack([np.tile(x, (q, 1)), w])

    def at_state(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The learned input at state x for the commanded y^(r) = w.

        Parameters
        ----------
        x : numpy.ndarray of shape (n,)
        w : numpy.ndarray of shape (q,)

        Returns
        -------
        numpy.ndarray of shape (q,)
        """
        D = self.state_features(x, w)
        u = self.fuzzy(D)
        self._memory.append((u.copy(), D))
        return u

    @property
    def operating_range(self) -> tuple[tuple[float, float], ...]:
        """The plant's operating range (the span relative adaptation settings use)."""
        return self.plant.operating_range

    def domain_events(
        self, D: np.ndarray, t: np.ndarray, x: np.ndarray | None = None
    ) -> list[DomainEvent]:
        """Where the state features (x, w) of a run left the fuzzy inverse's region.

        Parameters
        ----------
        D : numpy.ndarray of shape (n_samples, q, r + 1)
            The NIMC's recorded features (the model's output derivatives and w, the
            commanded y^(r), last).
        t : numpy.ndarray of shape (n_samples,)
            Their times.
        x : numpy.ndarray of shape (n_samples, n_states), optional
            The internal model's state at each sample (the NIMC's ``x_model``; the
            inverse is evaluated half a step on, within the region's tolerance). None:
            no events (nothing to judge).

        Returns
        -------
        list of DomainEvent
            As :meth:`FuzzyInverse.domain_events`, the feature named by the plant's
            state (``"x: i"``) or ``"w<j>"`` (channel j's commanded y^(r)).
        """
        if x is None or len(D) == 0:
            return []
        x = np.asarray(x, dtype=float).reshape(len(D), self.n_states)
        w = np.asarray(D, dtype=float)[:, :, -1]
        S = np.concatenate([np.repeat(x[:, None, :], self.n_outputs, axis=1), w[..., None]], 2)
        names = [f"x: {s}" for s in self.plant.state_names]
        events = self.fuzzy.domain_events(S, t)
        return [dataclasses.replace(e, feature=_state_feature(e.feature, names)) for e in events]

    def derivatives(self, x: np.ndarray) -> np.ndarray:
        """The model's output derivatives (y, ..., y^(r-1)) at a state.

        Parameters
        ----------
        x : numpy.ndarray of shape (n,)

        Returns
        -------
        numpy.ndarray of shape (q, r)
        """
        return self._lie.derivatives(x)

    def update(self, D: np.ndarray, u: np.ndarray, lam: float | None = None) -> bool:
        """One RLS step towards ``u`` at the state it was computed for, with the realised w.

        Parameters
        ----------
        D : numpy.ndarray of shape (q, r + 1)
            A learning pair's realised output derivatives; its last column, the realised
            y^(r), replaces the commanded one.
        u : numpy.ndarray of shape (q,)
            The input applied.
        lam : float, optional
            Forgetting factor.

        Returns
        -------
        bool
            True if the wind-up safeguard acted (as :meth:`FuzzyInverse.update`). No
            step is taken when ``u`` is not one of the last inputs this inverse
            computed (e.g. a limit changed it); :attr:`updates` counts the steps taken.
        """
        u = np.asarray(u, dtype=float)
        for u_made, features in reversed(self._memory):
            if np.array_equal(u_made, u):
                target = features.copy()
                target[:, -1] = np.asarray(D, dtype=float)[:, -1]
                self.updates += 1
                return bool(self.fuzzy.update(target, u, lam))
        return False

    def reset_covariance(self, value: float) -> None:
        """Set every model's RLS covariance to ``value * I``.

        Parameters
        ----------
        value : float
        """
        self.fuzzy.reset_covariance(value)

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
            f"the learned inverse of the state-space plant {self.plant.name!r} needs its "
            "state: run it in NIMC(..., structure='classic', model=<the StateSpacePlant>)"
        )

    def __deepcopy__(self, memo: dict) -> StateFuzzyInverse:
        other = copy.copy(self)
        other.fuzzy = copy.deepcopy(self.fuzzy, memo)  # the plant is shared, not copied
        other._memory = deque(maxlen=_MEMORY)
        return other

    def __repr__(self) -> str:
        return f"StateFuzzyInverse({self.plant.name!r}, {len(self.fuzzy.models)} FBF models)"


def _state_feature(feature: str, names: list[str]) -> str:
    """``"y0''"`` (row 0, level 2 of a state row) as the state's name, or ``"w0"``."""
    channel, level = feature.rstrip("'"), len(feature) - len(feature.rstrip("'"))
    return names[level] if level < len(names) else f"w{channel[1:]}"
