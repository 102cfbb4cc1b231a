"""The seed's four plants (chapter 4) and the parameter sets of Tables 4.1-4.3.

* :func:`inverted_pendulum`: pole on a cart, eq 4.1; output theta (rad), input the cart
  force u (N).
* :func:`pendulum`: damped pendulum, eq 4.8, linear in theta as printed.
* :func:`van_der_pol`: forced Van der Pol equation, eq 4.10.
* :func:`cylindrical_robot`: two-link cylindrical robot, eq 4.11; outputs (theta, r),
  inputs (tau1, tau2).

Two places where the printed text and the physics or the tables disagree:

* The robot's Coriolis term is printed as ``2 r theta' m2``; the Lagrangian
  L = (I_theta + m2 r^2) theta'^2 / 2 + m2 r'^2 / 2 gives ``2 m2 r r' theta'``.
  ``coriolis="lagrangian"`` (default) uses the physics, ``coriolis="printed"`` the text.
* The pendulum's friction: §4.2.1 identifies the controller on k = 0.01, Table 4.1
  prints k = 0.1. The Table 4.1 set here uses k = 0.01 (the identification plant);
  ``SEED_PARAMETERS["pendulum"]["4.1-printed"]`` keeps the printed value.
"""

from __future__ import annotations

from typing import Literal

import casadi as ca

from ..exceptions import InvalidParameterError
from ._plant import Parameter, Plant

__all__ = [
    "OPERATING_RANGES",
    "SEED_PARAMETERS",
    "cylindrical_robot",
    "inverted_pendulum",
    "pendulum",
    "seed_plant",
    "van_der_pol",
]

G = 9.8  # the seed's gravitational constant (m/s^2)

OPERATING_RANGES: dict[str, tuple[tuple[float, float], ...]] = {
    "inverted_pendulum": ((-0.2, 0.2),),
    "pendulum": ((-0.5, 0.5),),
    "van_der_pol": ((-0.5, 0.5),),
    "cylindrical_robot": ((-0.5, 0.5), (0.7, 1.3)),
}
"""Each seed plant's operating range per output: the span of the package's standard
references (amplitude 0.2 rad for the inverted pendulum's theta, 0.3 m about r = 1 m for
the robot's r, 0.5 otherwise)."""


def inverted_pendulum(**values: float) -> Plant:
    """Inverted pendulum on a cart (eq 4.1), parameters ``m``, ``M``, ``l``, ``g``.

    ``l (M + m sin^2 theta) theta'' + m l sin theta cos theta theta'^2
    - (m + M) g sin theta + u cos theta = 0``; df/du = cos theta vanishes at ±pi/2.

    Parameters
    ----------
    **values : float
        Parameter values by name (``m``, ``M``, ``l``, ``g``); the others keep their defaults.

    Returns
    -------
    Plant

    Raises
    ------
    InvalidParameterError
        For an unknown parameter name or a value outside its domain.
    NonFiniteError
        For NaN or infinity.
    """

    def residual(d, u, p):
        th, dth, ddth = d
        s, c = ca.sin(th), ca.cos(th)
        return (
            p.l * (p.M + p.m * s**2) * ddth
            + p.m * p.l * s * c * dth**2
            - (p.m + p.M) * p.g * s
            + u * c
        )

    return Plant(
        residual,
        order=2,
        outputs=["theta"],
        inputs=["u"],
        parameters={
            "m": Parameter(0.1, "kg", "pole mass"),
            "M": Parameter(1.0, "kg", "cart mass"),
            "l": Parameter(0.25, "m", "pole length"),
            "g": Parameter(G, "m/s^2", "gravitational constant"),
        },
        name="inverted_pendulum",
        values=values,
        operating_range=OPERATING_RANGES["inverted_pendulum"],
    )


def pendulum(**values: float) -> Plant:
    """Damped pendulum (eq 4.8), parameters ``m``, ``l``, ``k``, ``g``.

    ``theta'' + (k / l) theta' + (g / l) theta - u / (m l) = 0`` (linear in theta, as printed).

    Parameters
    ----------
    **values : float
        Parameter values by name (``m``, ``l``, ``k``, ``g``); the others keep their defaults.

    Returns
    -------
    Plant

    Raises
    ------
    InvalidParameterError
        For an unknown parameter name or a value outside its domain.
    NonFiniteError
        For NaN or infinity.
    """

    def residual(d, u, p):
        th, dth, ddth = d
        return ddth + p.k / p.l * dth + p.g / p.l * th - u / (p.m * p.l)

    return Plant(
        residual,
        order=2,
        outputs=["theta"],
        inputs=["u"],
        parameters={
            "m": Parameter(0.3, "kg", "point mass"),
            "l": Parameter(0.25, "m", "pole length"),
            "k": Parameter(0.01, "kg m^2/s", "friction coefficient at the pivot", "nonnegative"),
            "g": Parameter(G, "m/s^2", "gravitational constant"),
        },
        name="pendulum",
        values=values,
        operating_range=OPERATING_RANGES["pendulum"],
    )


