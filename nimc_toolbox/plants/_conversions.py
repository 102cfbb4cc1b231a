"""An input-output plant written as a state-space model (the special case of issue 31)."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import casadi as ca

from ._plant import Plant
from ._state_space import StateSpacePlant

__all__ = ["as_state_space"]


def as_state_space(plant: Plant) -> StateSpacePlant:
    """An input-output plant written as a state-space model: x = (y, ..., y^(n-1)).

    The state, the ODE and the numbers are the plant's; h(x) = x[:q]; the relative
    degree is the order n and there are no zero dynamics.

    Parameters
    ----------
    plant : Plant
        An input-output plant (not already a state-space one).

    Returns
    -------
    StateSpacePlant
    """
    if isinstance(plant, StateSpacePlant):
        return plant
    q = plant.n_outputs
    ode = plant.ode_function

    def f(x: ca.SX, u: Any, p: SimpleNamespace) -> ca.SX:
        pv = ca.vertcat(*[getattr(p, k) for k in plant.values]) if plant.values else ca.SX(0, 1)
        return ode(x, u, pv)

    def h(x: ca.SX, p: SimpleNamespace) -> ca.SX:
        return x[:q]

    return StateSpacePlant(
        f,
        h,
        states=plant.state_names,
        inputs=plant.inputs,
        outputs=plant.outputs,
        parameters=plant.parameters,
        values=plant.values,
        operating_range=plant.operating_range,
        input_range=plant.input_range,
        name=plant.name,
    )
