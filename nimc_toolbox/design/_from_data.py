"""The fuzzy inverse from logged data: no model, order unknown (§3.6; §5's future work).

:func:`identify_from_data` takes a log of applied inputs and noisy measured outputs
(:class:`~nimc_toolbox.design.IdentificationData`) and returns the same
:class:`~nimc_toolbox.controllers.FuzzyInverse` inside an
:class:`~nimc_toolbox.design.IdentificationResult` that
:func:`~nimc_toolbox.design.identify` builds from a model, so the NIMC, the adaptive
strategy, the compiled engines and the C export take it unchanged:

1. the outputs and their derivatives at the middle of every hold interval, by a centred
   Savitzky-Golay window chosen from the data (:mod:`~nimc_toolbox.design._derivatives`):
   the features the robust NIMC feeds its inverse (mid-interval state, mean highest
   derivative; :func:`~nimc_toolbox.controllers.interval_features`), with the applied
   inputs as targets;
2. intervals within half a window of a jump of the input are left out (the polynomial
   cannot follow the kink the jump puts in y^(n-1), and the features there are biased);
3. the order, unless given: Lipschitz quotients and a cross-validated FBF fit over the
   candidates (:func:`~nimc_toolbox.design.select_order`);
4. one FBF expansion per input fitted on the first part of the log and validated on the
   held-out rest (predicted against applied u), the coverage of its rule grid measured
   (:func:`~nimc_toolbox.design._coverage.model_coverage`); a log that cannot support
   the model is refused with the reason (:class:`~nimc_toolbox.exceptions.DataQualityError`).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ..controllers import FuzzyInverse
from ..exceptions import (
    CoverageWarning,
    DataQualityError,
    IllConditionedWarning,
    InvalidParameterError,
)
from ..filters import FilterSpec
from ..fuzzy import FBFRegressor
from ._coverage import model_coverage
from ._data import IdentificationData
from ._derivatives import centred_weights, smooth_derivatives
from ._identification import IdentificationResult
from ._loop_selection import forward_model, select_by_loop
from ._order import OrderSelection, fewest_within, select_order
from ._reach import REACH, filter_reach, loop_filter
from ._span import SpanCoverage, span_coverage

__all__ = [
    "DEFAULT_RIDGE",
    "JUMP_SHARE",
    "MAX_VALIDATION_RMS",
    "N_MF_CHOICES",
    "DataIdentificationResult",
    "identify_from_data",
    "matched_inputs",
]

MAX_VALIDATION_RMS = 0.5
"""Held-out RMS error of u over its standard deviation above which the fit is refused."""

N_MF_CHOICES = (3, 4, 5, 6, 7)
"""Terms per feature tried by ``n_mf="auto"`` (those whose rules get
:data:`SAMPLES_PER_RULE` training intervals each)."""

SAMPLES_PER_RULE = 6
"""Training intervals per rule a choice of ``n_mf="auto"`` needs (the identification's
own rule, :func:`~nimc_toolbox.design._identification.default_samples`)."""

DEFAULT_RIDGE = 0.1
"""Default ridge strength toward the affine prior, in samples: the regressor's rows are
normalised firing shares, so the prior weighs at a rule like a tenth of one sample that
fires it alone. Rules the log fires follow the data; rules it never fires (the domain
beyond the log, :mod:`~nimc_toolbox.design._reach`) follow the data's affine trend. One
sample (1.0, the previous default) pulled the few rules at a hardening spring's steep
ends toward the affine trend (u 0.86 fitted where the plant needs 1.10 at 0.02 m);
0.1 with up to 7 terms per feature took its three seeds from 12-33x to 2.2-6.6x."""

JUMP_SHARE = 0.02
"""A change of the input between samples larger than this share of its logged span is a
jump; intervals within half a smoothing window of one are left out."""


@dataclass(frozen=True)
class DataIdentificationResult(IdentificationResult):
    """What :func:`identify_from_data` learned from a log (an :class:`IdentificationResult`).

    ``run`` is None (the data came from a log, not a run) and ``validation`` None (there
    is no model to run a closed loop on); the held-out check is ``validation_rms``.

    Attributes
    ----------
    order : int
        The plant order used.
    selection : OrderSelection or None
        The evidence behind the order (None when it was given).
    window : tuple of int
        Savitzky-Golay window per output (samples).
    noise_sd : tuple of float
        Noise level estimated per output (the log's units).
    n_train : int
        Intervals used for the fit (the next ones validate).
    validation_rms : list of float
        Held-out RMS error of u over its standard deviation, per input.
    loop_scores : tuple of (int, int, float)
        With ``select="loop"``: (window, terms per feature, score) of every candidate.
    span : SpanCoverage or None
        With ``region`` given: how much of it the log's smoothed outputs span
        (:func:`~nimc_toolbox.design._span.span_coverage`).
    kept : numpy.ndarray of bool, shape (N,)
        Intervals used (inside the log's windows, away from input jumps, in the region).
    data : IdentificationData
    inverse, features, targets, fit_rms, relative_fit_rms, cond, rank : as in IdentificationResult
        The fit, as :class:`IdentificationResult` has them.
    run, recipe, validation, coverage, attempts, region, dt, hold, notes : as there
        :class:`IdentificationResult`'s (``run`` and ``validation`` None: no model ran).
    """

    order: int = 0
    selection: OrderSelection | None = None
    window: tuple[int, ...] = ()
    noise_sd: tuple[float, ...] = ()
    n_train: int = 0
    validation_rms: list[float] = field(default_factory=list)
    kept: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    data: IdentificationData | None = field(default=None, repr=False)
    loop_scores: tuple[tuple[int, int, float], ...] = ()
    span: SpanCoverage | None = None

    def plot_validation(self, ax: object = None) -> object:
        """Predicted against applied u over the held-out intervals (first input).

        Parameters
        ----------
        ax : matplotlib Axes, optional

        Returns
        -------
        matplotlib Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 3))
        X = self.inverse.features(self.features, 0)
        pred = self.inverse.models[0].predict(X[self.n_train :])
        ax.plot(self.targets[self.n_train :, 0], lw=0.8, label="applied u")
        ax.plot(pred, lw=0.8, label="inverse's u")
        ax.set_xlabel("held-out interval")
        ax.set_title(f"held-out rms {self.validation_rms[0]:.3g} (relative)")
        ax.legend(fontsize=8)
        return ax


