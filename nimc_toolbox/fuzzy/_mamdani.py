"""Mamdani fuzzy logic systems (§2.3): rule base, inference engine, defuzzifiers.

With the singleton fuzzifier the sup-star composition of eq 2.12 reduces exactly to
evaluating each rule's implication at the crisp input, for every t-norm of eq 2.13
(T(1, z) = z and T(0, z) = 0), so ``B_l(y) = I(w_l * a_l(x), G_l(y))`` with a_l the
premise degree (eq 2.9 min or 2.10 product) and w_l the rule weight. The rule outputs
are aggregated by a t-conorm or t-norm (eq 2.14; see
:mod:`nimc_toolbox.fuzzy._operators` for which goes with which implication) over a
discretised output universe, and defuzzified by

* ``"maximum"``: the largest of the maxima of B (eq 2.19, on the grid);
* ``"centre_average"``: sum_l ybar_l B_l(ybar_l) / sum_l B_l(ybar_l) with ybar_l the
  peak of G_l (eq 2.20; no output grid);
* ``"centroid"``: the centre of area of B (eq 2.21, trapezoidal rule on the grid).

Only the singleton fuzzifier is offered.

For max (min) aggregation with an implication non-decreasing (non-increasing) in the
premise degree, the rules sharing a consequent are merged first (the max of their
degrees), which is exact and cuts the work by the number of rules per output term.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._threads import one_blas_thread
from .._validation import as_real_array, check_choice, check_int, check_real
from ..exceptions import InvalidParameterError, NumericalError, ShapeError
from ._linguistic import LinguisticVariable, Rule
from ._mamdani_fast import (
    batch_firing,
    firing_plan,
    max_set_plan,
    merged_degrees,
    merged_max_set,
    point_output_set,
    point_set_plan,
)
from ._mamdani_point import point_firing, point_plan
from ._mamdani_scalar import scalar_evaluate, scalar_plan
from ._operators import (
    Implication,
    TConorm,
    TNorm,
    default_aggregation,
    fuzzy_and,
    fuzzy_or,
    implication,
)
from ._plotting import plot_mamdani_firing, plot_mamdani_surface
from ._symbolic import and_symbolic, implication_symbolic, reduce_symbolic

__all__ = ["Aggregation", "Defuzzifier", "MamdaniSystem"]


class Defuzzifier(str, Enum):
    """Defuzzification methods of §2.3.4."""

    MAXIMUM = "maximum"
    CENTRE_AVERAGE = "centre_average"
    CENTROID = "centroid"


class Aggregation(str, Enum):
    """Names of the rule aggregations (eq 2.14): three t-conorms and three t-norms."""

    MAX = "max"
    ALGEBRAIC_SUM = "algebraic_sum"
    BOUNDED_SUM = "bounded_sum"
    MIN = "min"
    PRODUCT = "product"
    BOUNDED_PRODUCT = "bounded_product"


_CA = Defuzzifier.CENTRE_AVERAGE
_F64 = np.dtype(np.float64)
_NONDECREASING = {Implication.MINI, Implication.PRODUCT}
_NONINCREASING = {Implication.BOOLEAN, Implication.ARITHMETIC}
_PIN_ROWS = 64  # batches from this size run on one BLAS thread (see evaluate)
_CHUNK = 256  # rows evaluated at once on the general path (memory: rows x rules x grid)


class MamdaniSystem:
    """A multi-input, single-output Mamdani fuzzy system.

    Parameters
    ----------
    inputs : sequence of LinguisticVariable
    output : LinguisticVariable
    rules : sequence of Rule or str
        Strings are read with :meth:`Rule.parse`.
    implication : {"mini", "product", "max_min", "boolean", "arithmetic"}, default "mini"
    and_method : {"min", "product", "bounded"}, default "min"
        Premise combination (eq 2.9 / 2.10).
    aggregation : Aggregation name, TConorm or TNorm, optional
        Default: max for mini/product, min otherwise. Give ``"max"``,
        ``"algebraic_sum"``, ``"bounded_sum"`` (t-conorms) or ``"min"``, ``"product"``,
        ``"bounded_product"`` (t-norms), or a TConorm / TNorm member.
    defuzzifier : {"centroid", "centre_average", "maximum"}, default "centroid"
    resolution : int, default 201
        Points of the discretised output universe.
    default : float, optional
        Output where the aggregated set is empty (no rule fires); default: raise.
    name : str, optional
        The system's name (kept by the interchange formats; ``"mamdani"`` when written
        without one).

    Examples
    --------
    >>> e = LinguisticVariable.uniform("e", (-1, 1), 3)
    >>> u = LinguisticVariable.uniform("u", (-1, 1), 3)
    >>> fls = MamdaniSystem([e], u, ["IF e is N THEN u is P", "IF e is ZE THEN u is ZE",
    ...                              "IF e is P THEN u is N"], defuzzifier="centre_average")
    >>> float(fls.evaluate([[0.5]])[0])
    -0.5
    """

    def __init__(
        self,
        inputs: Sequence[LinguisticVariable],
        output: LinguisticVariable,
        rules: Sequence[Rule | str],
        *,
        implication: Implication | str = "mini",
        and_method: TNorm | str = "min",
        aggregation: str | TConorm | TNorm | None = None,
        defuzzifier: Defuzzifier | str = "centroid",
        resolution: int = 201,
        default: float | None = None,
        name: str | None = None,
    ) -> None:
        self.name = None if name is None else str(name)
        self.inputs = list(inputs)
        self.output = output
        if not self.inputs:
            raise InvalidParameterError("a fuzzy system needs at least one input variable")
        for i, v in enumerate([*self.inputs, output]):
            if not isinstance(v, LinguisticVariable):
                what = "output" if i == len(self.inputs) else f"inputs[{i}]"
                raise InvalidParameterError(
                    f"{what} must be a LinguisticVariable, got {type(v).__name__}"
                )
        names = [v.name for v in self.inputs]
        if len(set(names)) != len(names):
            raise InvalidParameterError(f"input variable names must be unique, got {names}")
        if isinstance(rules, str | Rule):
            rules = [rules]
        self.rules = [Rule.parse(r) if isinstance(r, str) else r for r in rules]
        for k, r in enumerate(self.rules):
            if not isinstance(r, Rule):
                raise InvalidParameterError(
                    f"rules[{k}] must be a Rule or a rule string, got {type(r).__name__}"
                )
        if not self.rules:
            raise InvalidParameterError("the rule base is empty: give at least one rule")
        self.implication = check_choice(Implication, implication, "implication")
        self.and_method = check_choice(TNorm, and_method, "and_method")
        self.aggregation = _aggregation(aggregation, self.implication)
        self.defuzzifier = check_choice(Defuzzifier, defuzzifier, "defuzzifier")
        self.resolution = check_int(resolution, "resolution", minimum=3)
        self.default = None if default is None else check_real(default, "default")
        self._compile()

    def _compile(self) -> None:
        var_index = {v.name: i for i, v in enumerate(self.inputs)}
        out_labels = self.output.labels
        n_in = len(self.inputs)
        L = len(self.rules)
        self._term_idx = np.full((L, n_in), -1, dtype=int)  # -1: input not in the premise
        self._cons = np.zeros(L, dtype=int)
        self._weights = np.array([r.weight for r in self.rules])
        for k, rule in enumerate(self.rules):
            for var, term in rule.premise.items():
                if var not in var_index:
                    raise InvalidParameterError(
                        f"rule {k} ({rule.text(self.output.name)!r}) names an unknown input "
                        f"{var!r}; inputs are {list(var_index)}"
                    )
                labels = self.inputs[var_index[var]].labels
                if term not in labels:
                    raise InvalidParameterError(
                        f"rule {k} ({rule.text(self.output.name)!r}): {var} has no term "
                        f"{term!r}; its terms are {labels}"
                    )
                self._term_idx[k, var_index[var]] = labels.index(term)
            if rule.consequent not in out_labels:
                raise InvalidParameterError(
                    f"rule {k} ({rule.text(self.output.name)!r}): output {self.output.name} "
                    f"has no term {rule.consequent!r}; its terms are {out_labels}"
                )
            self._cons[k] = out_labels.index(rule.consequent)
        lo, hi = self.output.universe
        self.grid = np.linspace(lo, hi, self.resolution)
        self._G = np.stack([mf(self.grid) for mf in self.output.terms.values()])  # (T, R)
        self._peaks = np.array([mf.peak for mf in self.output.terms.values()])
        # trapezoidal-rule weights on the uniform grid: centroid = B @ (w y) / B @ w
        w = np.full(self.resolution, self.grid[1] - self.grid[0])
        w[[0, -1]] *= 0.5
        self._trap, self._trap_y = w, w * self.grid
        # rules sorted by consequent, for merging rules that share one
        self._order = np.argsort(self._cons, kind="stable")
        self._used, self._starts = np.unique(self._cons[self._order], return_index=True)
        agg = self.aggregation
        self._merge = (agg is TConorm.MAX and self.implication in _NONDECREASING) or (
            agg is TNorm.MIN and self.implication in _NONINCREASING
        )
        self._G_used = self._G[self._used][None, :, :]
        # one point (a controller's sample): the premise in Python floats, same values
        self._point = point_plan(self.inputs, self._term_idx, self._weights, self.and_method)
        # many points: the same floats with fewer, smaller arrays (see _mamdani_fast)
        n_terms = [len(v.labels) for v in self.inputs]
        self._firing_plan = firing_plan(self._term_idx, n_terms, self._weights, self.and_method)
        self._max_set = self._point_set = self._scalar = None
        self._one_row = (1, n_in)
        if self._merge and agg is TConorm.MAX:  # mini or product implication
            G_used, product = self._G[self._used], self.implication is Implication.PRODUCT
            self._max_set = max_set_plan(self._order, self._starts, G_used, product)
            if self._point is not None:  # one point, one fused pass (a controller's sample)
                self._point_set = point_set_plan(
                    self._point, self._order, self._starts, G_used, product
                )
                if self.defuzzifier is not _CA:  # one point to the crisp output, fused
                    self._scalar = scalar_plan(
                        self._point,
                        self._point_set,
                        self.defuzzifier is Defuzzifier.CENTROID,
                        self._trap_y,
                        self._trap,
                        self.grid,
                    )

    # ------------------------------------------------------------------ inference
    def firing(self, X: ArrayLike) -> np.ndarray:
        """Premise degrees times rule weights.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)
            Input points (one point of shape (n_inputs,) is accepted); values outside a
            universe are clipped to it.

        Returns
        -------
        numpy.ndarray of shape (n_samples, n_rules)

        Raises
        ------
        ShapeError
            If ``X`` does not have one column per input.
        """
        X = self._check_X(X)
        n = X.shape[0]
        plan = getattr(self, "_point", None)
        if n == 1 and plan is not None:
            return np.asarray(point_firing(plan, X[0].tolist()), dtype=float)[None, :]
        fast = getattr(self, "_firing_plan", None)
        if fast is not None:
            return batch_firing(fast, [v.memberships for v in self.inputs], X)
        L, n_in = self._term_idx.shape
        deg = np.ones((n, L, n_in))
        for i, var in enumerate(self.inputs):
            m = var.memberships(X[:, i])  # (n, T_i)
            used = self._term_idx[:, i] >= 0
            deg[:, used, i] = m[:, self._term_idx[used, i]]
        # don't-care clauses are ones: neutral for every t-norm of eq 2.13
        return fuzzy_and(deg, 2, self.and_method) * self._weights

    def output_set(self, X: ArrayLike) -> np.ndarray:
        """The aggregated output fuzzy set B(y) on :attr:`grid`.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)
            Input points, as for :meth:`firing`.

        Returns
        -------
        numpy.ndarray of shape (n_samples, resolution)
        """
        a = self.firing(X)
        return self._aggregate(a)

    def _aggregate(self, a: np.ndarray) -> np.ndarray:
        n = a.shape[0]
        G = self._G
        if self._merge:
            fast = getattr(self, "_max_set", None)
            if fast is not None:
                merged = merged_degrees(a, fast.groups)
                return merged_max_set(merged, fast.G, fast.spans, fast.product)
            merged = np.maximum.reduceat(a[:, self._order], self._starts, axis=1)
            G_used = getattr(self, "_G_used", None)
            if G_used is None:  # a system pickled before the cache existed
                G_used = G[self._used][None, :, :]
            B = implication(merged[:, :, None], G_used, self.implication)
            return B.max(axis=1) if self.aggregation is TConorm.MAX else B.min(axis=1)
        out = np.empty((n, G.shape[1]))
        Gl = G[self._cons][None, :, :]  # (1, L, R)
        for s in range(0, n, _CHUNK):
            B = implication(a[s : s + _CHUNK, :, None], Gl, self.implication)
            out[s : s + _CHUNK] = _reduce(B, self.aggregation)
        return out

    def evaluate(self, X: ArrayLike) -> np.ndarray:
        """Crisp outputs for inputs ``X``.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)
            Values outside a universe are clipped to it.

        Returns
        -------
        numpy.ndarray of shape (n_samples,)

        Notes
        -----
        A batch of ``_PIN_ROWS`` points or more runs on one BLAS thread (the two
        matrix-vector products of the centroid: on the 2-core machine under load two
        threads took longer than the whole inference). One float row (a controller's
        sample) of triangles and trapezoids under the mini or product implication and
        max aggregation takes a fused one-point kernel
        (:mod:`~nimc_toolbox.fuzzy._mamdani_scalar`): the same floats, except the mini
        + centroid case, whose grid sums come from prepared per-subset sums
        (:mod:`~nimc_toolbox.fuzzy._clipped_sums`) and agree to round-off.
        """
        scalar = self.__dict__.get("_scalar")
        if (
            scalar is not None
            and type(X) is np.ndarray
            and X.dtype is _F64
            and X.shape == self._one_row
        ):  # a controller's sample: one float row, checked and evaluated in floats
            x = X.tolist()[0]
            total = sum(x)
            if total - total == 0.0:  # every value finite (else nan; an overflow: checked path)
                y = scalar_evaluate(scalar, x)
                if y is not None:  # else no rule fires: the general path raises or fills
                    return np.array([y])
        fused, point = getattr(self, "_point_set", None), getattr(self, "_point", None)
        if fused is not None and point is not None and self.defuzzifier is not _CA:
            X = self._check_X(X)
            if X.shape[0] == 1:
                B = point_output_set(point, fused, X[0].tolist())
                return self._defuzzify(B, X)
        X = self._check_X(X)
        if X.shape[0] >= _PIN_ROWS:
            with one_blas_thread():
                return self._evaluate(X)
        return self._evaluate(X)

    def _evaluate(self, X: np.ndarray) -> np.ndarray:
        """:meth:`evaluate` of checked points."""
        a = self.firing(X)
        if self.defuzzifier is Defuzzifier.CENTRE_AVERAGE:
            w = implication(a, 1.0, self.implication)  # B_l at its own peak, G_l(ybar_l) = 1
            num = w @ self._peaks[self._cons]
            den = w.sum(axis=1)
        else:
            return self._defuzzify(self._aggregate(a), X)
        ok = den > 0
        y = np.divide(num, den, out=np.zeros_like(num), where=ok)
        return self._fill(y, ok, X)

    def _defuzzify(self, B: np.ndarray, X: ArrayLike) -> np.ndarray:
        """Eq 2.19 or 2.21 of the aggregated sets ``B`` (n_samples, resolution)."""
        if self.defuzzifier is Defuzzifier.MAXIMUM:
            top = B.max(axis=1, keepdims=True)
            at_max = B >= top - 1e-12 * np.maximum(top, 1e-300)
            idx = self.resolution - 1 - np.argmax(at_max[:, ::-1], axis=1)  # largest of maxima
            y = self.grid[idx]
            return self._fill(y, top[:, 0] > 0, X)
        num = B @ self._trap_y  # eq 2.21 by the trapezoidal rule
        den = B @ self._trap
        if num.shape == (1,) and den[0] > 0:  # one point: the same division in floats
            return np.array([float(num[0]) / float(den[0])])
        ok = den > 0
        y = np.divide(num, den, out=np.zeros_like(num), where=ok)
        return self._fill(y, ok, X)

    __call__ = evaluate

    def casadi_function(self, name: str = "mamdani") -> ca.Function:
        """:meth:`evaluate` at one point as a CasADi function (compiled loop, C export).

        The same inference in the same order as :meth:`evaluate` (premise t-norm, rule
        weights, the merged-rule or the general aggregation, the defuzzifier on the
        same grid), as straight-line code: the two agree to round-off. Output-grid
        points where a conjunctive implication's consequent is zero contribute an
        exact zero and are left out of the expression.

        Parameters
        ----------
        name : str, default "mamdani"
            The function's name (the name of its C function in exported code).

        Returns
        -------
        casadi.Function
            ``name(x) -> (y, fault)``: x of shape (n_inputs,), the crisp output y, and
            fault 1 where no rule fires and there is no :attr:`default` (where
            :meth:`evaluate` raises :class:`~nimc_toolbox.exceptions.NumericalError`),
            else 0.

        Raises
        ------
        NotCompilableError
            If a term's membership function has no symbolic form.

        Notes
        -----
        Built once per system and name, then reused (a PID-FLC's tuner builds a loop
        per candidate around the same rule base: rebuilding the 7 x 7 table's
        expression took about 0.15 s a time).
        """
        cache = self.__dict__.setdefault("_casadi_functions", {})
        if name not in cache:
            cache[name] = self._build_casadi_function(name)
        return cache[name]

    def _build_casadi_function(self, name: str) -> ca.Function:
        """:meth:`casadi_function` built anew."""
        x = ca.SX.sym("x", len(self.inputs))
        mu = [var.memberships_symbolic(x[i]) for i, var in enumerate(self.inputs)]
        firing = []
        for k, terms in enumerate(self._term_idx):
            deg = [mu[i][t] if t >= 0 else 1.0 for i, t in enumerate(terms)]
            if self.and_method is not TNorm.BOUNDED:  # a don't-care 1 is neutral: drop it
                deg = [d for d, t in zip(deg, terms, strict=True) if t >= 0]
            a = and_symbolic(deg, self.and_method)
            firing.append(a * float(self._weights[k]) if self._weights[k] != 1.0 else a)
        if self.defuzzifier is Defuzzifier.CENTRE_AVERAGE:
            w = [implication_symbolic(a, 1.0, self.implication) for a in firing]
            peaks = self._peaks[self._cons]
            num, den = w[0] * float(peaks[0]), w[0]
            for wl, pl in zip(w[1:], peaks[1:], strict=True):
                num, den = num + wl * float(pl), den + wl
            ok = den > 0
            y = num / den
        else:
            B = self._aggregate_symbolic(firing)
            if self.defuzzifier is Defuzzifier.MAXIMUM:
                top = B[0]
                for b in B[1:]:
                    top = ca.fmax(top, b)
                threshold = top - 1e-12 * ca.fmax(top, 1e-300)
                y = float(self.grid[0])
                for b, g in zip(B, self.grid, strict=True):  # the largest of the maxima
                    y = ca.if_else(b >= threshold, float(g), y)
                ok = top > 0
            else:
                num = den = None
                for b, wy, w in zip(B, self._trap_y, self._trap, strict=True):
                    if isinstance(b, float) and b == 0.0:
                        continue  # adds an exact zero
                    num = b * float(wy) if num is None else num + b * float(wy)
                    den = b * float(w) if den is None else den + b * float(w)
                if num is None:
                    num, den = ca.SX(0.0), ca.SX(0.0)
                ok = den > 0
                y = num / den
        fallback = 0.0 if self.default is None else float(self.default)
        fault = 1.0 if self.default is None else 0.0
        return ca.Function(
            name,
            [x],
            [ca.if_else(ok, y, fallback), ca.if_else(ok, 0.0, fault)],
            ["x"],
            ["y", "fault"],
        )

    def _aggregate_symbolic(self, firing: list[Any]) -> list[Any]:
        """:meth:`_aggregate` for one point: the aggregated set on :attr:`grid`."""
        imp, agg = self.implication, self.aggregation
        drop_zeros = imp.conjunctive and isinstance(agg, TConorm)  # I(a, 0) = 0 is neutral
        if self._merge:
            degrees, cons = [], self._used
            for s, start in enumerate(self._starts):
                stop = self._starts[s + 1] if s + 1 < len(self._starts) else len(self._order)
                group = [firing[k] for k in self._order[start:stop]]
                degrees.append(reduce_symbolic(group, TConorm.MAX))
            reduce_with: TConorm | TNorm = TConorm.MAX if agg is TConorm.MAX else TNorm.MIN
        else:
            degrees, cons, reduce_with = firing, self._cons, agg
        out = []
        for r in range(self.resolution):
            parts = [
                implication_symbolic(a, self._G[c, r], imp)
                for a, c in zip(degrees, cons, strict=True)
            ]
            if drop_zeros:
                parts = [p for p in parts if not (isinstance(p, float) and p == 0.0)]
            out.append(reduce_symbolic(parts, reduce_with) if parts else 0.0)
        return out

    def _fill(self, y: np.ndarray, ok: np.ndarray, X: ArrayLike) -> np.ndarray:
        if ok.all():
            return y
        if self.default is None:
            bad = int(np.flatnonzero(~ok)[0])
            raise NumericalError(
                f"no rule fires at input {np.asarray(X, dtype=float)[bad].tolist()} "
                "(the output set is empty); add rules or set default="
            )
        return np.where(ok, y, float(self.default))

    def _check_X(self, X: ArrayLike) -> np.ndarray:
        n_in = len(self.inputs)
        if (
            type(X) is np.ndarray
            and X.dtype == np.float64
            and X.shape == (1, n_in)
            and all(map(math.isfinite, X[0].tolist()))
        ):  # one point, already a float array: the checks in Python floats
            return X
        X = as_real_array(X, "X")
        if X.ndim == 1 and X.shape[0] == len(self.inputs):
            X = X[None, :]
        if X.ndim != 2 or X.shape[1] != len(self.inputs):
            raise ShapeError(
                f"X must have shape (n_samples, {len(self.inputs)}) for inputs "
                f"{[v.name for v in self.inputs]}, got {X.shape}"
            )
        return X

    # ------------------------------------------------------------------ text and plots
    def rules_text(self) -> list[str]:
        """The rule base as sentences."""
        return [r.text(self.output.name) for r in self.rules]

    def __repr__(self) -> str:
        return (
            f"MamdaniSystem(inputs={[v.name for v in self.inputs]}, output={self.output.name!r}, "
            f"{len(self.rules)} rules, implication={self.implication.value!r}, "
            f"and={self.and_method.value!r}, aggregation={self.aggregation.value!r}, "
            f"defuzzifier={self.defuzzifier.value!r})"
        )

    def plot_firing(self, x: ArrayLike, **kwargs: Any) -> Any:
        """Membership functions with the fired levels for one input point.

        Parameters
        ----------
        x : array_like of shape (n_inputs,)
            The input point.
        **kwargs
            Passed on to :func:`~nimc_toolbox.fuzzy.plot_mamdani_firing`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        return plot_mamdani_firing(self, x, **kwargs)

    def plot_surface(self, **kwargs: Any) -> Any:
        """The control surface of a two-input system.

        Parameters
        ----------
        **kwargs
            ``n`` and ``ax`` of :func:`~nimc_toolbox.fuzzy.plot_mamdani_surface`.

        Returns
        -------
        mpl_toolkits.mplot3d.axes3d.Axes3D
        """
        return plot_mamdani_surface(self, **kwargs)


_AGGREGATIONS: dict[Aggregation, TConorm | TNorm] = {
    Aggregation.MAX: TConorm.MAX,
    Aggregation.ALGEBRAIC_SUM: TConorm.ALGEBRAIC_SUM,
    Aggregation.BOUNDED_SUM: TConorm.BOUNDED,
    Aggregation.MIN: TNorm.MIN,
    Aggregation.PRODUCT: TNorm.PRODUCT,
    Aggregation.BOUNDED_PRODUCT: TNorm.BOUNDED,
}


def _aggregation(value: Any, imp: Implication) -> TConorm | TNorm:
    if value is None:
        return default_aggregation(imp)
    if isinstance(value, TConorm | TNorm):  # a member (TConorm.BOUNDED is "bounded_sum")
        return value
    return _AGGREGATIONS[check_choice(Aggregation, value, "aggregation")]


def _reduce(B: np.ndarray, agg: TConorm | TNorm) -> np.ndarray:
    if isinstance(agg, TConorm):
        return fuzzy_or(B, 1, agg)
    return fuzzy_and(B, 1, agg)
