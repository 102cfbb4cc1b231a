"""What :class:`~nimc_toolbox.fuzzy.FBFRegressor` checks and derives before it learns.

* :func:`validated_params`: every hyper-parameter, normalised (floats, tuples, arrays);
* data and ranges: :func:`check_X`, :func:`check_Xy`, :func:`check_range`,
  :func:`range_from_data` (the range ``fit`` takes from its data);
* the cost of a rule base and of a fit: :func:`fit_cost`, :func:`check_rule_count`
  (``max_rules``) and :func:`check_fit_budget` (``MAX_FIT_BYTES``), whose messages give
  the estimated memory and time (:func:`human_bytes`, :func:`time_estimate`);
* the state of a model: :func:`grid_state` (the rule grid and input scaling),
  :func:`uninformed_state` (the start of RLS without data) and :func:`restored_state`
  (a saved state, checked: what ``FBFRegressor.from_state`` builds on).

Each check raises a typed error (:mod:`nimc_toolbox.exceptions`) naming what it checked.
This module does not import :mod:`nimc_toolbox.fuzzy._fbf`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_real_array, check_int, check_real
from ..exceptions import InvalidParameterError, NonFiniteError, ShapeError
from ._basis import SAFE_ABS, grid_centres

__all__ = [
    "FLOP_RATE",
    "STATE_ARRAYS",
    "check_X",
    "check_Xy",
    "check_fit_budget",
    "check_range",
    "check_rule_count",
    "fit_cost",
    "grid_state",
    "human_bytes",
    "json_params",
    "range_from_data",
    "restored_state",
    "time_estimate",
    "uninformed_state",
    "validated_params",
]

FLOP_RATE = 5e10
"""Floating-point operations per second assumed for time estimates in error messages
(what the SVD and covariance products of ``fit`` reached on 2 shared cores)."""

STATE_ARRAYS = ("input_range_", "theta_", "Q_")
"""The arrays of a saved state (besides the 0-d ``cond_`` and ``fit_residual_rms_``)."""


# ---------------------------------------------------------------- hyper-parameters
def validated_params(params: Mapping[str, Any]) -> dict[str, Any]:
    """Check every hyper-parameter of an FBFRegressor; return them normalised.

    Parameters
    ----------
    params : mapping
        One entry per keyword of ``FBFRegressor.__init__`` (``get_params()``).

    Returns
    -------
    dict
        The same keys: ``domain`` a pair of floats, ``input_range`` None or a float
        array of shape (n_inputs, 2), ``feature_names`` None or a list of str, the
        numbers as int or float.

    Raises
    ------
    InvalidParameterError, NonFiniteError, ShapeError
        Naming the parameter, its value and what is accepted.
    """
    cfg: dict[str, Any] = {}
    cfg["n_mf"] = check_int(params["n_mf"], "n_mf", minimum=1)
    domain = params["domain"]
    if isinstance(domain, str | bytes) or not isinstance(domain, Sequence | np.ndarray):
        raise InvalidParameterError(f"domain must be a pair (low, high), got {domain!r}")
    if len(domain) != 2:
        raise InvalidParameterError(f"domain must be a pair (low, high), got {domain!r}")
    lo, hi = (check_real(v, f"domain[{i}]") for i, v in enumerate(domain))
    if not lo < hi or not math.isfinite(hi - lo):
        raise InvalidParameterError(f"domain must be finite with low < high, got {tuple(domain)!r}")
    cfg["domain"] = (lo, hi)
    sigma = params["sigma"]
    cfg["sigma"] = None if sigma is None else check_real(sigma, "sigma", gt=0.0)
    rng = params["input_range"]
    if rng is not None:
        rng = as_real_array(rng, "input_range", shape=(None, 2))
        check_range(rng, "input_range")
    cfg["input_range"] = rng
    cfg["forgetting"] = check_real(params["forgetting"], "forgetting", gt=0.0, le=1.0)
    cfg["delta"] = check_real(params["delta"], "delta", gt=0.0)
    cfg["margin"] = check_real(params["margin"], "margin", ge=0.0)
    mt = params["max_trace"]
    cfg["max_trace"] = None if mt is None else check_real(mt, "max_trace", gt=0.0)
    cfg["max_rules"] = check_int(params["max_rules"], "max_rules", minimum=1)
    names = params["feature_names"]
    if names is not None:
        if isinstance(names, str | bytes) or not isinstance(names, Sequence | np.ndarray):
            raise InvalidParameterError(f"feature_names must be a sequence of str, got {names!r}")
        for i, s in enumerate(names):
            if not isinstance(s, str) or not s:
                raise InvalidParameterError(
                    f"feature_names[{i}] must be a non-empty str, got {s!r}"
                )
        dup = sorted({s for s in names if list(names).count(s) > 1})
        if dup:
            raise InvalidParameterError(
                f"feature_names must be distinct (a rule would name {dup[0]!r} twice), "
                f"got {list(names)!r}"
            )
        names = [str(s) for s in names]
    cfg["feature_names"] = names
    if not isinstance(params["target_name"], str) or not params["target_name"]:
        raise InvalidParameterError(
            f"target_name must be a non-empty str, got {params['target_name']!r}"
        )
    cfg["target_name"] = params["target_name"]
    return cfg


def json_params(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`validated_params` as JSON-able values: lists for ``domain`` and ``input_range``."""
    params = dict(cfg)
    params["domain"] = list(cfg["domain"])
    if cfg["input_range"] is not None:
        params["input_range"] = cfg["input_range"].tolist()
    return params