def matched_inputs(u: np.ndarray, window: int, degree: int) -> np.ndarray:
    """The inputs smoothed as the outputs were: a centred least-squares polynomial.

    Parameters
    ----------
    u : numpy.ndarray of shape (N, m)
        The input of each hold interval.
    window : int
        Samples of the smoother (made odd: centred on the interval).
    degree : int
        Polynomial degree (the outputs' smoother's).

    Returns
    -------
    numpy.ndarray of shape (N, m)
        NaN where the window does not fit in the log.
    """
    w = int(window) + (1 - int(window) % 2)
    W = centred_weights(1, w, degree)[0]
    out = np.full(u.shape, np.nan)
    if u.shape[0] >= w:
        out[w // 2 : u.shape[0] - w // 2] = np.einsum(
            "nmw,w->nm", sliding_window_view(u, w, axis=0), W
        )
    return out


def _filter_order(filter: FilterSpec) -> int:
    """The order of a filter (the largest over a list of them)."""
    filters = filter if isinstance(filter, list | tuple) else [filter]
    return max(len(np.atleast_1d(np.squeeze(f.den[0][0]))) - 1 for f in filters)


def _kept(
    data: IdentificationData, valid: np.ndarray, half: int, region: object, jumps: bool = True
) -> np.ndarray:
    """Intervals inside the windows, away from input jumps (if ``jumps``), in the region."""
    keep = valid.copy()
    U = data.u
    span = np.maximum(np.ptp(U[1:], axis=0), 1e-300)
    where = np.abs(np.diff(U[1:], axis=0)) > JUMP_SHARE * span
    for j in np.flatnonzero(where.any(axis=1)) if jumps else ():
        # u[j + 1] -> u[j + 2]: the jump is at the end of interval j + 1
        keep[max(0, j + 1 - half) : j + 2 + half] = False
    if region is not None:
        pairs = np.broadcast_to(np.asarray(region, dtype=float), (data.y.shape[1], 2))
        y = data.y[1:]
        keep &= ((y >= pairs[:, 0]) & (y <= pairs[:, 1])).all(axis=1)
    return keep


