"""The native file format of :class:`~nimc_toolbox.fuzzy.FBFRegressor`: npz, no pickle.

FBFRegressor files are nimc_toolbox npz archives of kind ``"FBFRegressor"`` (see
:mod:`nimc_toolbox._files`):

* version 2 (written now): header ``meta`` = ``{"params": <get_params()>, "rank_",
  "n_updates_", "n_windup_"}``; arrays ``input_range_``, ``theta_``, ``Q_`` and the
  0-d ``cond_`` and ``fit_residual_rms_`` (arrays, so ``inf`` and ``nan`` survive):
  exactly what ``FBFRegressor.get_state`` returns;
* version 1 (read only): what ``FBFRegressor.save`` wrote before, a JSON string
  ``meta`` with ``"format": "nimc_toolbox.FBFRegressor/1"``, the params and the fit
  statistics, and the arrays ``input_range_``, ``theta_``, ``Q_``.

Every load checks what it reads (``FBFRegressor.from_state`` does: the
hyper-parameters are valid, the arrays have the shapes the rule grid implies and are
finite); anything else is a :class:`~nimc_toolbox.exceptions.FileFormatError` that
names the file.

This module sits below :mod:`nimc_toolbox.fuzzy._fbf` (which imports it for
``FBFRegressor.save`` and ``load``) and does not import it at run time: it reads a model
through its public ``get_state`` and builds one with ``cls.from_state``, the class
given by the caller. The public functions are :func:`nimc_toolbox.fuzzy.io.save_fbf`
and :func:`nimc_toolbox.fuzzy.io.load_fbf`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._files import check_destination, check_npz_content, open_npz, write_npz
from .._limits import load_json
from ..exceptions import FileFormatError, NimcError

if TYPE_CHECKING:
    from ._fbf import FBFRegressor

__all__ = ["FBF_KIND", "FBF_VERSION", "read_fbf_npz", "write_fbf_npz"]

FBF_KIND = "FBFRegressor"
"""The ``kind`` of FBFRegressor files."""

FBF_VERSION = 2
"""The version of the FBFRegressor layout written now (version 1 files still load)."""

_V1_FORMAT = "nimc_toolbox.FBFRegressor/1"


def write_fbf_npz(
    model: FBFRegressor, path: str | os.PathLike[str], *, overwrite: bool = False
) -> Path:
    """Write ``model.get_state()`` as a version-2 FBFRegressor file (atomic).

    Parameters
    ----------
    model : FBFRegressor
        Fitted.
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
    NotFittedError, InvalidParameterError
        As ``FBFRegressor.get_state``, or if the destination is refused (see
        :func:`nimc_toolbox._files.check_destination`).
    """
    meta, arrays = model.get_state()
    target = check_destination(path, overwrite=overwrite, suffix=".npz")
    return write_npz(target, FBF_KIND, FBF_VERSION, meta, arrays, overwrite=overwrite)


def read_fbf_npz(path: str | os.PathLike[str], cls: type[FBFRegressor]) -> FBFRegressor:
    """Read an FBFRegressor file (version 2, or 1) and build it with ``cls.from_state``.

    Parameters
    ----------
    path : str or path-like
    cls : type
        FBFRegressor or a subclass.

    Returns
    -------
    FBFRegressor
        An instance of ``cls`` that predicts exactly like the model that was saved.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    FileFormatError
        Naming the file and saying what it is: not an npz archive, not an FBFRegressor
        file, a newer version, or one whose content is damaged (invalid
        hyper-parameters, missing or misshapen arrays, NaN or infinity in ``theta_``,
        ``Q_`` or ``input_range_``).
    """
    p = str(path)
    arrays = open_npz(path)
    if "__header__" not in arrays and "meta" in arrays:
        params, stats = _read_v1(p, arrays)
    else:
        meta, arrays = check_npz_content(p, arrays, FBF_KIND, FBF_VERSION)
        params, stats = _read_v2(p, meta, arrays)
    try:
        return cls.from_state(params, arrays, stats)
    except NimcError as err:
        raise FileFormatError(f"{p!r}: {err}") from None


def _read_v1(p: str, arrays: dict[str, np.ndarray]) -> tuple[dict, dict]:
    raw = arrays["meta"]
    try:
        meta = load_json(str(raw), repr(p))  # version 1 wrote Infinity / NaN tokens: accept them
    except FileFormatError:
        meta = None
    if not isinstance(meta, dict) or meta.get("format") != _V1_FORMAT:
        fmt = meta.get("format") if isinstance(meta, dict) else None
        raise FileFormatError(
            f"{p!r} is not a saved FBFRegressor: an .npz archive with a 'meta' entry of "
            f"another format ({fmt!r}; expected {_V1_FORMAT!r} or a nimc_toolbox header)"
        )
    try:
        stats = {k: meta[k] for k in ("rank_", "cond_", "fit_residual_rms_")}
        stats.update({k: meta[k] for k in ("n_updates_", "n_windup_")})
        return dict(meta["params"]), stats
    except (KeyError, TypeError, ValueError) as err:
        raise FileFormatError(
            f"{p!r}: a version-1 FBFRegressor file with damaged metadata ({err!r} missing)"
        ) from None


def _read_v2(p: str, meta: dict, arrays: dict[str, np.ndarray]) -> tuple[dict, dict]:
    try:
        params = dict(meta["params"])
        stats: dict[str, Any] = {k: meta[k] for k in ("rank_", "n_updates_", "n_windup_")}
        for k in ("cond_", "fit_residual_rms_"):
            value = arrays.pop(k)
            if value.shape != () or value.dtype.kind != "f":
                raise ValueError(k)
            stats[k] = float(value)
    except (KeyError, TypeError, ValueError) as err:
        raise FileFormatError(
            f"{p!r}: an FBFRegressor file with damaged metadata ({err!s} missing or invalid)"
        ) from None
    return params, stats