def check_range(rng: np.ndarray, name: str) -> None:
    """Check an input range: one finite row ``[low, high]``, ``low < high``, per input.

    Parameters
    ----------
    rng : numpy.ndarray of shape (n_inputs, 2)
        Float array.
    name : str
        What it is, for the messages.

    Raises
    ------
    ShapeError
        If it has no rows.
    NonFiniteError
        For NaN or infinity (naming the row).
    InvalidParameterError
        For a row with ``low >= high`` or a span that overflows.
    """
    if rng.shape[0] == 0:
        raise ShapeError(f"{name} has no rows; give one [low, high] row per input")
    if not np.isfinite(rng).all():
        i = int(np.argwhere(~np.isfinite(rng))[0][0])
        raise NonFiniteError(f"{name} row {i} must be finite, got {rng[i].tolist()!r}")
    with np.errstate(over="ignore"):
        span = rng[:, 1] - rng[:, 0]
    bad = np.flatnonzero(~((rng[:, 1] > rng[:, 0]) & np.isfinite(span)))
    if bad.size:
        i = int(bad[0])
        raise InvalidParameterError(
            f"{name} row {i} must have low < high with a finite span, got {rng[i].tolist()!r}"
        )


def check_X(X: ArrayLike, name: str = "X", *, n_features: int | None = None) -> np.ndarray:
    """``X`` as a 2-D float array, with ``n_features`` columns if given.

    Parameters
    ----------
    X : array_like of shape (n_samples, n_inputs)
    name : str, default "X"
    n_features : int, optional
        The inputs the model was set up for.

    Returns
    -------
    numpy.ndarray of shape (n_samples, n_inputs)

    Raises
    ------
    InvalidParameterError, ShapeError
        For a non-real or misshapen array (NaN and infinity are accepted).
    """
    X = as_real_array(X, name, ndim=2)
    if n_features is not None and X.shape[1] != n_features:
        raise ShapeError(
            f"{name} has {X.shape[1]} features, but this FBFRegressor was set up for {n_features}"
        )
    return X


