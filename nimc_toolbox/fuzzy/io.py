"""Saving and loading fuzzy models.

:class:`~nimc_toolbox.fuzzy.FBFRegressor` files are nimc_toolbox npz archives of kind
``"FBFRegressor"`` (see :mod:`nimc_toolbox._files`), no pickle:

* version 2 (written now): header ``meta`` = ``{"params": <get_params()>, "rank_",
  "n_updates_", "n_windup_"}``; arrays ``input_range_``, ``theta_``, ``Q_`` and the
  0-d ``cond_`` and ``fit_residual_rms_`` (arrays, so ``inf`` and ``nan`` survive);
* version 1 (read only): what ``FBFRegressor.save`` wrote before, a JSON string
  ``meta`` with ``"format": "nimc_toolbox.FBFRegressor/1"``, the params and the fit
  statistics, and the arrays ``input_range_``, ``theta_``, ``Q_``.

Every load checks what it reads: the hyper-parameters are valid, the arrays have the
shapes the rule grid implies and are finite; anything else is a
:class:`~nimc_toolbox.exceptions.FileFormatError` that names the file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._files import _checked_content, _open_npz, check_destination, write_npz
from ..exceptions import FileFormatError, InvalidParameterError, NimcError

if TYPE_CHECKING:
    from .fbf import FBFRegressor

__all__ = ["FBF_KIND", "FBF_VERSION", "load_fbf", "save_fbf"]

FBF_KIND = "FBFRegressor"
"""The ``kind`` of FBFRegressor files."""

FBF_VERSION = 2
"""The version of the FBFRegressor layout written now (version 1 files still load)."""

_V1_FORMAT = "nimc_toolbox.FBFRegressor/1"
_STATE_ARRAYS = ("input_range_", "theta_", "Q_")

# ---------------------------------------------------------------------------------------
# Interchange formats: to_fll, from_fll (fll.py) and to_fis, from_fis (fis.py) are to be
# re-exported here, next to the native format, once those modules exist:
#
#     from .fll import from_fll, to_fll
#     from .fis import from_fis, to_fis
#
# and added to __all__. Not imported yet.
# ---------------------------------------------------------------------------------------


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
        If the destination is refused (see :func:`nimc_toolbox._files.check_destination`),
        or the hyper-parameters were changed after fitting in a way that no longer
        describes the fitted rule grid (refit first).
    """
    model._check_fitted("save")
    target = check_destination(path, overwrite=overwrite, suffix=".npz")
    cfg = model._validated(model.get_params())
    grid = model._state(cfg, model.input_range_, 0)
    if (
        grid["n_rules_"] != model.n_rules_
        or not np.array_equal(grid["centres_"], model.centres_)
        or grid["sigma_"] != model.sigma_
    ):
        raise InvalidParameterError(
            "the hyper-parameters were changed after fitting (set_params) and no longer "
            "describe the fitted rule grid; fit again before saving"
        )
    params: dict[str, Any] = dict(cfg)
    params["domain"] = list(cfg["domain"])
    if cfg["input_range"] is not None:
        params["input_range"] = cfg["input_range"].tolist()
    meta = {
        "params": params,
        "rank_": int(model.rank_),
        "n_updates_": int(model.n_updates_),
        "n_windup_": int(model.n_windup_),
    }
    arrays = {
        "input_range_": np.asarray(model.input_range_, dtype=float),
        "theta_": np.asarray(model.theta_, dtype=float),
        "Q_": np.asarray(model.Q_, dtype=float),
        "cond_": np.array(float(model.cond_)),
        "fit_residual_rms_": np.array(float(model.fit_residual_rms_)),
    }
    return write_npz(target, FBF_KIND, FBF_VERSION, meta, arrays, overwrite=overwrite)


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
    """
    if cls is None:
        from .fbf import FBFRegressor

        cls = FBFRegressor
    p = str(path)
    arrays = _open_npz(path)
    if "__header__" not in arrays and "meta" in arrays:
        params, stats = _read_v1(p, arrays)
    else:
        meta, arrays = _checked_content(p, arrays, FBF_KIND, FBF_VERSION)
        params, stats = _read_v2(p, meta, arrays)
    return _build(cls, p, params, arrays, stats)


def _read_v1(p: str, arrays: dict[str, np.ndarray]) -> tuple[dict, dict]:
    raw = arrays["meta"]
    try:
        meta = json.loads(str(raw))  # version 1 wrote Infinity / NaN tokens: accept them
    except ValueError:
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
        stats = {k: meta[k] for k in ("rank_", "n_updates_", "n_windup_")}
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


def _build(cls: type, p: str, params: dict, arrays: dict[str, np.ndarray], stats: dict) -> Any:
    missing = [k for k in _STATE_ARRAYS if k not in arrays]
    if missing:
        raise FileFormatError(f"{p!r}: an FBFRegressor file without the arrays {missing}")
    if isinstance(params.get("domain"), list):
        params["domain"] = tuple(params["domain"])
    try:
        model = cls(**params)
        cfg = model._validated(model.get_params())
    except (TypeError, NimcError) as err:
        raise FileFormatError(
            f"{p!r}: the saved hyper-parameters are invalid ({err}); the file is damaged "
            "or was written by another program"
        ) from None
    for name in _STATE_ARRAYS:
        arr = arrays[name]
        if arr.dtype.kind not in "iuf":
            raise FileFormatError(f"{p!r}: {name} has dtype {arr.dtype}, not float")
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            idx = tuple(int(i) for i in bad[0])
            raise FileFormatError(
                f"{p!r}: {name} holds {float(arr[idx])!r} at index {idx}; a saved model must be "
                "finite (the file is damaged, or the model had diverged when it was saved)"
            )
    rng = np.asarray(arrays["input_range_"], dtype=float)
    if rng.ndim != 2 or rng.shape[1] != 2:
        raise FileFormatError(f"{p!r}: input_range_ has shape {rng.shape}, not (n_inputs, 2)")
    try:
        state = model._state(cfg, rng, 0)
    except NimcError as err:
        raise FileFormatError(f"{p!r}: the saved rule grid is invalid ({err})") from None
    L = state["n_rules_"]
    theta = np.array(arrays["theta_"], dtype=float)
    Q = np.ascontiguousarray(arrays["Q_"], dtype=float)
    if theta.shape != (L,) or Q.shape != (L, L):
        raise FileFormatError(
            f"{p!r}: theta_ {theta.shape} and Q_ {Q.shape} do not fit the {L} rules of its "
            f"hyper-parameters (expected ({L},) and ({L}, {L}))"
        )
    try:
        state.update(
            theta_=theta,
            Q_=Q,
            rank_=_as_int(stats["rank_"]),
            cond_=_as_float(stats["cond_"]),
            fit_residual_rms_=_as_float(stats["fit_residual_rms_"]),
        )
        n_updates, n_windup = _as_int(stats["n_updates_"]), _as_int(stats["n_windup_"])
    except (TypeError, ValueError) as err:
        raise FileFormatError(f"{p!r}: its fit statistics are damaged ({err})") from None
    model.__dict__.update(state)
    model.n_updates_, model.n_windup_ = n_updates, n_windup
    return model


def _as_int(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ValueError(f"expected a count, got {v!r}")
    return v


def _as_float(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"expected a number, got {v!r}")
    return float(v)
