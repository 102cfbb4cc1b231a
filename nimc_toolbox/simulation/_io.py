"""Saving and loading closed-loop runs (nimc_toolbox ``.npz`` archives, no pickle).

Version 2 (written now) is the package's versioned format (:mod:`nimc_toolbox._files`,
kind ``"SimResult"``): the header's ``meta`` holds diverged, t_diverged, cause and the
run's meta; the arrays are the SimResult fields and ``signal.<name>`` per signal.
Version 1 (the first release, read only) kept a JSON string ``__meta__`` and
``signal__<name>`` arrays.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .._files import check_destination, open_npz, read_npz, read_npz_header, write_npz
from ..exceptions import FileFormatError

__all__ = ["ARRAYS", "RESULT_KIND", "RESULT_VERSION", "load_result", "save_result"]

RESULT_KIND = "SimResult"
RESULT_VERSION = 2
_V1_FORMAT = "nimc_toolbox.SimResult/1"
ARRAYS = ("t", "r", "y_d", "v", "y", "u", "d", "a", "mse", "mse_until")
"""The array fields of a SimResult, in file order."""


def save_result(res: Any, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
    """Write a SimResult to ``path`` (``.npz`` appended if missing), atomically.

    Parameters
    ----------
    res : SimResult
    path : path-like
    overwrite : bool, default False
        Replace an existing file (otherwise an existing file is an error).

    Returns
    -------
    pathlib.Path
    """
    target = check_destination(path, overwrite=overwrite, suffix=".npz")
    arrays = {name: np.asarray(getattr(res, name)) for name in ARRAYS}
    arrays.update({f"signal.{k}": np.asarray(v) for k, v in res.signals.items()})
    meta = {
        "diverged": res.diverged,
        "t_diverged": res.t_diverged,
        "cause": res.cause,
        "meta": res.meta,
    }
    return write_npz(target, RESULT_KIND, RESULT_VERSION, meta, arrays, overwrite=overwrite)


def load_result(cls: type, path: str | os.PathLike[str]) -> Any:
    """Read a run written by :func:`save_result` (or the first release) as a ``cls``.

    Raises
    ------
    FileFormatError
        Naming the file when it is not a saved SimResult, or is damaged.
    """
    p = str(path)
    raw = open_npz(path)
    if "__meta__" in raw:
        try:
            meta = json.loads(str(raw["__meta__"]))
        except ValueError:
            meta = {}
        if meta.get("format") != _V1_FORMAT:
            raise FileFormatError(f"{p!r} is not a saved SimResult")
        arrays = raw
        signals = {k[8:]: np.array(v) for k, v in raw.items() if k.startswith("signal__")}
    else:
        read_npz_header(path)  # says what the file is when it is not ours
        meta, arrays = read_npz(path, RESULT_KIND, max_version=RESULT_VERSION)
        signals = {k[7:]: np.array(v) for k, v in arrays.items() if k.startswith("signal.")}
    try:
        fields = {k: np.array(arrays[k]) for k in ARRAYS}
        return cls(
            **fields,
            diverged=bool(meta["diverged"]),
            t_diverged=meta["t_diverged"],
            cause=str(meta["cause"]),
            signals=signals,
            meta=meta["meta"],
        )
    except (KeyError, TypeError) as err:
        raise FileFormatError(f"{p!r}: a damaged SimResult file ({err!r} missing)") from None
