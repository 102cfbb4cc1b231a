"""One record per plant of the reproduction: every scenario fact in one place.

A :class:`PlantSpec` holds what the reproduction needs to know about a plant: how to
build it for each parameter table, its reference filter, the structure of its fuzzy
inverse, the dissertation's printed numbers and the tuned baseline gains. The four
plants of chapter 4 are registered on import; :func:`register_plant` adds another, and
``nimc reproduce`` (:func:`~nimc_toolbox.experiments.reproduce`) then runs it like the
others.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import control

from ...controllers import seed_robot_structure
from ...exceptions import InvalidParameterError
from ...filters import design_filter
from ...plants import SEED_PARAMETERS, Plant, seed_plant

__all__ = [
    "DISSERTATION_PLANTS",
    "TABLES",
    "PlantSpec",
    "plant_names",
    "plant_spec",
    "register_plant",
    "shipped_tunings",
    "unregister_plant",
]

TABLES = ("4.1", "4.2", "4.3")
"""The situations of chapter 4: nominal, imperfect model, destabilising mismatch."""


@dataclass(frozen=True)
class PlantSpec:
    """Everything the reproduction knows about one plant.

    Attributes
    ----------
    name : str
        The plant's name in scenario names (``"4.2/<name>"``).
    build : callable
        ``build(table) -> Plant`` for each table in ``tables``; the controllers are
        designed on ``build(tables[0])`` (Table 4.1's plant in chapter 4).
    filter : control.TransferFunction
        The reference filter F (one for every output).
    tables : tuple of str, default ("4.1", "4.2", "4.3")
    structure : list of lists of (channel, level), optional
        The D entries each FBF model of the fuzzy inverse takes (eq 4.12 for the robot);
        None: every entry.
    printed_mse : mapping, optional
        table -> (non-adaptive, adaptive) MSE as the dissertation prints them (None:
        "unstable" or not given; a tuple per channel for several outputs).
    printed_transient : float, optional
        §4.5.2's transient deviation (percent) of the non-adaptive Table 4.2 run.
    tuned : mapping, optional
        Baseline kind ("pid", "pidflc") -> per-channel gains, as
        :func:`~nimc_toolbox.design.tune_baseline` returns them.
    table_parameters : mapping, optional
        table -> the parameter values that define it (shown in the report; default all
        of the table plant's values).
    """

    name: str
    build: Callable[[str], Plant]
    filter: control.TransferFunction
    tables: tuple[str, ...] = TABLES
    structure: list[list[tuple[int, int]]] | None = None
    printed_mse: Mapping[str, tuple[Any, Any]] = field(default_factory=dict)
    printed_transient: float | None = None
    tuned: Mapping[str, Mapping[str, list[float]]] = field(default_factory=dict)
    table_parameters: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.name or "/" in self.name:
            raise InvalidParameterError(
                f"name must be a non-empty string without '/', got {self.name!r}"
            )
        if not callable(self.build):
            raise InvalidParameterError(f"build must be callable, got {self.build!r}")
        if not isinstance(self.filter, control.TransferFunction):
            raise InvalidParameterError(
                f"filter must be a control.TransferFunction, got {type(self.filter).__name__}"
            )
        if not self.tables:
            raise InvalidParameterError("tables must name at least one parameter table")

    def plant(self, table: str) -> Plant:
        """The plant of ``table`` (checked to be a Plant).

        Parameters
        ----------
        table : str
            One of :attr:`tables`.

        Returns
        -------
        Plant
            ``build(table)``.

        Raises
        ------
        InvalidParameterError
            For a table not in :attr:`tables`, or if ``build`` does not return a Plant.
        """
        if table not in self.tables:
            raise InvalidParameterError(
                f"unknown table {table!r} for plant {self.name!r}; choose from {self.tables}"
            )
        plant = self.build(table)
        if not isinstance(plant, Plant):
            raise InvalidParameterError(
                f"PlantSpec {self.name!r}: build({table!r}) returned "
                f"{type(plant).__name__}, not a Plant"
            )
        return plant


def shipped_tunings() -> dict[str, dict[str, Any]]:
    """The tuned baseline gains shipped with the package: ``{plant: {kind: {...}}}``."""
    text = resources.files(__package__).joinpath("tuned_baselines.json").read_text()
    return json.loads(text)


# the dissertation's printed MSEs (non-adaptive, adaptive); robot: (theta, r) pairs.
# Table 4.1's robot row is ambiguous in the text (one value per channel); it is read
# as the adaptive column.
_PRINTED = {
    "inverted_pendulum": {
        "4.1": (0.0013, 0.00085),
        "4.2": (0.0104, 0.0037),
        "4.3": (None, 0.0023),
    },
    "pendulum": {"4.1": (0.00095, 0.00023), "4.2": (0.0189, 0.0014), "4.3": (None, 0.0009)},
    "van_der_pol": {"4.1": (0.0036, 0.0021), "4.2": (0.0247, 0.0095), "4.3": (None, 0.0218)},
    "cylindrical_robot": {
        "4.1": ((None, None), (0.0030, 0.0162)),
        "4.2": ((0.015, 0.0169), (0.0051, 0.0044)),
        "4.3": ((None, None), (0.0024, 0.0049)),
    },
}
_TRANSIENT = {
    "inverted_pendulum": 1.0,
    "pendulum": 3.0,
    "van_der_pol": 4.0,
    "cylindrical_robot": 2.0,
}


def _dissertation_spec(name: str, tuned: Mapping[str, Any]) -> PlantSpec:
    # eq 4.3 (ts = 1.5 s, zeta = 0.9) for the pendulums and Van der Pol; §4.4's robot
    # filter 20.25/(s^2 + 8.1 s + 20.25) is the same rule with ts = 4/(0.9 * 4.5)
    ts = 4 / (0.9 * 4.5) if name == "cylindrical_robot" else 1.5
    return PlantSpec(
        name=name,
        build=lambda table, _n=name: seed_plant(_n, table),
        filter=design_filter(ts, 0.9, rule="dissertation"),
        structure=seed_robot_structure() if name == "cylindrical_robot" else None,
        printed_mse=_PRINTED[name],
        printed_transient=_TRANSIENT[name],
        tuned={kind: v["gains"] for kind, v in tuned.get(name, {}).items()},
        table_parameters=SEED_PARAMETERS[name],
    )


_REGISTRY: dict[str, PlantSpec] = {}
DISSERTATION_PLANTS = ("inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot")
"""The plants registered on import (every process has them)."""
_DISSERTATION = DISSERTATION_PLANTS


def register_plant(spec: PlantSpec, *, replace: bool = False) -> PlantSpec:
    """Add a plant to the reproduction.

    Parameters
    ----------
    spec : PlantSpec
        The plant's record; ``spec.name`` is its name in scenario names.
    replace : bool, default False
        Overwrite a plant registered under the same name.

    Returns
    -------
    PlantSpec
        ``spec``.

    Raises
    ------
    InvalidParameterError
        If ``spec`` is not a PlantSpec, or its name is taken and ``replace`` is False.
    """
    if not isinstance(spec, PlantSpec):
        raise InvalidParameterError(f"spec must be a PlantSpec, got {type(spec).__name__}")
    if spec.name in _REGISTRY and not replace:
        raise InvalidParameterError(
            f"a plant named {spec.name!r} is registered already; pass replace=True"
        )
    _REGISTRY[spec.name] = spec
    return spec


def unregister_plant(name: str) -> None:
    """Remove a plant added by :func:`register_plant` (the dissertation's four stay).

    Parameters
    ----------
    name : str
        The plant's name; an unregistered name is ignored.

    Raises
    ------
    InvalidParameterError
        For one of the dissertation's four plants.
    """
    if name in _DISSERTATION:
        raise InvalidParameterError(f"{name!r} is one of the dissertation's plants")
    _REGISTRY.pop(name, None)


def plant_spec(name: str) -> PlantSpec:
    """The registered record of plant ``name``.

    Parameters
    ----------
    name : str
        A registered plant (:func:`plant_names`).

    Returns
    -------
    PlantSpec

    Raises
    ------
    InvalidParameterError
        For an unknown name.
    """
    try:
        return _REGISTRY[name]
    except KeyError:
        raise InvalidParameterError(
            f"unknown plant {name!r}; choose from {plant_names()} or register_plant(...)"
        ) from None


def plant_names() -> tuple[str, ...]:
    """The registered plants, the dissertation's four first."""
    return tuple(_REGISTRY)


_tuned = shipped_tunings()
for _name in _DISSERTATION:
    register_plant(_dissertation_spec(_name, _tuned))
del _name, _tuned
