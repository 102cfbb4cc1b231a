"""nimc_toolbox: adaptive fuzzy nonlinear internal model control on python-control and CasADi.

Subpackages: :mod:`nimc_toolbox.fuzzy` (membership functions, FBF expansion, least squares),
:mod:`nimc_toolbox.filters` (reference filter design and the runtime filter block),
:mod:`nimc_toolbox.plants` (CasADi plants, exact inverses, steppers),
:mod:`nimc_toolbox.controllers` (NIMC and the inverse models); :func:`simulate` runs a loop.
"""

from importlib.metadata import PackageNotFoundError, version

from . import controllers, exceptions, filters, fuzzy, plants
from .simulation import SimResult, simulate

try:
    __version__ = version("nimc_toolbox")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = [
    "SimResult",
    "__version__",
    "controllers",
    "exceptions",
    "filters",
    "fuzzy",
    "plants",
    "simulate",
]
