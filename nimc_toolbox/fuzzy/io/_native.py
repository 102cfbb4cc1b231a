"""Saving and loading fuzzy models: the native npz format and the interchange formats.

* :class:`~nimc_toolbox.fuzzy.FBFRegressor`: :func:`save_fbf` and :func:`load_fbf`
  (also ``FBFRegressor.save`` / ``load``), the versioned, pickle-free npz format of
  :mod:`nimc_toolbox.fuzzy._fbf_format` (version 2 written, version 1 still read; every
  load checks what it reads and names the file in a
  :class:`~nimc_toolbox.exceptions.FileFormatError`);
* the fuzzylite Language ``.fll`` (:mod:`nimc_toolbox.fuzzy.io._fll`): :func:`to_fll`,
  :func:`from_fll`, :func:`write_fll`, :func:`read_fll`;
* MATLAB's Fuzzy Logic Toolbox ``.fis`` (:mod:`nimc_toolbox.fuzzy.io._fis`): :func:`to_fis`,
  :func:`from_fis`, :func:`write_fis`, :func:`read_fis`;
* :class:`~nimc_toolbox.fuzzy.MamdaniSystem`: :func:`save_mamdani` and
  :func:`load_mamdani`, which take ``.fll`` or ``.fis`` by the file's suffix.

This module is the top of :mod:`nimc_toolbox.fuzzy`: it imports the model classes and
the format modules, and none of them imports it.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..._files import check_destination
from ...exceptions import FileFormatError, InvalidParameterError
from .._fbf import FBFRegressor
from .._fbf_format import FBF_KIND, FBF_VERSION, read_fbf_npz, write_fbf_npz
from .._mamdani import MamdaniSystem
from ._fis import from_fis, read_fis, to_fis, write_fis
from ._fll import from_fll, read_fll, to_fll, write_fll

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

_MAMDANI_FORMATS = ("fll", "fis")  # what save_mamdani and load_mamdani take: the suffixes


def save_fbf(model: FBFRegressor, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
    """Save a fitted FBFRegressor to a ``.npz`` file (version 2, atomic, no pickle).

    Parameters
    ----------
    model : FBFRegressor
        A fitted model (``fit`` or ``partial_fit``).
    path : str or path-like
        Destination; ``.npz`` is appended when missing.
    overwrite : bool, default False
        Replace an existing file; without it an existing file is refused.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    NotFittedError
        If the model is not fitted.
    InvalidParameterError
        If ``model`` is not an FBFRegressor, the destination is refused (see
        :func:`nimc_toolbox._files.check_destination`), or the hyper-parameters were
        changed after fitting in a way that no longer describes the fitted rule grid
        (refit first).
    """
    if not isinstance(model, FBFRegressor):
        raise InvalidParameterError(f"save_fbf expects an FBFRegressor, got {type(model).__name__}")
    return write_fbf_npz(model, path, overwrite=overwrite)


def load_fbf(path: str | os.PathLike[str], *, cls: type | None = None) -> FBFRegressor:
    """Load an FBFRegressor written by :func:`save_fbf` (version 2) or the old ``save`` (1).

    Parameters
    ----------
    path : str or path-like
    cls : type, optional
        The class to build (a subclass of FBFRegressor); default FBFRegressor.

    Returns
    -------
    FBFRegressor
        Predicts exactly like the model that was saved.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    FileFormatError
        Naming the file and saying what it is: not an npz archive, not an FBFRegressor
        file, a newer version, or one whose content is damaged (invalid
        hyper-parameters, missing or misshapen arrays, NaN or infinity in
        ``theta_``, ``Q_`` or ``input_range_``).
    InvalidParameterError
        If ``cls`` is not FBFRegressor or a subclass.
    """
    if cls is None:
        cls = FBFRegressor
    if not (isinstance(cls, type) and issubclass(cls, FBFRegressor)):
        raise InvalidParameterError(f"cls must be FBFRegressor or a subclass, got {cls!r}")
    return read_fbf_npz(path, cls)


def _mamdani_format(path: str | os.PathLike[str], format: str | None) -> str:
    if isinstance(path, bytes) or not isinstance(path, str | os.PathLike):
        raise InvalidParameterError(
            f"path must be a str or os.PathLike, got {path!r} ({type(path).__name__})"
        )
    if format is None:
        suffix = Path(os.fspath(path)).suffix.lower().lstrip(".")
        if suffix not in _MAMDANI_FORMATS:
            raise InvalidParameterError(
                f"path {os.fspath(path)!r}: cannot tell the format from the suffix "
                f"{'.' + suffix if suffix else '(none)'}; use .fll or .fis, or pass "
                "format='fll' or 'fis'"
            )
        return suffix
    if format not in _MAMDANI_FORMATS:
        raise InvalidParameterError(f"format must be 'fll' or 'fis' (or None), got {format!r}")
    return format


def save_mamdani(
    system: MamdaniSystem,
    path: str | os.PathLike[str],
    *,
    format: str | None = None,
    overwrite: bool = False,
) -> Path:
    """Write a Mamdani system to a fuzzylite ``.fll`` or MATLAB ``.fis`` file (atomic).

    Parameters
    ----------
    system : MamdaniSystem
    path : str or path-like
        Destination, written as given.
    format : {"fll", "fis"}, optional
        Default: from the suffix of ``path`` (``.fll`` or ``.fis``, any case).
    overwrite : bool, default False
        Replace an existing file; without it an existing file is refused.

    Returns
    -------
    pathlib.Path
        The file written; :func:`load_mamdani` reads it back.

    Raises
    ------
    InvalidParameterError
        If ``system`` is not a MamdaniSystem, the format is unknown (or cannot be told
        from the suffix), the destination is refused (see
        :func:`nimc_toolbox._files.check_destination`), or the system uses something the
        format cannot express (see :func:`to_fll`, :func:`to_fis`).
    """
    if not isinstance(system, MamdaniSystem):
        raise InvalidParameterError(
            f"save_mamdani expects a MamdaniSystem, got {type(system).__name__} "
            "(an FBFRegressor has save, write_fll and write_fis)"
        )
    fmt = _mamdani_format(path, format)
    target = check_destination(path, overwrite=overwrite)
    write = write_fll if fmt == "fll" else write_fis
    return write(system, target, overwrite=overwrite)


def load_mamdani(path: str | os.PathLike[str], *, format: str | None = None) -> MamdaniSystem:
    """Read a Mamdani system from a ``.fll`` or ``.fis`` file.

    Parameters
    ----------
    path : str or path-like
    format : {"fll", "fis"}, optional
        Default: from the suffix of ``path``.

    Returns
    -------
    MamdaniSystem

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    InvalidParameterError
        For an unknown format, or a file the reader refuses (the message gives the
        file and the line; see :func:`from_fll`, :func:`from_fis`, which read any
        standard file as a :class:`~nimc_toolbox.fuzzy.FuzzyEngine`).
    FileFormatError
        If the file holds a zero-order Sugeno grid (an FBF), not a Mamdani system.
    """
    fmt = _mamdani_format(path, format)
    read = read_fll if fmt == "fll" else read_fis
    obj = read(path, system="toolbox")  # read_fll / read_fis give any file as an engine
    if not isinstance(obj, MamdaniSystem):
        reader = "read_fll" if fmt == "fll" else "read_fis"
        raise FileFormatError(
            f"{os.fspath(path)!r} holds a zero-order Sugeno grid (an FBFRegressor), not a "
            f"Mamdani system; read it with {reader}"
        )
    return obj
