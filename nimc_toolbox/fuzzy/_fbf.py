"""The fuzzy basis function (FBF) expansion as a scikit-learn-style regressor (§2.4-2.5).

:class:`FBFRegressor` is the fuzzy model the NIMC controller is made of: a grid rule
base of Gaussian terms (eq 2.16) on a normalised domain, product inference and
centre-average defuzzification (eq 2.22), so the output is linear in the rule
consequents ``theta_`` (eq 2.24). ``fit`` is batch least squares (eq 2.41/2.42),
``partial_fit`` recursive least squares with forgetting (eq 2.51), row by row.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._threads import one_blas_thread
from .._validation import as_real_array, check_bool, check_int
from ..exceptions import (
    IllConditionedWarning,
    InvalidParameterError,
    NonFiniteError,
    NotFittedError,
    ShapeError,
)
from . import _fbf_state as _state
from ._basis import TINY, fbf_basis, fbf_basis_symbolic, fbf_predict, fbf_predict_symbolic
from ._fbf_setup import (
    check_fit_budget,
    check_X,
    check_Xy,
    grid_state,
    range_from_data,
    uninformed_state,
    validated_params,
)
from ._labels import term_labels
from ._least_squares import SOLVERS, deficient_note, rls_update, shared_from_basis
from ._plotting import plot_fbf_membership, plot_fbf_surface
from ._ridge import PRIORS, affine_prior, ridge_fit, rule_centres

__all__ = ["MAX_FIT_BYTES", "FBFRegressor", "fit_shared"]

MAX_FIT_BYTES = 2 * 1024**3
"""Memory budget of one :meth:`FBFRegressor.fit` (bytes, default 2 GiB).