def _fit(
    D: np.ndarray,
    U: np.ndarray,
    n_train: int,
    n_mf: int,
    sigma: float | None,
    margin: float,
    data: IdentificationData,
    ridge: float | str | None = None,
    prior: str = "zero",
    reach: np.ndarray | None = None,
) -> tuple:
    """Fit one FBF per input on the first ``n_train`` intervals; measure the rest.

    ``reach`` (q, n + 1): the half-width, about zero, each derivative feature's domain
    is widened to (level 0, the outputs, keep the data's range); None: the data's.
    """
    q, n = D.shape[1], D.shape[2] - 1
    inverse = FuzzyInverse(
        [FBFRegressor(n_mf=n_mf, sigma=sigma, margin=margin) for _ in range(q)], q, n
    )
    fit, val, rel, cond, rank, cover, notes = [], [], [], [], [], [], []
    for k, model in enumerate(inverse.models):
        X = inverse.features(D, k)
        if reach is not None:
            model.input_range = _domain(X[:n_train], inverse.structure[k], reach, margin)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", IllConditionedWarning)
            model.fit(X[:n_train], U[:n_train, k], ridge=ridge, prior=prior)
        notes += [str(w.message) for w in caught]
        sd = max(float(U[:, k].std()), 1e-300)
        fit.append(float(model.fit_residual_rms_))
        rel.append(float(model.fit_residual_rms_) / sd)
        err = model.predict(X[n_train:]) - U[n_train:, k]
        val.append(float(np.sqrt(np.mean(err**2))) / sd)
        cond.append(float(model.cond_))
        rank.append(int(model.rank_))
        names = [data.output_names[j] + "'" * lv for j, lv in inverse.structure[k]]
        cover.append(model_coverage(model, X[:n_train], names))
    return inverse, fit, val, rel, cond, rank, cover, notes


def _n_mf_tries(n_mf: int | str, n_features: int, n_train: int) -> tuple[int, ...]:
    """``n_mf`` given, or the :data:`N_MF_CHOICES` whose rules the training part can hold.

    A choice is tried while its rules (``n_mf ** n_features``) get at least
    :data:`SAMPLES_PER_RULE` training intervals each; the smallest choice always is.
    """
    if n_mf != "auto":
        return (int(n_mf),)
    fits = tuple(k for k in N_MF_CHOICES if k**n_features * SAMPLES_PER_RULE <= n_train)
    return fits or N_MF_CHOICES[:1]


def _domain(
    X: np.ndarray, structure: Sequence[tuple[int, int]], reach: np.ndarray, margin: float
) -> np.ndarray:
    """The data's range widened by ``margin``, derivative levels to at least +-reach."""
    lo, hi = X.min(axis=0), X.max(axis=0)
    span = hi - lo
    widen = np.where(span > 0.0, margin * span, 1.0)
    rng = np.column_stack([lo - widen, hi + widen])
    for c, (j, level) in enumerate(structure):
        if level >= 1:
            rng[c, 0] = min(rng[c, 0], -reach[j, level])
            rng[c, 1] = max(rng[c, 1], reach[j, level])
    return rng


