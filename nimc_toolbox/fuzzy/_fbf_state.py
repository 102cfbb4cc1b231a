"""The persistence of :class:`~nimc_toolbox.fuzzy.FBFRegressor`: its state, files and grids.

:class:`~nimc_toolbox.fuzzy.FBFRegressor` binds these functions as its methods
(``get_state``, ``save``) and class methods (``from_state``, ``from_parameters``,
``load``); they live here so that the class's own module holds the model and its
evaluation, and this one what it takes to write a model down and read it back.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_real_array
from ..exceptions import InvalidParameterError, NimcError
from ._fbf_format import read_fbf_npz, write_fbf_npz
from ._fbf_setup import (
    grid_state,
    json_params,
    restored_state,
    uninformed_state,
    validated_params,
)

if TYPE_CHECKING:
    from ._fbf import FBFRegressor

__all__ = ["from_parameters", "from_state", "get_state", "load", "save"]


def get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The serialisable state of a fitted model: JSON-able metadata and arrays.

    This is what :meth:`save` writes (the version-2 layout of
    :mod:`nimc_toolbox.fuzzy._fbf_format`); :meth:`from_state` rebuilds the model.

    Returns
    -------
    meta : dict
        ``{"params": ..., "rank_": int, "n_updates_": int, "n_windup_": int}``, where
        ``params`` is ``get_params()`` checked and made JSON-able: ``domain`` a list of
        two floats, ``input_range`` None or a list of ``[low, high]`` lists,
        ``feature_names`` None or a list of str.
    arrays : dict of str to numpy.ndarray
        float64 copies: ``input_range_`` of shape (n_inputs, 2), ``theta_`` of shape
        (n_rules,), ``Q_`` of shape (n_rules, n_rules), and ``cond_`` and
        ``fit_residual_rms_`` of shape () (arrays, so ``inf`` and ``nan`` need no JSON).

    Raises
    ------
    NotFittedError
        If the model is not fitted.
    InvalidParameterError
        If the hyper-parameters were changed after fitting (``set_params``) so that
        they no longer describe the fitted rule grid: fit again first.

    Examples
    --------
    >>> m = FBFRegressor(n_mf=3, input_range=[[-1, 1]]).fit([[-0.5], [0.5]], [1.0, 2.0])
    >>> meta, arrays = m.get_state()
    >>> back = FBFRegressor.from_state(meta["params"], arrays, {**meta, **arrays})
    >>> bool(back.predict([[0.2]])[0] == m.predict([[0.2]])[0])
    True
    """
    self._check_fitted("save or get_state")
    cfg = validated_params(self.get_params())
    grid = grid_state(cfg, self.input_range_, 0)
    if (
        grid["n_rules_"] != self.n_rules_
        or not np.array_equal(grid["centres_"], self.centres_)
        or grid["sigma_"] != self.sigma_
    ):
        raise InvalidParameterError(
            "the hyper-parameters were changed after fitting (set_params) and no longer "
            "describe the fitted rule grid; fit again before saving"
        )
    meta = {
        "params": json_params(cfg),
        "rank_": int(self.rank_),
        "n_updates_": int(self.n_updates_),
        "n_windup_": int(self.n_windup_),
    }
    arrays = {
        "input_range_": np.array(self.input_range_, dtype=float),
        "theta_": np.array(self.theta_, dtype=float),
        "Q_": np.array(self.Q_, dtype=float),
        "cond_": np.array(float(self.cond_)),
        "fit_residual_rms_": np.array(float(self.fit_residual_rms_)),
    }
    return meta, arrays


