"""The state-space constructors of :class:`~nimc_toolbox.plants.Plant`, bound as its methods.

:meth:`Plant.from_state_space` builds a
:class:`~nimc_toolbox.plants.StateSpacePlant`, which subclasses :class:`Plant`; the
module that defines it registers its builder here on import
(:meth:`Plant.register_state_space`), so this module needs neither it nor ``Plant``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import InvalidParameterError
from ._parameters import Parameter
from ._roots import point

if TYPE_CHECKING:
    from ._plant import Plant

__all__ = ["from_state_space", "register_state_space", "rest_state"]

_STATE_SPACE: list[Callable[..., Any]] = []  # the builder behind Plant.from_state_space


def from_state_space(
    cls,
    f: Any,
    h: Any,
    *,
    states: Any,
    inputs: Any,
    outputs: Sequence[str],
    parameters: Mapping[str, Parameter | float] | None = None,
    operating_range: ArrayLike | None = None,
    input_range: ArrayLike | None = None,
    name: str = "plant",
    state_guess: ArrayLike | None = None,
    time_unit: str = "s",
) -> Plant:
    """A plant with internal states, x' = f(x, u; p), y = h(x; p).

    Returns a :class:`~nimc_toolbox.plants.StateSpacePlant` (a :class:`Plant` whose
    :attr:`order` is its relative degree).

    Parameters
    ----------
    f : callable or casadi.SX
        ``f(x, u, p)`` -> the n state derivatives, or an SX expression.
    h : callable or casadi.SX
        ``h(x, p)`` -> the q outputs, or an SX expression (no direct feedthrough).
    states, inputs : sequence of str or CasADi symbols
        The n state and q input names (symbols for the expression form).
    outputs : sequence of str
        The q output names.
    parameters : mapping of str to Parameter or float, optional
    operating_range, input_range : array_like, optional
        As for :class:`Plant`; ``input_range`` selects the equilibrium's branch.
    name : str, default "plant"
    state_guess : array_like of shape (n,), optional
        Where :meth:`equilibrium` starts looking for the state.
    time_unit : str, default "s"
        The unit of the plant's time (``"h"``, ``"ms"``), used on axes and in summaries.

    Returns
    -------
    StateSpacePlant
    """
    if not _STATE_SPACE:  # pragma: no cover - installed by the package
        raise InvalidParameterError("state-space plants are not available")
    return _STATE_SPACE[0](
        f,
        h,
        states=states,
        inputs=inputs,
        outputs=outputs,
        parameters=parameters,
        operating_range=operating_range,
        input_range=input_range,
        name=name,
        state_guess=state_guess,
        time_unit=time_unit,
    )


def register_state_space(cls, factory: Callable[..., Plant]) -> None:
    """Install the builder behind :meth:`from_state_space` (done by the package).

    Parameters
    ----------
    factory : callable
        ``factory(f, h, **kwargs) -> Plant``.
    """
    _STATE_SPACE[:] = [factory]


def rest_state(self, y: ArrayLike) -> np.ndarray:
    """The state at rest with outputs ``y``: (y, 0, ..., 0), shape (n_states,).

    Parameters
    ----------
    y : array_like of shape (n_outputs,)

    Returns
    -------
    numpy.ndarray of shape (n_states,)
    """
    yv = point(y, "y", self.n_outputs)
    return np.concatenate([yv, np.zeros(self.n_states - self.n_outputs)])
