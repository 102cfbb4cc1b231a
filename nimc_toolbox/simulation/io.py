"""Saving and loading closed-loop runs (``.npz``, no pickle)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import InvalidParameterError

__all__ = ["ARRAYS", "load_result", "save_result"]

FORMAT = "nimc_toolbox.SimResult/1"
ARRAYS = ("t", "r", "y_d", "v", "y", "u", "d", "a", "mse", "mse_until")
"""The array fields of a SimResult, in file order."""


def save_result(res: Any, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
    """Write a SimResult to ``path`` (``.npz`` appended if missing).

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
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    if path.exists() and not overwrite:
        raise InvalidParameterError(f"path {str(path)!r} exists; pass overwrite=True to replace it")
    arrays = {name: getattr(res, name) for name in ARRAYS}
    arrays.update({f"signal__{k}": v for k, v in res.signals.items()})
    meta = {
        "format": FORMAT,
        "diverged": res.diverged,
        "t_diverged": res.t_diverged,
        "cause": res.cause,
        "meta": res.meta,
    }
    np.savez(path, __meta__=np.array(json.dumps(meta)), **arrays)
    return path


def load_result(cls: type, path: str | os.PathLike[str]) -> Any:
    """Read a run written by :func:`save_result` as an instance of ``cls`` (SimResult)."""
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["__meta__"]))
        if meta.get("format") != FORMAT:
            raise InvalidParameterError(f"{path} is not a saved SimResult")
        arrays = {k: np.array(data[k]) for k in ARRAYS}
        signals = {k[8:]: np.array(data[k]) for k in data.files if k.startswith("signal__")}
    return cls(
        **arrays,
        diverged=meta["diverged"],
        t_diverged=meta["t_diverged"],
        cause=meta["cause"],
        signals=signals,
        meta=meta["meta"],
    )
