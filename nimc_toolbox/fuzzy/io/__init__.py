"""Saving and loading fuzzy models: the native npz format and the interchange formats.

* :class:`~nimc_toolbox.fuzzy.FBFRegressor`: :func:`save_fbf` and :func:`load_fbf`
  (also ``FBFRegressor.save`` / ``load``), the versioned, pickle-free npz format (every
  load checks what it reads and names the file in a
  :class:`~nimc_toolbox.exceptions.FileFormatError`);
* the fuzzylite Language ``.fll``: :func:`to_fll`, :func:`from_fll`, :func:`write_fll`,
  :func:`read_fll`;
* MATLAB's Fuzzy Logic Toolbox ``.fis``: :func:`to_fis`, :func:`from_fis`,
  :func:`write_fis`, :func:`read_fis`;
* :class:`~nimc_toolbox.fuzzy.MamdaniSystem`: :func:`save_mamdani` and
  :func:`load_mamdani`, which take ``.fll`` or ``.fis`` by the file's suffix.

The two interchange formats share their number text, checks and the FBF-as-Sugeno-grid
mapping (a private module of this package); neither imports the other.
"""

from ._fis import from_fis, read_fis, to_fis, write_fis
from ._fll import from_fll, read_fll, to_fll, write_fll
from ._native import FBF_KIND, FBF_VERSION, load_fbf, load_mamdani, save_fbf, save_mamdani

__all__ = [
    "FBF_KIND",
    "FBF_VERSION",
    "from_fis",
    "from_fll",
    "load_fbf",
    "load_mamdani",
    "read_fis",
    "read_fll",
    "save_fbf",
    "save_mamdani",
    "to_fis",
    "to_fll",
    "write_fis",
    "write_fll",
]
