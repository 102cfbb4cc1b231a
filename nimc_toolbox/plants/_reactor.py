"""The van de Vusse reactor: a plant with an internal state and both kinds of zero dynamics.

An isothermal CSTR with A -> B -> C and 2A -> D (van de Vusse 1964; the rate constants
of Doyle, Ogunnaike and Pearson 1995, in hours)::

    c_A' = -k1 c_A - k3 c_A^2 + D (c_Af - c_A)
    c_B' =  k1 c_A - k2 c_B - D c_B,        y = c_B

with the dilution rate D (1/h) as input. The output c_B has relative degree 1 (its rate
contains D c_B), c_A is the internal state, and the steady-state c_B has a maximum near
D = 25 /h. Below it (high conversion, where the reactor is usually run) the zero
dynamics are unstable, above it they are stable: the ``branch`` chosen through the
input range decides whether the plant can be inverted.
"""

from __future__ import annotations

from typing import Any, Literal

import casadi as ca

from ..exceptions import InvalidParameterError
from ._plant import Parameter
from ._state_space import StateSpacePlant

__all__ = ["van_de_vusse"]


def _rates(x: ca.SX, u: Any, p: Any) -> ca.SX:
    c_a, c_b = x[0], x[1]
    return ca.vertcat(
        -p.k1 * c_a - p.k3 * c_a**2 + u * (p.c_Af - c_a),
        p.k1 * c_a - p.k2 * c_b - u * c_b,
    )


def _concentration_b(x: ca.SX, p: Any) -> ca.SX:
    return x[1]


def van_de_vusse(branch: Literal["high", "low"] = "high") -> StateSpacePlant:
    """The van de Vusse CSTR on one branch of its steady-state curve (module docstring).

    Parameters
    ----------
    branch : {"high", "low"}
        ``"high"``: dilution rates 30-400 /h, c_B in (0.8, 1.2) mol/L, minimum phase
        (zeros -105 ... -407 /h). ``"low"``: 2-25 /h, c_B in (0.7, 1.0) mol/L,
        non-minimum phase (zeros +250 ... +508 /h).

    Returns
    -------
    StateSpacePlant
        States ``c_A``, ``c_B`` (mol/L), input ``D`` (1/h), output ``c_B``; time in hours.
    """
    if branch not in ("high", "low"):
        raise InvalidParameterError(f"branch must be 'high' or 'low', got {branch!r}")
    high = branch == "high"
    return StateSpacePlant(
        _rates,
        _concentration_b,
        states=["c_A", "c_B"],
        inputs=["D"],
        outputs=["c_B"],
        parameters={
            "k1": Parameter(50.0, "1/h", "A -> B rate constant"),
            "k2": Parameter(100.0, "1/h", "B -> C rate constant"),
            "k3": Parameter(10.0, "L/(mol h)", "2A -> D rate constant"),
            "c_Af": Parameter(10.0, "mol/L", "feed concentration of A"),
        },
        operating_range=(0.8, 1.2) if high else (0.7, 1.0),
        input_range=(30.0, 400.0) if high else (2.0, 25.0),
        name=f"van de Vusse ({branch} dilution)",
        state_guess=[6.0, 1.0] if high else [2.0, 1.0],
        time_unit="h",
    )
