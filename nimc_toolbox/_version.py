"""The installed version of the package (a leaf module, importable from every layer)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("nimc_toolbox")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
