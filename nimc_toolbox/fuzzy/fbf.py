"""The fuzzy basis function (FBF) expansion as a scikit-learn-style regressor (§2.4-2.5).

:class:`FBFRegressor` is the fuzzy model the NIMC controller is made of: a grid rule
base of Gaussian terms (eq 2.16) on a normalised domain, product inference and
centre-average defuzzification (eq 2.22), so the output is linear in the rule
consequents ``theta_`` (eq 2.24). ``fit`` is batch least squares (eq 2.41/2.42),
``partial_fit`` recursive least squares with forgetting (eq 2.51), row by row.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_float_array, check_finite_scalar, check_int, check_positive
from ..exceptions import InvalidParameterError, NotFittedError, ShapeError
from .basis import _SAFE_ABS, _TINY, fbf_basis, fbf_predict, grid_centres
from .labels import term_labels
from .least_squares import batch_least_squares, rls_update

__all__ = ["FBFRegressor"]

_FORMAT = "nimc_toolbox.FBFRegressor/1"
_PARAMS = (
    "n_mf",
    "domain",
    "sigma",
    "input_range",
    "forgetting",
    "delta",
    "margin",
    "max_trace",
    "max_rules",
    "feature_names",
    "target_name",
)


class FBFRegressor:
    """Fuzzy basis function expansion y(x) = sum_j theta_j p_j(x) (eq 2.24, 2.31).

    Each input is mapped linearly from its range onto the normalised ``domain`` and
    described by ``n_mf`` Gaussian terms with evenly spaced centres (Fig. 4.4); every
    combination of terms is a rule, so there are ``n_mf ** n_inputs`` rules (125 for
    the seed's pendulum models, 3125 for the robot's 5-input model).

    Parameters
    ----------
    n_mf : int, default 5
        Gaussian terms per input.
    domain : (float, float), default (-6, 6)
        Normalised domain the centres span.
    sigma : float, optional
        Gaussian width in eq 2.16's form ``exp(-((z - c) / sigma)**2)``, in normalised
        units. Default: the spacing of the centres (3.0 for the default grid). Widths
        well below the spacing make the expansion bumpy and the fit ill-posed.
    input_range : array_like of shape (n_inputs, 2), optional
        Physical ``[low, high]`` of each input, mapped onto ``domain``. Default: taken
        by ``fit`` from its data, widened by ``margin`` of the span on each side
        (an input with zero span gets ``[x - 1, x + 1]``). ``partial_fit`` never rescales.
    forgetting : float, default 1.0
        RLS forgetting factor lambda of eq 2.50/2.51, in (0, 1].
    delta : float, default 1e-6
        Ridge in the covariance ``Q_ = (P^T P + delta I)^-1`` left by ``fit`` (``P^T P`` is
        singular when rules outnumber samples); a model that starts with
        ``partial_fit`` starts from ``theta_ = 0`` and ``Q_ = I / delta``.
    margin : float, default 0.1
        Widening of a data-derived input range, as a fraction of its span.
    max_trace : float, optional
        RLS wind-up limit on ``trace(Q_)`` (see :func:`~nimc_toolbox.fuzzy.rls_update`).
        Default ``n_rules / delta``, the trace of the uninformed start ``I / delta``:
        the model is never allowed to become more uncertain than knowing nothing.
    max_rules : int, default 20000
        Refuse rule bases larger than this (``Q_`` alone takes ``8 * n_rules**2`` bytes).
    feature_names : sequence of str, optional
        Input names used when printing rules; default ``x0, x1, ...``.
    target_name : str, default "y"
        Output name used when printing rules.

    Attributes
    ----------
    n_features_in_ : int
    n_rules_ : int
    input_range_ : numpy.ndarray of shape (n_inputs, 2)
    centres_ : numpy.ndarray of shape (n_inputs, n_mf)
        Term centres on the normalised domain.
    sigma_ : float
    theta_ : numpy.ndarray of shape (n_rules,)
        Rule consequents; rule ``j`` combines terms ``np.unravel_index(j, (n_mf,) * n)``.
    Q_ : numpy.ndarray of shape (n_rules, n_rules)
        RLS covariance.
    rank_ : int
        Rank of the regressor matrix of the last ``fit``.
    cond_ : float
        ``cond(P^T P)`` of the last ``fit`` (``inf`` when rank-deficient). A large value
        means the data did not excite every rule: the fit is exact on the data and
        arbitrary elsewhere.
    fit_residual_rms_ : float
        RMS residual of the last ``fit`` on its own data.
    n_updates_ : int
        RLS updates since the last ``fit``.
    n_windup_ : int
        Times the RLS wind-up safeguard acted since the last ``fit``.

    Notes
    -----
    Outside the domain (inputs beyond ``input_range_``) the basis is still finite and
    sums to one: the weight moves to the nearest terms, so the model extrapolates flat
    with the value of the edge rules (no 0/0, see :mod:`nimc_toolbox.fuzzy.basis`).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(-1, 1, size=(300, 2))
    >>> y = np.sin(2 * X[:, 0]) * X[:, 1]
    >>> model = FBFRegressor(n_mf=7, input_range=[[-1, 1], [-1, 1]]).fit(X, y)
    >>> bool(np.sqrt(np.mean((model.predict(X) - y) ** 2)) < 0.05)
    True
    """

    def __init__(
        self,
        *,
        n_mf: int = 5,
        domain: tuple[float, float] = (-6.0, 6.0),
        sigma: float | None = None,
        input_range: ArrayLike | None = None,
        forgetting: float = 1.0,
        delta: float = 1e-6,
        margin: float = 0.1,
        max_trace: float | None = None,
        max_rules: int = 20_000,
        feature_names: Sequence[str] | None = None,
        target_name: str = "y",
    ) -> None:
        self.n_mf = n_mf
        self.domain = domain
        self.sigma = sigma
        self.input_range = input_range
        self.forgetting = forgetting
        self.delta = delta
        self.margin = margin
        self.max_trace = max_trace
        self.max_rules = max_rules
        self.feature_names = feature_names
        self.target_name = target_name
        self._check_params()

    # ------------------------------------------------------------------ parameters
    def _check_params(self) -> None:
        check_int(self.n_mf, "n_mf", minimum=1)
        try:
            lo, hi = (float(v) for v in self.domain)
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"domain must be a pair (low, high), got {self.domain!r}"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InvalidParameterError(
                f"domain must be finite with low < high, got {self.domain!r}"
            )
        if self.sigma is not None:
            check_positive(self.sigma, "sigma")
        if self.input_range is not None:
            _check_range(as_float_array(self.input_range, "input_range", shape=(None, 2)))
        lam = check_finite_scalar(self.forgetting, "forgetting")
        if not 0.0 < lam <= 1.0:
            raise InvalidParameterError(f"forgetting must lie in (0, 1], got {lam!r}")
        check_positive(self.delta, "delta")
        if check_finite_scalar(self.margin, "margin") < 0.0:
            raise InvalidParameterError(f"margin must be >= 0, got {self.margin!r}")
        if self.max_trace is not None:
            check_positive(self.max_trace, "max_trace")
        check_int(self.max_rules, "max_rules", minimum=1)
        if not isinstance(self.target_name, str):
            raise InvalidParameterError(f"target_name must be a str, got {self.target_name!r}")

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Hyper-parameters as a dict (scikit-learn convention)."""
        return {name: getattr(self, name) for name in _PARAMS}

    def set_params(self, **params: Any) -> FBFRegressor:
        """Set hyper-parameters (scikit-learn convention); takes effect at the next ``fit``."""
        for name, value in params.items():
            if name not in _PARAMS:
                raise InvalidParameterError(
                    f"unknown parameter {name!r}; valid parameters: {', '.join(_PARAMS)}"
                )
            setattr(self, name, value)
        self._check_params()
        return self

    def __repr__(self) -> str:
        defaults = FBFRegressor.__init__.__kwdefaults__ or {}
        changed = [
            f"{k}={v!r}"
            for k, v in self.get_params().items()
            if not (v is defaults[k] or (type(v) is type(defaults[k]) and v == defaults[k]))
        ]
        return f"FBFRegressor({', '.join(changed)})"

    # ------------------------------------------------------------------ set-up
    def _setup(self, input_range: np.ndarray) -> None:
        n_in = input_range.shape[0]
        n_rules = self.n_mf**n_in
        if n_rules > self.max_rules:
            raise InvalidParameterError(
                f"{n_in} inputs with n_mf={self.n_mf} make {n_rules} rules > max_rules="
                f"{self.max_rules}; use fewer terms or inputs, or raise max_rules"
            )
        if self.feature_names is not None:
            names = [str(s) for s in self.feature_names]
            if len(names) != n_in:
                raise InvalidParameterError(
                    f"feature_names has {len(names)} names for {n_in} inputs: {names!r}"
                )
        lo, hi = (float(v) for v in self.domain)
        centres = grid_centres(self.n_mf, (lo, hi))
        spacing = (hi - lo) / (self.n_mf - 1) if self.n_mf > 1 else hi - lo
        self.n_features_in_ = n_in
        self.n_rules_ = n_rules
        self.input_range_ = input_range.copy()
        self.centres_ = np.tile(centres, (n_in, 1))
        self.sigma_ = float(self.sigma) if self.sigma is not None else float(spacing)
        self._sigmas = np.full(n_in, self.sigma_)
        self._max_trace = (
            float(self.max_trace) if self.max_trace is not None else n_rules / self.delta
        )
        span = input_range[:, 1] - input_range[:, 0]
        self._scale = (hi - lo) / span  # z = x * scale + offset
        self._offset = lo - input_range[:, 0] * self._scale
        # single-row fast path works on z / sigma
        self._u_scale = self._scale / self.sigma_
        self._u_offset = self._offset / self.sigma_
        self._u_centres = self.centres_ / self.sigma_
        self.n_updates_ = 0
        self.n_windup_ = 0

    def _range_from_data(self, X: np.ndarray) -> np.ndarray:
        if self.input_range is not None:
            rng = as_float_array(self.input_range, "input_range", shape=(None, 2))
            if rng.shape[0] != X.shape[1]:
                raise ShapeError(
                    f"input_range has {rng.shape[0]} rows but X has {X.shape[1]} columns"
                )
            return rng
        lo, hi = X.min(axis=0), X.max(axis=0)
        span = hi - lo
        widen = np.where(span > 0.0, self.margin * span, 1.0)
        return np.column_stack([lo - widen, hi + widen])

    def _check_fitted(self, method: str) -> None:
        if not hasattr(self, "theta_"):
            raise NotFittedError(
                f"this FBFRegressor is not fitted yet; call fit (or partial_fit with "
                f"input_range set) before {method}"
            )

    def _check_X(self, X: ArrayLike, name: str = "X") -> np.ndarray:
        X = as_float_array(X, name, ndim=2)
        if hasattr(self, "n_features_in_") and X.shape[1] != self.n_features_in_:
            raise ShapeError(
                f"{name} has {X.shape[1]} features, but this FBFRegressor was set up for "
                f"{self.n_features_in_}"
            )
        return X

    def _check_Xy(self, X: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        X = self._check_X(X)
        y = as_float_array(y, "y")
        if y.ndim == 2 and y.shape[1] == 1:
            y = y[:, 0]
        if y.ndim != 1:
            raise ShapeError(f"y must have shape (n_samples,), got {y.shape}")
        if y.shape[0] != X.shape[0]:
            raise ShapeError(f"X has {X.shape[0]} samples but y has {y.shape[0]}")
        if X.shape[0] == 0:
            raise ShapeError("X and y hold no samples")
        return X, y

    def _scaled(self, X: np.ndarray) -> np.ndarray:
        return X * self._scale + self._offset

    # ------------------------------------------------------------------ learning
    def fit(self, X: ArrayLike, y: ArrayLike) -> FBFRegressor:
        """Batch least-squares fit (eq 2.41; eq 2.42's minimum-norm solution if singular).

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)
        y : array_like of shape (n_samples,)

        Returns
        -------
        FBFRegressor
            ``self``, fitted; ``rank_``, ``cond_`` and ``fit_residual_rms_`` describe the fit.
        """
        self._check_params()
        for attr in ("n_features_in_", "theta_"):
            self.__dict__.pop(attr, None)
        X, y = self._check_Xy(X, y)
        self._setup(self._range_from_data(X))
        res = batch_least_squares(self.basis(X), y, self.delta)
        self.theta_ = res.theta
        self.Q_ = np.ascontiguousarray(res.Q)
        self.rank_ = res.rank
        self.cond_ = res.cond
        self.fit_residual_rms_ = res.residual_rms
        return self

    def partial_fit(self, X: ArrayLike, y: ArrayLike) -> FBFRegressor:
        """Recursive least squares with forgetting (eq 2.51), one row at a time.

        On a fitted model this continues from ``theta_`` and ``Q_``; on an unfitted one it
        starts from ``theta_ = 0``, ``Q_ = I / delta`` and needs ``input_range``.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)
        y : array_like of shape (n_samples,)

        Returns
        -------
        FBFRegressor
            ``self``. When the wind-up safeguard acts,
            :class:`~nimc_toolbox.exceptions.RLSWindupWarning` is emitted and ``n_windup_``
            counts it.
        """
        X, y = self._check_Xy(X, y)
        if not hasattr(self, "theta_"):
            if self.input_range is None:
                raise NotFittedError(
                    "partial_fit on an unfitted FBFRegressor needs input_range (it never "
                    "derives the scaling from data); set input_range or call fit first"
                )
            self._setup(self._range_from_data(X))
            self.theta_ = np.zeros(self.n_rules_)
            self.Q_ = np.eye(self.n_rules_) / self.delta
            self.rank_, self.cond_, self.fit_residual_rms_ = 0, math.inf, math.nan
        P = self.basis(X)
        lam = float(self.forgetting)
        for p, target in zip(P, y, strict=True):
            self.update(p, float(target), lam)
        return self

    def update(self, p: np.ndarray, target: float, lam: float | None = None) -> bool:
        """One RLS step on a precomputed basis row (the adaptive controller's hot path).

        Parameters
        ----------
        p : numpy.ndarray of shape (n_rules,)
            Basis row, e.g. from :meth:`basis`.
        target : float
        lam : float, optional
            Forgetting factor; default ``forgetting``.

        Returns
        -------
        bool
            True if the wind-up safeguard acted.
        """
        acted = rls_update(
            self.theta_,
            self.Q_,
            p,
            target,
            self.forgetting if lam is None else lam,
            self._max_trace,
        )
        self.n_updates_ += 1
        self.n_windup_ += acted
        return acted

    # ------------------------------------------------------------------ evaluation
    def basis(self, X: ArrayLike) -> np.ndarray:
        """Fuzzy basis functions at ``X`` (eq 2.31).

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)

        Returns
        -------
        numpy.ndarray of shape (n_samples, n_rules)
            Rows sum to one.
        """
        if not hasattr(self, "n_features_in_"):
            raise NotFittedError("this FBFRegressor is not set up yet; call fit before basis")
        X = self._check_X(X)
        return fbf_basis(self._scaled(X), self.centres_, self._sigmas)

    def predict(self, X: ArrayLike) -> np.ndarray:
        """Model output at ``X`` (eq 2.24).

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)

        Returns
        -------
        numpy.ndarray of shape (n_samples,)
        """
        self._check_fitted("predict")
        X = np.asarray(X, dtype=float)
        if X.shape == (1, self.n_features_in_):  # one row: the fast path checks finiteness
            return np.array([self._predict_row(X[0])])
        X = self._check_X(X)
        return fbf_predict(self._scaled(X), self.centres_, self._sigmas, self.theta_)

    def predict_one(self, x: ArrayLike) -> float:
        """Model output at one point, for control loops (checks shape and finiteness only).

        Parameters
        ----------
        x : array_like of shape (n_inputs,)

        Returns
        -------
        float
        """
        self._check_fitted("predict_one")
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_features_in_,):
            raise ShapeError(f"x must have shape ({self.n_features_in_},), got {x.shape}")
        return self._predict_row(x)

    def _row_memberships(self, x: np.ndarray) -> tuple[np.ndarray, list[float]] | None:
        """Unnormalised memberships (n_inputs, n_mf) of one float row and their row sums.

        None for anything unusual (non-finite or huge inputs, all memberships of an input
        underflowing): the callers then take the checked, stabilised batch kernels.
        Small-array numpy reductions cost about a microsecond each here, so the checks and
        sums use Python floats.
        """
        u = x * self._u_scale
        u += self._u_offset
        for v in u.tolist():
            if not -_SAFE_ABS < v < _SAFE_ABS:  # also false for NaN
                return None
        t = u[:, None] - self._u_centres
        t *= t
        np.negative(t, out=t)
        np.exp(t, out=t)
        totals = t.sum(axis=1).tolist()
        if not math.prod(totals) >= _TINY:  # some input far outside the domain
            return None
        return t, totals

    def _predict_row(self, x: np.ndarray) -> float:
        """Output at one float row of the right length; the loop's fast path.

        Same maths as :func:`fbf_predict` with fewer array operations.
        """
        row = self._row_memberships(x)
        if row is None:
            return self._predict_row_checked(x)
        t, totals = row
        m = self.n_mf
        r = self.theta_.reshape(-1, m) @ t[-1]
        for i in range(self.n_features_in_ - 2, -1, -1):
            r = r.reshape(-1, m) @ t[i]
        return float(r[0]) / math.prod(totals)

    def basis_row(self, x: np.ndarray) -> np.ndarray:
        """Basis vector at one float row of the right length (the adaptive loop's path).

        Same values as ``basis(x[None])[0]``.
        """
        row = self._row_memberships(x)
        if row is None:
            return self.basis(x[None, :])[0]
        t, totals = row
        t /= np.asarray(totals)[:, None]
        p = t[0]
        for i in range(1, self.n_features_in_):
            p = np.multiply.outer(p, t[i]).ravel()
        return p

    def _predict_row_checked(self, x: np.ndarray) -> float:
        x = as_float_array(x, "x")
        z = self._scaled(x[None, :])
        return float(fbf_predict(z, self.centres_, self._sigmas, self.theta_)[0])

    def score(self, X: ArrayLike, y: ArrayLike) -> float:
        """Coefficient of determination R^2 of ``predict(X)`` against ``y``."""
        X, y = self._check_Xy(X, y)
        resid = y - self.predict(X)
        total = y - y.mean()
        ss_tot = float(total @ total)
        return 1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else math.nan

    # ------------------------------------------------------------------ rules
    def rules(self, *, precision: int = 3) -> list[str]:
        """The rule base as linguistic rules, one string per rule.

        Parameters
        ----------
        precision : int, default 3
            Significant digits of the consequents.

        Returns
        -------
        list of str
            ``"IF x0 is NB and x1 is ZE THEN y = 0.42"``, in rule order.
        """
        self._check_fitted("rules")
        names = (
            [str(s) for s in self.feature_names]
            if self.feature_names is not None
            else [f"x{i}" for i in range(self.n_features_in_)]
        )
        labels = term_labels(self.n_mf)
        shape = (self.n_mf,) * self.n_features_in_
        out = []
        for j, value in enumerate(self.theta_):
            idx = np.unravel_index(j, shape)
            premise = " and ".join(f"{n} is {labels[k]}" for n, k in zip(names, idx, strict=True))
            out.append(f"IF {premise} THEN {self.target_name} = {value:.{precision}g}")
        return out

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save hyper-parameters and learned state to a ``.npz`` file (no pickle).

        Parameters
        ----------
        path : str or path-like
            Destination; ``.npz`` is appended when missing.

        Returns
        -------
        pathlib.Path
            The file written. :meth:`load` restores an identical model.
        """
        self._check_fitted("save")
        params = self.get_params()
        if params["input_range"] is not None:
            params["input_range"] = np.asarray(params["input_range"], dtype=float).tolist()
        params["domain"] = [float(v) for v in params["domain"]]
        if params["feature_names"] is not None:
            params["feature_names"] = [str(s) for s in params["feature_names"]]
        meta = {
            "format": _FORMAT,
            "params": params,
            "rank_": int(self.rank_),
            "cond_": float(self.cond_),
            "fit_residual_rms_": float(self.fit_residual_rms_),
            "n_updates_": int(self.n_updates_),
            "n_windup_": int(self.n_windup_),
        }
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        np.savez(
            path,
            meta=np.array(json.dumps(meta)),
            input_range_=self.input_range_,
            theta_=self.theta_,
            Q_=self.Q_,
        )
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> FBFRegressor:
        """Load a model written by :meth:`save`.

        Parameters
        ----------
        path : str or path-like

        Returns
        -------
        FBFRegressor
        """
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            if meta.get("format") != _FORMAT:
                raise InvalidParameterError(
                    f"{path} is not a saved FBFRegressor (format {meta.get('format')!r}, "
                    f"expected {_FORMAT!r})"
                )
            params = meta["params"]
            params["domain"] = tuple(params["domain"])
            model = cls(**params)
            model._setup(np.array(data["input_range_"]))
            model.theta_ = np.array(data["theta_"])
            model.Q_ = np.ascontiguousarray(data["Q_"])
        for key in ("rank_", "cond_", "fit_residual_rms_", "n_updates_", "n_windup_"):
            setattr(model, key, meta[key])
        return model

    # ------------------------------------------------------------------ plots
    def plot_membership(self, input_index: int = 0, *, ax: Any = None) -> Any:
        """Plot the terms of one input over its physical range (Fig. 4.4); returns the Axes."""
        from .plotting import plot_fbf_membership

        return plot_fbf_membership(self, input_index, ax=ax)

    def plot_surface(self, dims: tuple[int, int] = (0, 1), **kwargs: Any) -> Any:
        """Plot a 2-D slice of the model (see :func:`~nimc_toolbox.fuzzy.plot_fbf_surface`)."""
        from .plotting import plot_fbf_surface

        return plot_fbf_surface(self, dims, **kwargs)


def _check_range(rng: np.ndarray) -> None:
    bad = np.flatnonzero(~(rng[:, 1] > rng[:, 0]))
    if bad.size:
        i = int(bad[0])
        raise InvalidParameterError(
            f"input_range row {i} must have low < high, got {rng[i].tolist()!r}"
        )