def from_state(
    cls,
    params: Mapping[str, Any],
    arrays: Mapping[str, ArrayLike],
    stats: Mapping[str, Any],
) -> FBFRegressor:
    """A fitted model rebuilt from the parts :meth:`get_state` returns, all checked.

    Parameters
    ----------
    params : mapping
        Keyword arguments of the constructor (``meta["params"]``; a list ``domain``
        becomes a tuple).
    arrays : mapping of str to array_like
        ``input_range_`` of shape (n_inputs, 2), ``theta_`` of shape (n_rules,) and
        ``Q_`` of shape (n_rules, n_rules), real and finite, with ``n_rules`` the
        rules of ``params`` on ``n_inputs`` inputs. They are copied; other entries
        are ignored.
    stats : mapping
        ``rank_``, ``n_updates_`` and ``n_windup_`` (non-negative integers), ``cond_``
        and ``fit_residual_rms_`` (real numbers or arrays of shape (); inf and nan
        allowed). Other entries are ignored, so ``{**meta, **arrays}`` will do.

    Returns
    -------
    FBFRegressor
        An instance of ``cls``, fitted, predicting exactly like the model the state
        came from.

    Raises
    ------
    InvalidParameterError
        For unknown or invalid hyper-parameters, a missing array, an array of
        non-real dtype, a rule grid the hyper-parameters refuse (e.g. more rules than
        ``max_rules``), or missing or damaged statistics.
    ShapeError
        For arrays whose shapes do not fit the rule grid.
    NonFiniteError
        For NaN or infinity in an array (the first one is named by its index).
    """
    for name, value in (("params", params), ("arrays", arrays), ("stats", stats)):
        if not isinstance(value, Mapping):
            raise InvalidParameterError(f"{name} must be a dict, got {type(value).__name__}")
    kwargs = dict(params)
    if isinstance(kwargs.get("domain"), list):
        kwargs["domain"] = tuple(kwargs["domain"])
    try:
        model = cls(**kwargs)
        cfg = validated_params(model.get_params())
    except (TypeError, NimcError) as err:
        raise InvalidParameterError(
            f"the saved hyper-parameters are invalid ({err}); the state is damaged "
            "or was written by another program"
        ) from None
    model.__dict__.update(restored_state(cfg, arrays, stats))
    return model


def from_parameters(
    cls,
    *,
    theta: ArrayLike,
    n_mf: int,
    domain: tuple[float, float] = (-6.0, 6.0),
    sigma: float | None = None,
    input_range: ArrayLike,
    max_rules: int = 4096,
    feature_names: Sequence[str] | None = None,
    target_name: str = "y",
) -> FBFRegressor:
    """A fitted model with the given rule grid and consequents (no data, no covariance).

    What a reader of an interchange file (``.fll``, ``.fis``) builds: the file gives
    the grid and the consequents but no fit.

    Parameters
    ----------
    theta : array_like of shape (n_mf ** n_inputs,)
        Rule consequents, finite, in rule order (``numpy.ravel_multi_index`` over the
        inputs' term indices, input 0 slowest). Copied.
    n_mf : int
        Gaussian terms per input.
    domain : (float, float), default (-6, 6)
        The normalised domain.
    sigma : float, optional
        Width on ``domain``; default the spacing of the centres.
    input_range : array_like of shape (n_inputs, 2)
        Physical ``[low, high]`` of each input, mapped onto ``domain``.
    max_rules : int, default 4096
    feature_names : sequence of str, optional
    target_name : str, default "y"
        As for the constructor; the other hyper-parameters take their defaults.

    Returns
    -------
    FBFRegressor
        An instance of ``cls``, fitted: ``theta_ = theta``, ``Q_ = I / delta`` (no
        covariance: RLS starts uninformed), ``rank_ = 0``, ``cond_ = inf``,
        ``fit_residual_rms_ = nan``.

    Raises
    ------
    InvalidParameterError, NonFiniteError, ShapeError
        For invalid hyper-parameters (as :meth:`set_params`), a rule base beyond
        ``max_rules``, or a ``theta`` that is not finite or of shape (n_rules,).
    """
    model = cls(
        n_mf=n_mf,
        domain=domain,
        sigma=sigma,
        input_range=input_range,
        max_rules=max_rules,
        feature_names=feature_names,
        target_name=target_name,
    )
    cfg = validated_params(model.get_params())
    if cfg["input_range"] is None:
        raise InvalidParameterError("from_parameters needs the input_range of the grid")
    state = uninformed_state(cfg, cfg["input_range"])
    state["theta_"] = as_real_array(theta, "theta", shape=state["theta_"].shape).copy()
    model.__dict__.update(state)
    return model


def save(self, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
    """Save hyper-parameters and learned state to a ``.npz`` file (no pickle).

    See :func:`nimc_toolbox.fuzzy.io.save_fbf`.

    Parameters
    ----------
    path : str or path-like
        Destination; ``.npz`` is appended when missing.
    overwrite : bool, default False
        Replace an existing file (written atomically either way).

    Returns
    -------
    pathlib.Path
        The file written. :meth:`load` restores an identical model.

    Raises
    ------
    NotFittedError, InvalidParameterError
        As :meth:`get_state`, or if the destination is refused.
    """
    return write_fbf_npz(self, path, overwrite=overwrite)


def load(cls, path: str | os.PathLike[str]) -> FBFRegressor:
    """Load a model written by :meth:`save` (current or version-1 files).

    See :func:`nimc_toolbox.fuzzy.io.load_fbf`.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    FBFRegressor
        An instance of ``cls``.

    Raises
    ------
    FileNotFoundError, FileFormatError
        As :func:`nimc_toolbox.fuzzy.io.load_fbf`.
    """
    return read_fbf_npz(path, cls)