def identify_from_data(
    data: IdentificationData,
    filter: FilterSpec,
    *,
    order: int | str = "auto",
    region: Sequence[tuple[float, float]] | None = None,
    candidates: Sequence[int] = (1, 2, 3, 4),
    n_mf: int | str = "auto",
    sigma: float | None = None,
    margin: float = 0.1,
    validation: float = 0.25,
    window: int | None = None,
    method: str = "cv",
    closed_loop: bool = False,
    ridge: float | str | None = DEFAULT_RIDGE,
    ridge_prior: str = "affine",
    select: str = "held-out",
    reach: float | None = REACH,
) -> DataIdentificationResult:
    """Learn a :class:`~nimc_toolbox.controllers.FuzzyInverse` from a log (module docstring).

    Parameters
    ----------
    data : IdentificationData
        The log (checked: :meth:`IdentificationData.check`).
    filter : control.TransferFunction or sequence of them
        The reference filter of the loop the inverse will run in; its order must be at
        least the plant's (§3.7).
    order : int or "auto", default "auto"
        The plant order; ``"auto"`` chooses it among ``candidates``.
    region : sequence of (float, float), optional
        Output region to learn over (one pair per output), e.g. the plant's operating
        range: intervals outside it are left out, and a log whose smoothed outputs span
        less than :data:`~nimc_toolbox.design._span.MIN_SPAN_SHARE` of it is flagged
        (a :class:`~nimc_toolbox.exceptions.CoverageWarning` and a note: the inverse
        beyond the logged span follows the ridge's prior, not the plant). Default the
        whole log, unchecked.
    candidates : sequence of int, default (1, 2, 3, 4)
    n_mf : int or "auto", default "auto"
        Gaussian terms per feature; ``"auto"`` takes the fewest of
        :data:`N_MF_CHOICES` whose held-out error is within
        :data:`~nimc_toolbox.design._order.CV_TOLERANCE` of the smallest (the order's
        rule: on the pendulum's closed-loop log at 0.1 % noise, 4 terms held out 4.5 %
        better than 3 and their adaptive NIMC fell over on Table 4.2; 3 tracked).
    sigma : float, optional
        Their width (eq 2.16); default the centres' spacing.
    margin : float, default 0.1
        Widening of each feature's data range.
    validation : float, default 0.25
        Share of the usable intervals, at the log's end, held out for validation.
    window : int, optional
        Savitzky-Golay window in samples (default chosen from the data).
    method : {"cv", "lipschitz"}, default "cv"
        Which evidence chooses the order (:func:`select_order`).
    closed_loop : bool, default False
        The log is of the plant under a stabilising controller (e.g. a PID tracking
        ``excitation(kind="reference")``) that saw the noisy sensor, so its input moves
        every sample: instead of leaving out the intervals near input jumps, the
        targets are the inputs smoothed by the outputs' own window (the same
        polynomial fit, level 0: :func:`matched_inputs`), which matches the
        smoothing the derivatives went through. The regression is the same. The
        order is still chosen on the applied inputs: the smoothed input's kernel is
        not the derivatives' (each level of the polynomial fit weighs the samples
        differently), and the needless higher derivatives of a larger candidate can
        soak up that mismatch, which would favour them.
    ridge : float > 0, "gcv" or None, default :data:`DEFAULT_RIDGE` (0.1)
        Tikhonov term on the rule consequents (:meth:`FBFRegressor.fit`), its strength
        given (in samples: the regressor's rows are normalised firing shares) or chosen
        by generalised cross-validation; None: the unregularised fit (the earlier
        default, with the data's domain).
    ridge_prior : {"affine", "zero"}, default "affine"
        What the ridge shrinks toward: an affine fit of u at each rule's centre, or zero.
    select : {"held-out", "loop"}, default "held-out"
        How the smoothing window and ``n_mf`` are chosen. "held-out": the window from
        the data and the terms by the held-out error of u (as before). "loop" (one
        input, one output; ``window`` and ``n_mf`` not given): every pair of 0.7, 1,
        1.5, 2 and 3 times the data's window and :data:`N_MF_CHOICES` is scored by
        the NIMC with its inverse run on a forward FBF model of the log (``select_by_loop`` in
        ``nimc_toolbox.design._loop_selection``); the scores are in ``loop_scores``.
    reach : float > 0 or None, default :data:`~nimc_toolbox.design._reach.REACH` (2.0)
        Each derivative feature's domain spans at least +- ``reach`` times the peak of
        that derivative of the filter's response to a step across the logged output
        span (:func:`~nimc_toolbox.design._reach.filter_reach`, with the filter of the
        plant's order: :func:`~nimc_toolbox.design._reach.loop_filter`): what the NIMC
        will ask. Beyond the log the rules there follow the ridge's prior. None: the
        data's range widened by ``margin`` (the earlier default).

    Returns
    -------
    DataIdentificationResult

    Raises
    ------
    InvalidParameterError
        For a bad ``order``, ``validation`` or data type, or a filter of lower order
        than the plant's.
    DataQualityError
        If the log fails its checks, too few intervals are usable, or the held-out
        error exceeds :data:`MAX_VALIDATION_RMS` (``problem="unsupported"``, with the
        numbers and what to change).
    """
    if not isinstance(data, IdentificationData):
        raise InvalidParameterError(
            f"data must be an IdentificationData, got {type(data).__name__}"
        )
    if not 0 < validation < 1:
        raise InvalidParameterError(f"validation must lie in (0, 1), got {validation!r}")
    if select not in ("held-out", "loop"):
        raise InvalidParameterError(f"select must be 'held-out' or 'loop', got {select!r}")
    if reach is not None and not (
        isinstance(reach, int | float) and np.isfinite(reach) and reach > 0
    ):
        raise InvalidParameterError(f"reach must be a number > 0 or None, got {reach!r}")
    if region is not None:
        try:
            pairs = np.broadcast_to(np.asarray(region, dtype=float), (data.y.shape[1], 2))
        except ValueError:
            pairs = None
        if pairs is None or not (np.isfinite(pairs).all() and (pairs[:, 0] < pairs[:, 1]).all()):
            raise InvalidParameterError(
                f"region must be one finite (low, high) pair with low < high per output "
                f"({data.y.shape[1]} here), got {region!r}"
            )
    if select == "loop":
        return _by_loop(
            data, filter, order=order, region=region, candidates=candidates, n_mf=n_mf,
            sigma=sigma, margin=margin, validation=validation, window=window, method=method,
            closed_loop=closed_loop, ridge=ridge, ridge_prior=ridge_prior, reach=reach,
        )  # fmt: skip
    notes = data.check()
    if order == "auto":
        top = max(int(m) for m in candidates)
    elif isinstance(order, int) and not isinstance(order, bool) and order >= 1:
        top = order
    else:
        raise InvalidParameterError(f"order must be an integer >= 1 or 'auto', got {order!r}")
    dt, q = data.dt, data.y.shape[1]
    smooth = smooth_derivatives(data.y, dt, top, window=window)
    half = max(smooth.window) // 2
    keep = _kept(data, smooth.valid, half, region, jumps=not closed_loop)
    if closed_loop:
        inputs = matched_inputs(data.u[1:], max(smooth.window) + 1, smooth.degree)
        keep &= np.isfinite(inputs).all(axis=1)
    else:
        inputs = data.u[1:]
    U = inputs[keep]
    U_order = data.u[1:][keep]  # the order is judged on the applied inputs (docstring)
    feats = smooth.levels[keep].transpose(0, 2, 1)  # (N, q, top + 1)
    if len(U) < 50:
        raise DataQualityError(
            f"only {len(U)} of {len(keep)} intervals are usable (inside the smoothing "
            f"window {max(smooth.window)}, away from input jumps, inside the region): log "
            "longer, hold each input level longer or slew it (excitation(rate_limit=...))"
            + (
                ""
                if closed_loop
                else "; a log of a closed loop (a controller moving u at every sample) is "
                "learned with closed_loop=True (nimc identify --closed-loop)"
            ),
            "unsupported",
        )
    selection = None
    if order == "auto":
        per = {int(m): feats[:, :, : int(m) + 1] for m in candidates}
        # the candidates are judged by the fit the inverse gets (its ridge and prior):
        # unregularised, sparse rules of an open-loop log's thin feature set extrapolate
        # wildly into the held-out blocks (module _order, select_order's ridge)
        cv_ridge = float(ridge) if isinstance(ridge, int | float) else None
        selection = select_order(
            per, U_order, block=max(smooth.window), method=method, ridge=cv_ridge,
            prior=ridge_prior,
        )  # fmt: skip
        n = selection.order
    else:
        n = int(order)
    f_order = _filter_order(filter)
    if f_order < n:
        raise InvalidParameterError(
            f"the data give the plant order {n} but the filter has order {f_order}: the "
            f"NIMC needs a filter of at least the plant's order (§3.7); design it with "
            f"design_filter(ts, zeta, order={n})"
        )
    D = np.ascontiguousarray(feats[:, :, : n + 1])
    n_train = round(len(D) * (1 - validation))
    tries = _n_mf_tries(n_mf, D.shape[1] * D.shape[2], n_train)
    peaks = None
    if reach is not None:  # what the NIMC will ask, per output (module _reach)
        lf = loop_filter(filter, n, q)
        peaks = np.array(
            [
                float(reach) * filter_reach(lf[j], n, float(np.ptp(D[:n_train, j, 0])))
                for j in range(q)
            ]
        )
    try:
        fits = [
            _fit(D, U, n_train, int(k), sigma, margin, data, ridge, ridge_prior, peaks)
            for k in tries
        ]
    except InvalidParameterError as exc:
        if order == "auto" or "max_rules" not in str(exc):
            raise
        raise InvalidParameterError(  # the order the user gave is what made the rules
            f"order={n}: the inverse's inputs are y and its {n} derivatives "
            f"({D.shape[1] * D.shape[2]} inputs), too many for a rule base: {exc}; give a "
            "lower order (or order='auto')"
        ) from None
    best = fewest_within([max(f[2]) for f in fits])  # parsimony, as the order's choice
    inverse, fit, val, rel, cond, rank, cover, caught = fits[best]
    notes += caught
    if len(tries) > 1:
        notes.append(
            "terms per feature by the held-out error: "
            + ", ".join(f"{k}: {max(f[2]):.3g}" for k, f in zip(tries, fits, strict=True))
        )
    n_mf = tries[best]
    worst = int(np.argmax(val))
    if not val[worst] <= MAX_VALIDATION_RMS:
        c = cover[worst]
        raise DataQualityError(
            f"the log cannot support the model: on the held-out {validation:.0%} the "
            f"inverse for input {data.input_names[worst]!r} misses u by {val[worst]:.0%} "
            f"of its spread (training {rel[worst]:.0%}; order {n}, {n_mf} terms per "
            f"feature, {c.covered:.0%} of {inverse.models[worst].n_rules_} rules with data"
            f"{'; sparse: ' + '; '.join(c.sparse_terms[:4]) if c.sparse_terms else ''}): log "
            "longer or with a richer excitation (nimc_toolbox.design.excitation), give the "
            "order, or fewer terms (n_mf)",
            "unsupported",
        )
    span = None
    if region is not None:
        pairs = np.broadcast_to(np.asarray(region, dtype=float), (q, 2))
        span = span_coverage(D[:, :, 0], pairs, data.output_names)
        notes += span.describe()
        if not span.ok:
            warnings.warn(
                "; ".join(span.describe())
                + ": beyond the logged span the inverse extrapolates (the ridge's prior, not "
                "the plant). Log with references or inputs that take the output to the "
                "region's ends (a faster loop, longer holds: nimc_toolbox.design.excitation)",
                CoverageWarning,
                stacklevel=2,
            )
    lo = np.nanmin(data.y, axis=0)
    hi = np.nanmax(data.y, axis=0)
    learned = (
        tuple((float(a), float(b)) for a, b in zip(lo, hi, strict=True))
        if region is None
        else tuple(map(tuple, np.broadcast_to(np.asarray(region, float), (q, 2)).tolist()))
    )
    # the span relative adaptation settings are fractions of (Adaptation's scale)
    inverse.operating_range = learned
    inverse.input_range = data.input_range  # the data's: the input guard's (None: none)
    return DataIdentificationResult(
        inverse,
        D,
        U,
        fit,
        rel,
        cond,
        rank,
        None,  # type: ignore[arg-type]  # no run: the data came from a log
        coverage=cover,
        region=learned,
        dt=float(dt),
        notes=tuple(notes),
        order=n,
        selection=selection,
        window=smooth.window,
        noise_sd=smooth.noise_sd,
        n_train=n_train,
        validation_rms=val,
        kept=keep,
        data=data,
        span=span,
    )


