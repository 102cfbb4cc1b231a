"""nimc_toolbox: adaptive fuzzy nonlinear internal model control on python-control and CasADi.

Layers, each importing only from the ones before it: :mod:`nimc_toolbox.fuzzy`
(membership functions, FBF expansion, least squares, Mamdani systems),
:mod:`nimc_toolbox.plants` (CasADi plants, exact inverses, steppers),
:mod:`nimc_toolbox.filters` (reference filter design and the runtime filter block),
:mod:`nimc_toolbox.references`, :mod:`nimc_toolbox.controllers` (NIMC, inverse models,
adaptation laws, baselines), :mod:`nimc_toolbox.simulation` (:func:`simulate` and its
result), :mod:`nimc_toolbox.design` (identification and tuning),
:mod:`nimc_toolbox.experiments` (the dissertation's scenarios and the reproduction) and
the ``nimc`` command line.

``import nimc_toolbox`` loads none of them: each subpackage, and the three names
re-exported here, is imported on first use (``nimc_toolbox.fuzzy``,
``from nimc_toolbox import simulate``), so a script or ``nimc --help`` pays only for
what it touches. ``dir(nimc_toolbox)`` lists them all.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._version import __version__

if TYPE_CHECKING:  # what type checkers and IDEs see; at run time these load on first use
    from . import (
        controllers,
        design,
        exceptions,
        experiments,
        filters,
        fuzzy,
        plants,
        references,
        simulation,
    )
    from .experiments import compare
    from .simulation import SimResult, simulate

__all__ = [
    "SimResult",
    "__version__",
    "compare",
    "controllers",
    "design",
    "exceptions",
    "experiments",
    "filters",
    "fuzzy",
    "plants",
    "references",
    "simulate",
    "simulation",
]

_SUBPACKAGES = frozenset(
    {
        "codegen",
        "controllers",
        "design",
        "estimation",
        "exceptions",
        "experiments",
        "filters",
        "fuzzy",
        "plants",
        "references",
        "simulation",
    }
)
"""Subpackages imported on first attribute access (``cli`` loads only as ``nimc_toolbox.cli``)."""

_REEXPORTS = {
    "SimResult": "simulation",
    "simulate": "simulation",
    "compare": "experiments",
}
"""Names re-exported at the top level -> the subpackage that defines them."""


def __getattr__(name: str) -> Any:
    """Import a subpackage or a re-exported name the first time it is asked for."""
    if name in _SUBPACKAGES:
        module = importlib.import_module(f"{__name__}.{name}")
    elif name in _REEXPORTS:
        module = getattr(importlib.import_module(f"{__name__}.{_REEXPORTS[name]}"), name)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = module  # later look-ups skip this function
    return module


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | _SUBPACKAGES)
