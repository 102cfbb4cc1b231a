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
"""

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
from ._version import __version__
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