def _by_loop(data: IdentificationData, filter: FilterSpec, **kw) -> DataIdentificationResult:
    """``identify_from_data(select="loop")``: the order, then window and terms by the loop."""
    if data.u.shape[1] != 1 or data.y.shape[1] != 1:
        raise InvalidParameterError(
            f"select='loop' needs one input and one output, got {data.u.shape[1]} and "
            f"{data.y.shape[1]}: use select='held-out'"
        )
    if kw["window"] is not None or kw["n_mf"] != "auto":
        raise InvalidParameterError(
            "select='loop' chooses window and n_mf: leave them at their defaults "
            f"(got window={kw['window']!r}, n_mf={kw['n_mf']!r})"
        )
    first = identify_from_data(data, filter, **kw)  # the order (and the held-out choice)
    n = first.order
    kw = {**kw, "order": n}
    base = identify_from_data(data, filter, **{**kw, "n_mf": N_MF_CHOICES[0]})
    model = forward_model(base.features[:, 0, :], base.targets[:, 0])

    def build(w: int, k: int) -> DataIdentificationResult:
        return identify_from_data(data, filter, **{**kw, "window": w, "n_mf": k})

    best, scores = select_by_loop(build, base.window[0], N_MF_CHOICES, model, filter, data.dt)
    pick = best if best is not None else first
    line = "window and terms by the loop on the log's model: " + ", ".join(
        f"({w}, {k}): {v:.3g}" for w, k, v in scores
    )
    if best is None:
        line += "; every candidate diverged, kept the held-out choice"
    return dataclasses.replace(
        pick,  # type: ignore[arg-type]
        selection=first.selection,
        notes=(*pick.notes, line),  # type: ignore[union-attr]
        loop_scores=tuple(scores),
    )