def check_Xy(
    X: ArrayLike, y: ArrayLike, n_features: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Training data: finite ``X`` of shape (n, n_inputs) and ``y`` of shape (n,), n >= 1.

    A column ``y`` of shape (n, 1) is accepted. Raises as :func:`check_X`, and
    :class:`~nimc_toolbox.exceptions.NonFiniteError` for NaN or infinity.
    """
    X = check_X(X, n_features=n_features)
    y = as_real_array(y, "y")
    if y.ndim == 2 and y.shape[1] == 1:
        y = y[:, 0]
    if y.ndim != 1:
        raise ShapeError(f"y must have shape (n_samples,), got {y.shape}")
    if y.shape[0] != X.shape[0]:
        raise ShapeError(f"X has {X.shape[0]} samples but y has {y.shape[0]}")
    if X.shape[0] == 0:
        raise ShapeError("X and y hold no samples")
    big = np.abs(y) > MAX_TARGET
    if big.any():
        i = int(np.flatnonzero(big)[0])
        raise InvalidParameterError(
            f"y[{i}] = {float(y[i])!r} is beyond |y| <= {MAX_TARGET:g}, where least squares "
            "overflows; rescale the targets"
        )
    return X, y


MAX_TARGET = 1e150
"""Largest target magnitude a fit takes (squares and products of larger ones overflow)."""


def range_from_data(cfg: Mapping[str, Any], X: np.ndarray) -> np.ndarray:
    """The input range of a fit: ``input_range``, or that of ``X`` widened by ``margin``.

    Parameters
    ----------
    cfg : mapping
        :func:`validated_params`.
    X : numpy.ndarray of shape (n_samples, n_inputs)

    Returns
    -------
    numpy.ndarray of shape (n_inputs, 2)
        An input with zero span in ``X`` gets ``[x - 1, x + 1]``.
    """
    if cfg["input_range"] is not None:
        rng = cfg["input_range"]
        if rng.shape[0] != X.shape[1]:
            raise ShapeError(f"input_range has {rng.shape[0]} rows but X has {X.shape[1]} columns")
        return rng
    lo, hi = X.min(axis=0), X.max(axis=0)
    with np.errstate(over="ignore", invalid="ignore"):
        span = hi - lo
        widen = np.where(span > 0.0, cfg["margin"] * span, 1.0)
        rng = np.column_stack([lo - widen, hi + widen])
    check_range(rng, "the input range derived from X")
    return rng


# ---------------------------------------------------------------- costs
def human_bytes(n: float) -> str:
    """``n`` bytes as text: ``'134 MB'``, ``'2.15 GB'``, ``'1.00e+20 bytes'``."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}" if n < 1e15 else f"{n:.2e} bytes"
    return f"{n:.0f} bytes"


def fit_cost(n_samples: float, n_rules: float) -> tuple[float, float]:
    """Rough (bytes, floating-point operations) of ``fit`` on ``n_samples`` rows.

    Memory: the basis matrix and the SVD's U (``n L`` at most each), and V, its scaled
    copy, the covariance and its symmetrisation (``L^2`` each). Work: the SVD (LAPACK
    gesdd, about ``4 n L k + 22 k^3`` with ``k = min(n, L)``, plus ``4 n L^2`` for the
    full V when ``n < L``) and the covariance product ``2 L^3``. With
    :data:`FLOP_RATE` this came within a factor 1.5 of the measured times (3125 rules
    and 6250 samples: 17 s; 6400 rules and 60 samples: 9 s; 10 000 and 60: 27 s).

    Parameters
    ----------
    n_samples, n_rules : float

    Returns
    -------
    memory, flops : float
    """
    n, L = float(n_samples), float(n_rules)
    k = min(n, L)
    memory = 8.0 * (n * L + n * k + 4.0 * L * L)
    flops = 4.0 * n * L * k + 22.0 * k * k * k + 2.0 * L * L * L
    if n < L:
        flops += 4.0 * n * L * L
    return memory, flops


def time_estimate(flops: float) -> str:
    """The time ``flops`` operations take at :data:`FLOP_RATE`, as text (``'about 9 s'``)."""
    t = flops / FLOP_RATE
    if t < 1.0:
        return "under a second"
    if t < 120.0:
        return f"about {t:.0f} s"
    if t < 7200.0:
        return f"about {t / 60:.0f} min"
    return f"about {t / 3600:.3g} h"


def check_rule_count(n_mf: int, n_inputs: int, max_rules: int, n_samples: int) -> int:
    """The number of rules ``n_mf ** n_inputs``, refused beyond ``max_rules``.

    Parameters
    ----------
    n_mf, n_inputs, max_rules : int
    n_samples : int
        Samples of the fit about to run, for the estimate in the message (0: none).

    Returns
    -------
    int
        ``n_mf ** n_inputs``.

    Raises
    ------
    InvalidParameterError
        Above ``max_rules``, with the memory and work the rule base would take.
    """
    n_rules = n_mf**n_inputs
    if n_rules > max_rules:
        big = float(min(n_rules, 10**100))  # estimates stay finite floats
        mem, flops = fit_cost(n_samples, big)
        q_bytes = 8.0 * big * big
        fit_part = (
            f"; fit on these {n_samples} samples would need about {human_bytes(mem)} "
            f"and {flops:.2g} operations ({time_estimate(flops)} at {FLOP_RATE:.0e}/s)"
            if n_samples
            else ""
        )
        raise InvalidParameterError(
            f"n_mf={n_mf} with {n_inputs} inputs makes {n_rules} rules > max_rules="
            f"{max_rules}: the covariance Q_ alone would take "
            f"{human_bytes(q_bytes)} and every RLS update "
            f"{4.0 * big * big:.2g} operations{fit_part}. Use fewer "
            "terms or inputs, or raise max_rules if that is intended"
        )
    return n_rules


def check_fit_budget(n_samples: int, n_rules: int, n_mf: int, n_inputs: int, budget: float) -> None:
    """Refuse a fit whose estimated memory (:func:`fit_cost`) exceeds ``budget`` bytes.

    Parameters
    ----------
    n_samples, n_rules, n_mf, n_inputs : int
    budget : float
        ``MAX_FIT_BYTES``.

    Raises
    ------
    InvalidParameterError
        With the estimated memory and time, and what to do instead.
    """
    mem, flops = fit_cost(n_samples, n_rules)
    if mem > budget:
        n, L = n_samples, n_rules
        raise InvalidParameterError(
            f"fit of {n} samples on {L} rules (n_mf={n_mf}, "
            f"{n_inputs} inputs) would need about {human_bytes(mem)} "
            f"(basis matrix {human_bytes(8.0 * n * L)}, covariance "
            f"{human_bytes(8.0 * L * L)}) > MAX_FIT_BYTES = {human_bytes(budget)}"
            f", and {time_estimate(flops)}; fit a subsample and continue with partial_fit, or "
            "use fewer rules"
        )


# ---------------------------------------------------------------- the rule grid
def grid_state(cfg: Mapping[str, Any], input_range: np.ndarray, n_samples: int) -> dict[str, Any]:
    """The fitted set-up of an FBF for ``input_range``, after the cost checks.

    Parameters
    ----------
    cfg : mapping
        :func:`validated_params`.
    input_range : numpy.ndarray of shape (n_inputs, 2)
        Checked by :func:`check_range`.
    n_samples : int
        Samples of the fit about to run, for :func:`check_rule_count`'s message.

    Returns
    -------
    dict
        The model's attributes but ``theta_``, ``Q_`` and the fit statistics:
        ``n_features_in_``, ``n_rules_``, ``input_range_`` (a copy), ``scale_`` and
        ``offset_`` (shape (n_inputs,)), ``centres_`` (n_inputs, n_mf), ``sigma_``,
        ``n_updates_ = n_windup_ = 0``, and the private ones of the fast paths.

    Raises
    ------
    InvalidParameterError
        For more rules than ``max_rules``, ``feature_names`` of another length, or a
        range that float64 cannot map onto the domain.
    """
    n_in = input_range.shape[0]
    n_mf = cfg["n_mf"]
    n_rules = check_rule_count(n_mf, n_in, cfg["max_rules"], n_samples)
    names = cfg["feature_names"]
    if names is not None and len(names) != n_in:
        raise InvalidParameterError(
            f"feature_names has {len(names)} names for {n_in} inputs: {names!r}"
        )
    lo, hi = cfg["domain"]
    centres = grid_centres(n_mf, (lo, hi))
    spacing = (hi - lo) / (n_mf - 1) if n_mf > 1 else hi - lo
    sigma = cfg["sigma"] if cfg["sigma"] is not None else float(spacing)
    span = input_range[:, 1] - input_range[:, 0]
    scale = (hi - lo) / span  # z = x * scale + offset
    offset = lo - input_range[:, 0] * scale
    ok = np.isfinite(scale) & np.isfinite(offset) & (scale > 0)
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        raise InvalidParameterError(
            f"input range {input_range[i].tolist()!r} of input {i} cannot be mapped onto "
            f"the domain {cfg['domain']!r} in float64"
        )
    u_scale, u_offset = scale / sigma, offset / sigma
    # the single-row fast path takes rows with |x| below this, where |z / sigma| stays
    # below SAFE_ABS; others go to the batch kernels
    with np.errstate(over="ignore", divide="ignore"):
        limit = (SAFE_ABS - float(np.abs(u_offset).max())) / float(np.abs(u_scale).max())
    max_trace = cfg["max_trace"] if cfg["max_trace"] is not None else n_rules / cfg["delta"]
    return {
        "n_features_in_": n_in,
        "n_rules_": n_rules,
        "input_range_": input_range.copy(),
        "scale_": scale,
        "offset_": offset,
        "centres_": np.tile(centres, (n_in, 1)),
        "sigma_": float(sigma),
        "_sigmas": np.full(n_in, float(sigma)),
        "_max_trace": float(max_trace),
        "_u_scale": u_scale,
        "_u_offset": u_offset,
        "_u_centres": np.tile(centres, (n_in, 1)) / sigma,
        "_row_limit": max(limit, 0.0) if math.isfinite(limit) else 0.0,
        "n_updates_": 0,
        "n_windup_": 0,
    }


def uninformed_state(cfg: Mapping[str, Any], input_range: np.ndarray) -> dict[str, Any]:
    """:func:`grid_state` with the start of RLS: ``theta_ = 0``, ``Q_ = I / delta``.

    Returns
    -------
    dict
        With ``rank_ = 0``, ``cond_ = inf`` and ``fit_residual_rms_ = nan`` (no fit).
    """
    state = grid_state(cfg, input_range, 0)
    L = state["n_rules_"]
    state.update(
        theta_=np.zeros(L),
        Q_=np.eye(L) / cfg["delta"],
        rank_=0,
        cond_=math.inf,
        fit_residual_rms_=math.nan,
    )
    return state


def restored_state(
    cfg: Mapping[str, Any], arrays: Mapping[str, ArrayLike], stats: Mapping[str, Any]
) -> dict[str, Any]:
    """The full state of a model from its saved arrays and fit statistics, checked.

    Parameters
    ----------
    cfg : mapping
        :func:`validated_params` of the saved hyper-parameters.
    arrays : mapping of str to array_like
        :data:`STATE_ARRAYS`: ``input_range_`` (n_inputs, 2), ``theta_`` (n_rules,),
        ``Q_`` (n_rules, n_rules); real and finite. Copied; other entries are ignored.
    stats : mapping
        ``rank_``, ``n_updates_``, ``n_windup_``: non-negative integers; ``cond_``,
        ``fit_residual_rms_``: real numbers (inf and nan allowed). Each may also be an
        array of shape (). Other entries are ignored.

    Returns
    -------
    dict
        :func:`grid_state` with ``theta_``, ``Q_`` and the statistics.

    Raises
    ------
    InvalidParameterError
        For a missing array or one of non-real dtype, a rule grid ``cfg`` refuses, or
        missing or invalid statistics.
    NonFiniteError
        For NaN or infinity in an array (the first is named by its index).
    ShapeError
        For arrays whose shapes do not fit the rule grid.
    """
    rng, theta, Q = _state_arrays(arrays)
    try:
        check_range(rng, "input_range_")
        state = grid_state(cfg, rng, 0)
    except (InvalidParameterError, NonFiniteError, ShapeError) as err:
        raise type(err)(f"the saved rule grid is invalid ({err})") from None
    L = state["n_rules_"]
    if theta.shape != (L,) or Q.shape != (L, L):
        raise ShapeError(
            f"theta_ {theta.shape} and Q_ {Q.shape} do not fit the {L} rules of its "
            f"hyper-parameters (expected ({L},) and ({L}, {L}))"
        )
    try:
        counts = {k: _count(stats[k]) for k in ("rank_", "n_updates_", "n_windup_")}
        floats = {k: _number(stats[k]) for k in ("cond_", "fit_residual_rms_")}
    except (KeyError, TypeError, ValueError) as err:
        raise InvalidParameterError(f"the fit statistics are damaged ({err})") from None
    state.update(theta_=theta, Q_=Q, **counts, **floats)
    return state


def _state_arrays(arrays: Mapping[str, ArrayLike]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    missing = [k for k in STATE_ARRAYS if k not in arrays]
    if missing:
        raise InvalidParameterError(f"an FBFRegressor state without the arrays {missing}")
    out = []
    for name in STATE_ARRAYS:
        arr = np.asarray(arrays[name])
        if arr.dtype.kind not in "iuf":
            raise InvalidParameterError(f"{name} has dtype {arr.dtype}, not float")
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            idx = tuple(int(i) for i in bad[0])
            raise NonFiniteError(
                f"{name} holds {float(arr[idx])!r} at index {idx}; a saved model must be "
                "finite (the state is damaged, or the model had diverged when it was saved)"
            )
        out.append(np.array(arr, dtype=float, order="C"))  # a copy: RLS works in place
    rng, theta, Q = out
    if rng.ndim != 2 or rng.shape[1] != 2:
        raise ShapeError(f"input_range_ has shape {rng.shape}, not (n_inputs, 2)")
    return rng, theta, Q


def _scalar(v: Any) -> Any:
    if isinstance(v, np.ndarray) and v.shape == ():
        return v.item()
    return v


def _count(v: Any) -> int:
    v = _scalar(v)
    if isinstance(v, bool | np.bool_) or not isinstance(v, int | np.integer) or v < 0:
        raise ValueError(f"expected a count, got {v!r}")
    return int(v)


def _number(v: Any) -> float:
    v = _scalar(v)
    if isinstance(v, bool | np.bool_) or not isinstance(v, int | float | np.integer | np.floating):
        raise ValueError(f"expected a number, got {v!r}")
    return float(v)
