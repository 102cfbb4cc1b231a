"""nimc_toolbox: adaptive fuzzy nonlinear internal model control on python-control and CasADi.

Subpackages: :mod:`nimc_toolbox.fuzzy` (membership functions, FBF expansion, least squares),
:mod:`nimc_toolbox.filters` (reference filter design and the runtime filter block).
"""

from importlib.metadata import PackageNotFoundError, version

from . import exceptions, filters, fuzzy

try:
    __version__ = version("nimc_toolbox")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__", "exceptions", "filters", "fuzzy"]
