"""Saving and loading closed-loop runs (nimc_toolbox ``.npz`` archives, no pickle).

Version 2 (written now) is the package's versioned format (:mod:`nimc_toolbox._files`,
kind ``"SimResult"``): the header's ``meta`` holds diverged, t_diverged, cause and the
run's meta; the arrays are the SimResult fields and ``signal.<name>`` per signal.
Version 1 (the first release, read only) kept a JSON string ``__meta__`` and
``signal__<name>`` arrays.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .._files import check_destination, open_npz, read_npz, read_npz_header, write_npz
from .._limits import load_json
from ..exceptions import FileFormatError, NonFiniteWarning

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
            meta = load_json(str(raw["__meta__"]), repr(p))
        except FileFormatError:
            meta = {}
        if not isinstance(meta, dict) or meta.get("format") != _V1_FORMAT:
            raise FileFormatError(f"{p!r} is not a saved SimResult")
        arrays = raw
        signals = {k[8:]: np.array(v) for k, v in raw.items() if k.startswith("signal__")}
    else:
        read_npz_header(path)  # says what the file is when it is not ours
        meta, arrays = read_npz(path, RESULT_KIND, max_version=RESULT_VERSION)
        signals = {k[7:]: np.array(v) for k, v in arrays.items() if k.startswith("signal.")}
    try:
        fields = {k: np.array(arrays[k]) for k in ARRAYS}
        run_meta = _run_meta(p, meta["meta"])
        diverged, t_diverged, cause = bool(meta["diverged"]), meta["t_diverged"], str(meta["cause"])
        if t_diverged is not None and not isinstance(t_diverged, int | float):
            raise TypeError(f"t_diverged {t_diverged!r}")
    except (KeyError, TypeError) as err:
        raise FileFormatError(f"{p!r}: a damaged SimResult file ({err!r} missing)") from None
    if not diverged:
        diverged, t_diverged, cause = _non_finite(p, fields, diverged, t_diverged, cause)
    try:
        return cls(
            **fields,
            diverged=diverged,
            t_diverged=t_diverged,
            cause=cause,
            signals=signals,
            meta=run_meta,
        )
    except (KeyError, TypeError, ValueError) as err:
        raise FileFormatError(f"{p!r}: a damaged SimResult file ({err})") from None


def _run_meta(p: str, meta: Any) -> dict:
    """The run's meta as a dict: a list of (key, value) pairs of an old file becomes one."""
    if isinstance(meta, dict):
        return meta
    if meta is None:
        return {}
    if isinstance(meta, list) and all(
        isinstance(kv, list) and len(kv) == 2 and isinstance(kv[0], str) for kv in meta
    ):
        return dict(meta)
    raise FileFormatError(
        f"{p!r}: a damaged SimResult file (its run meta is a {type(meta).__name__}, not a mapping)"
    )


def _non_finite(
    p: str, fields: dict[str, np.ndarray], diverged: bool, t_diverged: Any, cause: str
) -> tuple[bool, Any, str]:
    """A run saved as not diverged whose outputs or inputs are not finite: flag it diverged."""
    bad = np.zeros(len(fields["t"]), dtype=bool)
    for name in ("y", "u"):
        a = np.asarray(fields[name])
        if a.dtype.kind not in "fiu" or a.ndim == 0 or a.shape[0] != bad.size:
            raise FileFormatError(
                f"{p!r}: a damaged SimResult file ({name} of shape {a.shape}, dtype {a.dtype})"
            )
        if a.dtype.kind == "f":
            bad |= ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
    if not bad.any():
        return diverged, t_diverged, cause
    k = int(np.argmax(bad))
    t = float(fields["t"][k])
    warnings.warn(
        f"{p!r}: the run is saved as not diverged but its output or input is not finite "
        f"from t = {t:g}; it is loaded as diverged there",
        NonFiniteWarning,
        stacklevel=4,
    )
    return True, t, f"non-finite output or input in the file at t = {t:g}"