def van_der_pol(**values: float) -> Plant:
    """Forced Van der Pol equation (eq 4.10), parameters ``a``, ``b``, ``c``.

    ``y'' + 2 a (y^2 - 1) y' + b y - c u = 0``; with u = 0 a limit cycle of amplitude ~2.

    Parameters
    ----------
    **values : float
        Parameter values by name (``a``, ``b``, ``c``); the others keep their defaults.

    Returns
    -------
    Plant

    Raises
    ------
    InvalidParameterError
        For an unknown parameter name or a value outside its domain.
    NonFiniteError
        For NaN or infinity.
    """

    def residual(d, u, p):
        y, dy, ddy = d
        return ddy + 2 * p.a * (y**2 - 1) * dy + p.b * y - p.c * u

    return Plant(
        residual,
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={
            "a": Parameter(1.0, "", "nonlinear damping"),
            "b": Parameter(1.0, "", "stiffness"),
            "c": Parameter(4.0, "", "input gain"),
        },
        name="van_der_pol",
        values=values,
        operating_range=OPERATING_RANGES["van_der_pol"],
    )


def cylindrical_robot(
    coriolis: Literal["lagrangian", "printed"] = "lagrangian", **values: float
) -> Plant:
    """Two-link cylindrical robot (eq 4.11), parameters ``I_theta``, ``m2``.

    ``(I_theta + m2 r^2) theta'' + C - tau1 = 0`` and ``m2 r'' - m2 r theta'^2 - tau2 = 0``
    with C = ``2 m2 r r' theta'`` (``coriolis="lagrangian"``, the physics) or
    ``2 r theta' m2`` (``coriolis="printed"``, the seed's text).

    Parameters
    ----------
    coriolis : {"lagrangian", "printed"}, default "lagrangian"
        Which Coriolis term (see above); stored as the plant's ``coriolis`` attribute.
    **values : float
        Parameter values by name (``I_theta``, ``m2``); the others keep their defaults.

    Returns
    -------
    Plant

    Raises
    ------
    InvalidParameterError
        For an unknown ``coriolis``, an unknown parameter name or a value outside its
        domain.
    NonFiniteError
        For NaN or infinity.
    """
    if coriolis not in ("lagrangian", "printed"):
        raise InvalidParameterError(f"coriolis must be 'lagrangian' or 'printed', got {coriolis!r}")

    def residual(d, u, p):
        (_, r), (dth, dr), (ddth, ddr) = (ca.vertsplit(di) for di in d)
        tau1, tau2 = ca.vertsplit(u)
        cor = 2 * p.m2 * r * dr * dth if coriolis == "lagrangian" else 2 * r * dth * p.m2
        return ca.vertcat(
            (p.I_theta + p.m2 * r**2) * ddth + cor - tau1,
            p.m2 * ddr - p.m2 * r * dth**2 - tau2,
        )

    plant = Plant(
        residual,
        order=2,
        outputs=["theta", "r"],
        inputs=["tau1", "tau2"],
        parameters={
            "I_theta": Parameter(0.2, "kg m^2", "inertia of the base link"),
            "m2": Parameter(2.0, "kg", "point mass of link 2"),
        },
        name="cylindrical_robot",
        values=values,
        operating_range=OPERATING_RANGES["cylindrical_robot"],
    )
    plant.coriolis = coriolis
    return plant


SEED_PARAMETERS: dict[str, dict[str, dict[str, float]]] = {
    "inverted_pendulum": {
        "4.1": {"m": 0.1, "M": 1.0, "l": 0.25},
        "4.2": {"m": 1.0, "M": 3.0, "l": 0.25},
        "4.3": {"m": 3.0, "M": 10.0, "l": 0.25},
    },
    "pendulum": {
        "4.1": {"m": 0.3, "l": 0.25, "k": 0.01},  # §4.2.1; Table 4.1 prints k = 0.1
        "4.1-printed": {"m": 0.3, "l": 0.25, "k": 0.1},
        "4.2": {"m": 1.0, "l": 0.5, "k": 0.0},
        "4.3": {"m": 3.0, "l": 1.5, "k": 0.0},
    },
    "van_der_pol": {
        "4.1": {"a": 1.0, "b": 1.0, "c": 4.0},
        "4.2": {"a": 3.0, "b": 5.0, "c": 1.7},
        "4.3": {"a": 0.3, "b": 0.3, "c": 0.2},
    },
    "cylindrical_robot": {
        "4.1": {"I_theta": 0.2, "m2": 2.0},
        "4.2": {"I_theta": 0.5, "m2": 4.0},
        "4.3": {"I_theta": 3.0, "m2": 4.0},
    },
}
"""Plant parameters of Tables 4.1 (identification plant), 4.2 (mismatch) and 4.3 (unstable)."""

_BUILDERS = {
    "inverted_pendulum": inverted_pendulum,
    "pendulum": pendulum,
    "van_der_pol": van_der_pol,
    "cylindrical_robot": cylindrical_robot,
}


def seed_plant(name: str, table: str = "4.1", **overrides: float) -> Plant:
    """One of the seed's plants with the parameters of a table of chapter 4.

    Parameters
    ----------
    name : {"inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot"}
    table : {"4.1", "4.2", "4.3"}, default "4.1"
        Also ``"4.1-printed"`` for the pendulum (k = 0.1 as Table 4.1 prints it).
    **overrides : float
        Further parameter values.

    Returns
    -------
    Plant

    Raises
    ------
    InvalidParameterError
        For an unknown plant or table, or an override the plant refuses.
    """
    if name not in _BUILDERS:
        raise InvalidParameterError(f"unknown seed plant {name!r}; choose from {list(_BUILDERS)}")
    tables = SEED_PARAMETERS[name]
    if table not in tables:
        raise InvalidParameterError(
            f"unknown table {table!r} for {name}; choose from {list(tables)}"
        )
    return _BUILDERS[name](**{**tables[table], **overrides})