``fit`` estimates what the basis matrix, its SVD and the covariance will take
(about ``8 (2 n L + 4 L^2)`` bytes for ``n`` samples and ``L`` rules) and refuses,
before computing anything, a fit above this budget. Raise it deliberately if needed."""


class FBFRegressor:
    """Fuzzy basis function expansion y(x) = sum_j theta_j p_j(x) (eq 2.24, 2.31).

    Each input is mapped linearly from its range onto the normalised ``domain`` and
    described by ``n_mf`` Gaussian terms with evenly spaced centres (Fig. 4.4); every
    combination of terms is a rule, so there are ``n_mf ** n_inputs`` rules (125 for
    the seed's pendulum models, 3125 for the robot's 5-input model).

    The constructor only stores its arguments (scikit-learn's contract):
    :meth:`set_params`, :meth:`fit` and :meth:`partial_fit` validate them, and a call
    that raises leaves the model exactly as it was.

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
    max_rules : int, default 4096
        Refuse, before allocating anything, rule bases larger than this. The cost grows
        fast with the rule count ``L``: ``Q_`` takes ``8 L^2`` bytes (134 MB at 4096
        rules), an RLS update about ``4 L^2`` operations (15 ms at 4096 rules), and the
        SVD and covariance of ``fit`` ``O(L^3)``. Measured on 2 cores: 3125 rules
        fit 2000 samples in 5 s and 6250 in 17 s, 4900 rules 60 samples in 4 s;
        10 000 rules (``n_mf=100``, 2 inputs) took 27 s and ~3 GB for 60 samples and
        30 ms per RLS update, so the default refuses them, in about 0.15 ms, with the
        estimated cost. The memory of ``fit`` is also bounded by :data:`MAX_FIT_BYTES`.
    feature_names : sequence of str, optional
        Distinct input names used when printing rules; default ``x0, x1, ...``.
    target_name : str, default "y"
        Output name used when printing rules.

    Attributes
    ----------
    n_features_in_ : int
    n_rules_ : int
    input_range_ : numpy.ndarray of shape (n_inputs, 2)
    scale_, offset_ : numpy.ndarray of shape (n_inputs,)
        The map onto the normalised domain, ``z = x * scale_ + offset_``.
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
    Outside the domain (inputs beyond ``input_range_``) the basis is still finite, sums
    to one and is exact for every finite input: the weight moves to the nearest terms,
    and far out all of it sits on the edge term, so the model extrapolates flat with
    the value of the edge rules (no 0/0, see :mod:`nimc_toolbox.fuzzy._basis`).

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
        max_rules: int = 4096,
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

    # ------------------------------------------------------------------ parameters
    @classmethod
    def _get_param_names(cls) -> list[str]:
        """Hyper-parameter names: the keyword arguments of ``__init__`` (scikit-learn)."""
        sig = inspect.signature(cls.__init__)
        return [
            p.name
            for p in sig.parameters.values()
            if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
        ]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Hyper-parameters as a dict (scikit-learn convention), as they were given.

        Parameters
        ----------
        deep : bool, default True
            Accepted for scikit-learn; this estimator holds no sub-estimators.

        Returns
        -------
        dict
            One entry per keyword of ``__init__``.
        """
        check_bool(deep, "deep")
        return {name: getattr(self, name) for name in self._get_param_names()}

    def set_params(self, **params: Any) -> FBFRegressor:
        """Set hyper-parameters (scikit-learn convention); they take effect at the next ``fit``.

        Every value is checked (together with the others) before any is set: on an error
        the model is left exactly as it was.

        Parameters
        ----------
        **params
            New values of keywords of ``__init__`` (see :meth:`get_params`).

        Returns
        -------
        FBFRegressor
            ``self``.

        Raises
        ------
        InvalidParameterError
            For an unknown name or an invalid value (naming it).
        """
        valid = self._get_param_names()
        for name in params:
            if name not in valid:
                raise InvalidParameterError(
                    f"unknown parameter {name!r}; valid parameters: {', '.join(valid)}"
                )
        validated_params({**self.get_params(), **params})
        for name, value in params.items():
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        sig = inspect.signature(type(self).__init__)
        changed = []
        for k, v in self.get_params().items():
            d = sig.parameters[k].default
            same = v is d
            if not same and type(v) is type(d):
                try:
                    same = bool(v == d)
                except (TypeError, ValueError):  # arrays compare elementwise
                    same = False
            if not same:
                changed.append(f"{k}={v!r}")
        return f"{type(self).__name__}({', '.join(changed)})"

    # ------------------------------------------------------------------ set-up
    def _check_fitted(self, method: str) -> None:
        if "theta_" not in self.__dict__:
            raise NotFittedError(
                f"this FBFRegressor is not fitted yet; call fit (or partial_fit with "
                f"input_range set) before {method}"
            )

    @staticmethod
    def _scaled_with(state: dict[str, Any], X: np.ndarray) -> np.ndarray:
        return _scaled_by(state, X)

    def _scaled(self, X: np.ndarray) -> np.ndarray:
        return self._scaled_with(self.__dict__, X)

    # ------------------------------------------------------------------ learning
    @one_blas_thread()
    def fit(
        self,
        X: ArrayLike,
        y: ArrayLike,
        *,
        solver: str = "auto",
        ridge: float | str | None = None,
        prior: str = "zero",
    ) -> FBFRegressor:
        """Batch least-squares fit (eq 2.41; eq 2.42's minimum-norm solution if singular).

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)
        y : array_like of shape (n_samples,)
        solver : {"auto", "qr", "svd", "cholesky"}, default "auto"
            The factorisation (:func:`~nimc_toolbox.fuzzy.batch_least_squares`): "qr"
            (one QR, its square factor's SVD where rules are unexcited) and "svd" (the
            first release's) give eq 2.41-2.42's minimum-norm solution; "cholesky" the
            ridge solution at the rounding of ``P^T P`` (weakly excited directions
            damped, a few seconds where "qr" took 25 s at 3125 rules); "auto" is
            "cholesky" from :data:`~nimc_toolbox.fuzzy.AUTO_CHOLESKY_PARAMS` rules on,
            else "qr" (docs/differences.md, benchmarks/README.md).
        ridge : float > 0, "gcv" or None, default None
            Tikhonov term ``ridge * |theta - theta0|^2`` on the consequents
            (:func:`~nimc_toolbox.fuzzy._ridge.ridge_fit`), its strength in the units of
            ``P^T P`` or chosen by generalised cross-validation (``"gcv"``); the strength
            used is ``ridge_``. None (default): eq 2.41-2.42 unregularised, as before.
        prior : {"zero", "affine"}, default "zero"
            ``theta0``: zero, or an affine fit of the data at each rule's centre (a rule
            the data leave empty then follows the data's trend). Only with ``ridge``.

        Returns
        -------
        FBFRegressor
            ``self``, fitted; ``rank_``, ``cond_`` and ``fit_residual_rms_`` describe the fit.

        Raises
        ------
        InvalidParameterError
            For invalid hyper-parameters, an unknown ``solver``, or a rule base or fit
            beyond ``max_rules`` or :data:`MAX_FIT_BYTES` (checked before any work, with
            the estimated cost).
        NonFiniteError, ShapeError
            For NaN/inf or misshapen data (naming the first bad entry). On any error the
            model keeps its previous fit.

        Warns
        -----
        IllConditionedWarning
            When the data do not excite every rule (``rank_ < n_rules_``).
        """
        X, y = check_Xy(X, y)
        return _fit_models([self], X, y[:, None], solver, ridge, prior)[0]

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

        Raises
        ------
        NonFiniteError, ShapeError, InvalidParameterError
            Checked for all rows before the first update: the model is then unchanged.
        NumericalError
            If the covariance loses positive definiteness; the updates of the rows
            before the failing one are kept.
        """
        cfg = validated_params(self.get_params())
        fitted = "theta_" in self.__dict__
        X, y = check_Xy(X, y, self.n_features_in_ if fitted else None)
        if not fitted:
            if cfg["input_range"] is None:
                raise NotFittedError(
                    "partial_fit on an unfitted FBFRegressor needs input_range (it never "
                    "derives the scaling from data); set input_range or call fit first"
                )
            self.__dict__.update(uninformed_state(cfg, range_from_data(cfg, X)))
        P = self.basis(X)
        lam = cfg["forgetting"]
        for p, target in zip(P, y.tolist(), strict=True):
            self.update(p, target, lam)
        return self

    def update(self, p: np.ndarray, target: float, lam: float | None = None) -> bool:
        """One RLS step on a precomputed basis row (the adaptive controller's hot path).

        Parameters
        ----------
        p : numpy.ndarray of shape (n_rules,)
            Basis row, e.g. from :meth:`basis_row`; float64.
        target : float
        lam : float, optional
            Forgetting factor in (0, 1]; default ``forgetting``.

        Returns
        -------
        bool
            True if the wind-up safeguard acted.

        Raises
        ------
        NonFiniteError
            If ``target`` or an entry of ``p`` is NaN or infinite (the index of the first
            bad entry is named); the model is unchanged.
        """
        try:
            theta, Q = self.theta_, self.Q_
        except AttributeError:
            self._check_fitted("update")
            raise
        if not math.isfinite(target):
            raise NonFiniteError(f"target must be finite, got {target!r}")
        if p.shape != theta.shape:
            raise ShapeError(f"p must have shape {theta.shape}, got {p.shape}")
        lam = self.forgetting if lam is None else lam
        if not 0.0 < lam <= 1.0:
            raise InvalidParameterError(f"lam (forgetting) must lie in (0, 1], got {lam!r}")
        acted = rls_update(theta, Q, p, target, lam, self._max_trace)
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
        if "n_features_in_" not in self.__dict__:
            raise NotFittedError("this FBFRegressor is not set up yet; call fit before basis")
        X = check_X(X, n_features=self.n_features_in_)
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
        X = check_X(X, n_features=self.n_features_in_)
        if X.shape[0] == 1:
            return np.array([self.predict_row(X[0])])
        return fbf_predict(self._scaled(X), self.centres_, self._sigmas, self.theta_)

    def _scaled_symbolic(self, x: Any) -> list[Any]:
        """The normalised inputs as CasADi expressions (:meth:`_scaled` symbolically)."""
        scale = np.asarray(self.scale_, dtype=float).ravel()
        offset = np.asarray(self.offset_, dtype=float).ravel()
        return [x[i] * float(scale[i]) + float(offset[i]) for i in range(self.n_features_in_)]

    def predict_symbolic(self, x: Any) -> Any:
        """The model's output as a CasADi expression of ``x`` (compiled loop, C export).

        Parameters
        ----------
        x : casadi.SX or casadi.MX of shape (n_inputs, 1)
            Inputs in their own units (the model's normalisation is applied).

        Returns
        -------
        casadi.SX or casadi.MX of shape (1, 1)
            Equal to :meth:`predict` at every finite input to round-off
            (:func:`~nimc_toolbox.fuzzy._basis.fbf_predict_symbolic`).
        """
        self._check_fitted("predict_symbolic")
        z = self._scaled_symbolic(x)
        return fbf_predict_symbolic(z, self.centres_, self._sigmas, self.theta_)

    def basis_symbolic(self, x: Any) -> Any:
        """The basis vector as a CasADi expression of ``x`` (the compiled adaptive loop).

        Parameters
        ----------
        x : casadi.SX or casadi.MX of shape (n_inputs, 1)
            Inputs in their own units (the model's normalisation is applied).

        Returns
        -------
        casadi.SX or casadi.MX of shape (n_rules, 1)
            Equal to :meth:`basis` at every finite input to round-off
            (:func:`~nimc_toolbox.fuzzy._basis.fbf_basis_symbolic`).
        """
        self._check_fitted("basis_symbolic")
        z = self._scaled_symbolic(x)
        return fbf_basis_symbolic(z, self.centres_, self._sigmas)

    @property
    def max_trace_(self) -> float:
        """The RLS wind-up limit :meth:`update` uses (``max_trace`` or its default)."""
        self._check_fitted("max_trace_")
        return float(self._max_trace)

    def predict_one(self, x: ArrayLike) -> float:
        """Model output at one point (checks shape and finiteness).

        Parameters
        ----------
        x : array_like of shape (n_inputs,)

        Returns
        -------
        float
        """
        self._check_fitted("predict_one")
        x = as_real_array(x, "x", finite=False)
        if x.shape != (self.n_features_in_,):
            raise ShapeError(f"x must have shape ({self.n_features_in_},), got {x.shape}")
        return self.predict_row(x)

    def _row_memberships(self, x: np.ndarray) -> tuple[np.ndarray, list[float]] | None:
        """Unnormalised memberships (n_inputs, n_mf) of one float row and their row sums.

        None for anything unusual (non-finite or huge inputs, all memberships of an input
        underflowing): the callers then take the checked, exact batch kernels.
        Small-array numpy reductions cost about a microsecond each here, so the checks and
        sums use Python floats.
        """
        lim = self._row_limit
        for v in x.tolist():
            if not -lim < v < lim:  # also false for NaN
                return None
        u = x * self._u_scale
        u += self._u_offset
        t = u[:, None] - self._u_centres
        t *= t
        np.negative(t, out=t)
        np.exp(t, out=t)
        totals = t.sum(axis=1).tolist()
        if not math.prod(totals) >= TINY:  # some input far outside the domain
            return None
        return t, totals

    def predict_row(self, x: np.ndarray) -> float:
        """Output at one row, unchecked: the control loop's fast path.

        Parameters
        ----------
        x : numpy.ndarray of shape (n_inputs,)
            Must already be a float64 array of the right shape: neither is checked (a
            wrong shape gives a numpy error or a wrong value). NaN or infinity raise
            :class:`~nimc_toolbox.exceptions.NonFiniteError` (they leave the fast path,
            so the check costs nothing there).

        Returns
        -------
        float
            ``predict(x[None])[0]`` (same maths, fewer array operations).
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

    _predict_row = predict_row  # the name the controllers used before predict_row

    def basis_row(self, x: np.ndarray) -> np.ndarray:
        """Basis vector at one row, unchecked like :meth:`predict_row` (the adaptive loop).

        Parameters
        ----------
        x : numpy.ndarray of shape (n_inputs,)
            A float64 array of the right shape (not checked).

        Returns
        -------
        numpy.ndarray of shape (n_rules,)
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
        x = as_real_array(x, "x", shape=(self.n_features_in_,))
        z = self._scaled(x[None, :])
        return float(fbf_predict(z, self.centres_, self._sigmas, self.theta_)[0])

    def score(self, X: ArrayLike, y: ArrayLike) -> float:
        """Coefficient of determination R^2 of ``predict(X)`` against ``y``.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)
            Inputs.
        y : array_like of shape (n_samples,)
            True outputs (a column of shape (n_samples, 1) is accepted).

        Returns
        -------
        float
            ``1 - SS_res / SS_tot``; NaN if ``y`` is constant.

        Raises
        ------
        NotFittedError
            Before ``fit``.
        ShapeError
            If ``X`` or ``y`` has the wrong shape or they hold different numbers of samples.
        NonFiniteError
            For NaN or infinity in ``X`` or ``y``.
        """
        self._check_fitted("score")
        X, y = check_Xy(X, y, self.n_features_in_)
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
        precision = check_int(precision, "precision", minimum=1)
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

    # persistence: the functions of _fbf_state, bound as methods
    get_state = _state.get_state
    from_state = classmethod(_state.from_state)
    from_parameters = classmethod(_state.from_parameters)
    save = _state.save
    load = classmethod(_state.load)

    # ------------------------------------------------------------------ plots
    def plot_membership(self, input_index: int = 0, *, ax: Any = None) -> Any:
        """Plot the terms of one input over its physical range (Fig. 4.4).

        Parameters
        ----------
        input_index : int, default 0
            The input whose terms are drawn.
        ax : matplotlib.axes.Axes, optional
            Axes to draw into; default a new figure's.

        Returns
        -------
        matplotlib.axes.Axes

        See Also
        --------
        nimc_toolbox.fuzzy.plot_fbf_membership
        """
        return plot_fbf_membership(self, input_index, ax=ax)

    def plot_surface(self, dims: tuple[int, int] = (0, 1), **kwargs: Any) -> Any:
        """Plot a 2-D slice of the model (see :func:`~nimc_toolbox.fuzzy.plot_fbf_surface`).

        Parameters
        ----------
        dims : (int, int), default (0, 1)
            The two inputs that vary.
        **kwargs
            ``fixed``, ``n`` and ``ax`` of :func:`~nimc_toolbox.fuzzy.plot_fbf_surface`.

        Returns
        -------
        mpl_toolkits.mplot3d.axes3d.Axes3D
        """
        return plot_fbf_surface(self, dims, **kwargs)


def _scaled_by(state: dict[str, Any], X: np.ndarray) -> np.ndarray:
    """The inputs on the normalised domain, ``X * scale_ + offset_``."""
    with np.errstate(over="ignore"):  # |x| near the largest float: z = +-inf, the limit
        return X * state["scale_"] + state["offset_"]


def _fit_params(model: FBFRegressor) -> str:
    """The hyper-parameters a fit depends on, comparable (``target_name`` is a label)."""
    params = model.get_params()
    params.pop("target_name")
    return repr(params)


@one_blas_thread()
def fit_shared(
    models: Sequence[FBFRegressor], X: ArrayLike, Y: ArrayLike, *, solver: str = "auto"
) -> list[FBFRegressor]:
    """Fit several FBF models on the same inputs at the cost of one factorisation.

    Models with equal hyper-parameters fitted on the same ``X`` share their basis matrix
    (eq 2.31); this fits model ``j`` to ``Y[:, j]`` against one factorisation of it
    (:func:`~nimc_toolbox.fuzzy.batch_least_squares_shared`), each model as its own
    :meth:`FBFRegressor.fit` would (its own copy of the covariance).

    Parameters
    ----------
    models : sequence of FBFRegressor
        Models with equal hyper-parameters (:meth:`~FBFRegressor.get_params`).
    X : array_like of shape (n_samples, n_inputs)
    Y : array_like of shape (n_samples, len(models))
    solver : {"auto", "qr", "svd", "cholesky"}, default "auto"
        As :meth:`FBFRegressor.fit`.

    Returns
    -------
    list of FBFRegressor
        ``models``, fitted.

    Raises
    ------
    InvalidParameterError
        For models whose hyper-parameters differ, an unknown ``solver``, or as
        :meth:`FBFRegressor.fit` does. On any error every model keeps its previous fit.
    ShapeError, NonFiniteError
        As :meth:`FBFRegressor.fit`.
    """
    return _fit_models(models, X, Y, solver)


def _fit_models(
    models: Sequence[FBFRegressor],
    X: ArrayLike,
    Y: ArrayLike,
    solver: str,
    ridge: float | str | None = None,
    prior: str = "zero",
) -> list[FBFRegressor]:
    """:func:`fit_shared`'s work; its warning points at the caller of ``fit``/``fit_shared``."""
    models = list(models)
    if not models or not all(isinstance(m, FBFRegressor) for m in models):
        raise InvalidParameterError("models must be a non-empty sequence of FBFRegressor")
    if solver not in SOLVERS:
        raise InvalidParameterError(f"solver must be one of {list(SOLVERS)}, got {solver!r}")
    if prior not in PRIORS:
        raise InvalidParameterError(f"prior must be one of {list(PRIORS)}, got {prior!r}")
    first = models[0]
    cfg = validated_params(first.get_params())
    for k, m in enumerate(models[1:], start=1):
        if _fit_params(m) != _fit_params(first):
            raise InvalidParameterError(
                f"fit_shared needs models with equal hyper-parameters; model {k} is {m!r}, "
                f"model 0 is {first!r}"
            )
    Y = as_real_array(Y, "Y")
    if Y.ndim == 1 and len(models) == 1:
        Y = Y[:, None]
    if Y.ndim != 2 or Y.shape[1] != len(models):
        raise ShapeError(f"Y must have shape (n_samples, {len(models)}), got {Y.shape}")
    for j in range(Y.shape[1]):
        X, _ = check_Xy(X, Y[:, j])
    state = grid_state(cfg, range_from_data(cfg, X), X.shape[0])
    check_fit_budget(
        X.shape[0], state["n_rules_"], cfg["n_mf"], state["n_features_in_"], MAX_FIT_BYTES
    )

    def basis() -> np.ndarray:  # made again after the factorisation: not held beside it
        return fbf_basis(_scaled_by(state, X), state["centres_"], state["_sigmas"])

    results, P = shared_from_basis(basis, Y, cfg["delta"], solver=solver, rebuild=True)
    lams = [None] * len(models)
    if ridge is not None:
        theta0 = np.zeros((P.shape[1], Y.shape[1]))
        if prior == "affine":
            at = rule_centres(state["centres_"], state["scale_"], state["offset_"])
            theta0 = affine_prior(X, Y, at)
        theta, lams = ridge_fit(P, Y, theta0, ridge)
        rms = np.sqrt(np.mean((Y - P @ theta) ** 2, axis=0))
        results = [
            dataclasses.replace(r, theta=theta[:, j].copy(), residual_rms=float(rms[j]))
            for j, r in enumerate(results)
        ]
    for m, res, lam in zip(models, results, lams, strict=True):
        fitted = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in state.items()}
        fitted.update(
            theta_=res.theta,
            Q_=np.ascontiguousarray(res.Q),
            rank_=res.rank,
            cond_=res.cond,
            fit_residual_rms_=res.residual_rms,
        )
        if lam is not None:
            fitted["ridge_"] = float(lam)
        m.__dict__.update(fitted)
    res = results[0]
    if res.rank < state["n_rules_"] and ridge is None:
        warnings.warn(
            IllConditionedWarning(
                f"FBFRegressor.fit: the {X.shape[0]} samples excite only rank {res.rank} "
                f"of the {state['n_rules_']} rules (cond(P^T P) = inf); the fit is the "
                + deficient_note(res)
            ),
            stacklevel=4,  # past fit or fit_shared and one_blas_thread's wrapper
        )
    return models
