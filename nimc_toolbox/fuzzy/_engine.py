"""General fuzzy engines as fuzzylite and MATLAB define them: the systems interchange files hold.

:class:`FuzzyEngine` evaluates what a ``.fll`` or ``.fis`` file says, whatever the
file is: several inputs and outputs, several rule blocks, premises with ``and``,
``or``, parentheses and hedges, hedged consequents, rule weights, every membership
function (:class:`~nimc_toolbox.fuzzy.ShapeTerm`), every t-norm and s-norm of fuzzylite,
Mamdani outputs (``Centroid``, ``Bisector``, ``SmallestOfMaximum``, ``MeanOfMaximum``,
``LargestOfMaximum``), Takagi-Sugeno and Tsukamoto outputs (``WeightedAverage``,
``WeightedSum``), terms that leave gaps in the universe (where nothing fires the output
is the file's default, NaN when it has none) and chained rules that read an output.

Two semantics, one per format, chosen by the reader:

* ``"fuzzylite"`` (fuzzylite 8): integral defuzzifiers sample ``resolution`` midpoints
  ``lo + (i + 1/2)(hi - lo)/resolution``; where nothing fires the output is
  ``default`` (NaN when the file says ``nan``); weighted defuzzifiers first combine
  the activations of one term by the output's aggregation (fuzzylite >= 8).
* ``"matlab"`` (MATLAB's ``evalfis``): integral defuzzifiers sample
  ``linspace(lo, hi, resolution)`` (101 points); ``som`` / ``lom`` take the maximiser
  smallest / largest in magnitude, ``bisector`` the first sample where the cumulative
  area reaches half; where nothing fires the output is the middle of its range; a
  ``not`` on a consequent complements the output term.

This is the interchange model; the NIMC's own model is the FBF
(:class:`~nimc_toolbox.fuzzy.FBFRegressor`) and :class:`~nimc_toolbox.fuzzy.MamdaniSystem`
is the seed's Mamdani system (§2.3).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import InvalidParameterError, NonFiniteError, ShapeError
from ._expression import Clause, Connective, apply_hedges, evaluate_premise
from ._norms import SNORMS, TNORMS
from ._shapes import ShapeTerm

__all__ = [
    "INTEGRAL",
    "WEIGHTED",
    "EngineOutput",
    "EngineRule",
    "EngineVariable",
    "FuzzyEngine",
    "LinearTerm",
    "RuleBlock",
]

INTEGRAL = ("Centroid", "Bisector", "SmallestOfMaximum", "MeanOfMaximum", "LargestOfMaximum")
WEIGHTED = ("WeightedAverage", "WeightedSum")
_CHUNK = 512  # samples per pass of an integral defuzzifier (memory: chunk x resolution)


@dataclass(frozen=True)
class LinearTerm:
    """A first-order Sugeno consequent: a linear function of the inputs plus a constant.

    ``z = c_1 x_1 + ... + c_n x_n + c_0`` (all inputs, in order).

    Parameters
    ----------
    coefficients : sequence of float
        One per input, then the constant (MATLAB's ``'linear'``, fuzzylite's
        ``Linear``; fuzzylite allows leaving the constant out, which is zero).
    """

    coefficients: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "coefficients", tuple(float(c) for c in self.coefficients))

    def at(self, X: np.ndarray) -> np.ndarray:
        """The consequent at the input values.

        Parameters
        ----------
        X : numpy.ndarray of shape (n_samples, n_inputs)

        Returns
        -------
        numpy.ndarray of shape (n_samples,)
        """
        n = X.shape[1]
        c = np.asarray(self.coefficients[:n])
        const = self.coefficients[n] if len(self.coefficients) > n else 0.0
        return (X * c).sum(axis=1) + const


@dataclass(frozen=True)
class EngineVariable:
    """An input variable of an engine.

    Parameters
    ----------
    name : str
    universe : (float, float)
        The range (low <= high).
    terms : mapping of str to membership function
        Term name to a callable of the input (a :class:`ShapeTerm` or any
        :class:`~nimc_toolbox.fuzzy.MembershipFunction`).
    lock_range : bool, default False
        Clip the input to ``universe`` first (fuzzylite's ``lock-range``).
    """

    name: str
    universe: tuple[float, float]
    terms: Mapping[str, Any]
    lock_range: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "terms", dict(self.terms))


@dataclass(frozen=True)
class EngineOutput:
    """An output and how it is defuzzified.

    Attributes
    ----------
    name : str
    universe : (float, float)
    terms : mapping of str to ShapeTerm or LinearTerm
    defuzzifier : str
        One of :data:`INTEGRAL` or :data:`WEIGHTED` (fuzzylite's names).
    resolution : int
        Samples of an integral defuzzifier.
    aggregation : str or None
        fuzzylite s-norm name (``"Maximum"``, ``"UnboundedSum"``, ...).
    default : float
        Output where nothing fires (NaN: no value).
    lock_range : bool
        Clip the output to its range.
    lock_previous : bool
        Where nothing fires, repeat the previous sample's output.
    weighting : str
        ``"Automatic"``, ``"TakagiSugeno"`` or ``"Tsukamoto"`` (weighted defuzzifiers).
    """

    name: str
    universe: tuple[float, float]
    terms: Mapping[str, Any]
    defuzzifier: str
    resolution: int = 1000
    aggregation: str | None = None
    default: float = math.nan
    lock_range: bool = False
    lock_previous: bool = False
    weighting: str = "Automatic"

    def __post_init__(self) -> None:
        object.__setattr__(self, "terms", dict(self.terms))
        if self.defuzzifier not in INTEGRAL + WEIGHTED:
            raise InvalidParameterError(
                f"output {self.name!r}: defuzzifier {self.defuzzifier!r} is not one of "
                f"{list(INTEGRAL + WEIGHTED)}"
            )
        if self.aggregation is not None and self.aggregation not in SNORMS:
            raise InvalidParameterError(
                f"output {self.name!r}: aggregation {self.aggregation!r} is not an s-norm of "
                f"{sorted(SNORMS)}"
            )
        if self.weighting not in ("Automatic", "TakagiSugeno", "Tsukamoto"):
            raise InvalidParameterError(
                f"output {self.name!r}: weighting {self.weighting!r} is not Automatic, "
                "TakagiSugeno or Tsukamoto"
            )

    @property
    def integral(self) -> bool:
        """Whether the defuzzifier integrates over the universe (Mamdani)."""
        return self.defuzzifier in INTEGRAL


@dataclass(frozen=True)
class EngineRule:
    """``if premise then conclusions [with weight]``.

    Parameters
    ----------
    premise : Clause or Connective
        The premise tree (``and``, ``or``, hedged clauses).
    conclusions : tuple of Clause
        One (hedged) clause per output the rule sets.
    weight : float, default 1.0
        Multiplies the premise degree.
    text : str, default ""
        The rule as the file wrote it (for messages).
    """

    premise: Clause | Connective
    conclusions: tuple[Clause, ...]
    weight: float = 1.0
    text: str = ""


@dataclass(frozen=True)
class RuleBlock:
    """Rules and the operators they share.

    Parameters
    ----------
    rules : tuple of EngineRule
    conjunction, disjunction : str or None
        fuzzylite t-norm / s-norm names for ``and`` / ``or`` (None: not given).
    implication : str or None
        fuzzylite t-norm name of the implication (None: Sugeno rules).
    name : str, default ""
    """

    rules: tuple[EngineRule, ...]
    conjunction: str | None = None
    disjunction: str | None = None
    implication: str | None = None
    name: str = ""

    def __post_init__(self) -> None:
        for what, table in (("conjunction", TNORMS), ("disjunction", SNORMS)):
            value = getattr(self, what)
            if value is not None and value not in table:
                raise InvalidParameterError(
                    f"rule block {self.name!r}: {what} {value!r} is not one of {sorted(table)}"
                )
        if self.implication is not None and self.implication not in TNORMS:
            raise InvalidParameterError(
                f"rule block {self.name!r}: implication {self.implication!r} is not a t-norm of "
                f"{sorted(TNORMS)}"
            )


@dataclass
class _Activation:
    term: str
    degree: np.ndarray
    implication: str | None
    negated: bool = False


@dataclass
class _State:
    X: np.ndarray
    memberships: dict[tuple[str, str], np.ndarray] = field(default_factory=dict)
    fired: dict[str, list[_Activation]] = field(default_factory=dict)


class FuzzyEngine:
    """A fuzzy engine of fuzzylite / MATLAB: what :func:`~nimc_toolbox.fuzzy.io.from_fll` reads.

    Parameters
    ----------
    inputs : sequence of EngineVariable
    outputs : sequence of EngineOutput
    blocks : sequence of RuleBlock
    name : str, default "engine"
        The system's name (kept from the file).
    semantics : {"fuzzylite", "matlab"}, default "fuzzylite"
        How integral defuzzifiers sample and what an output is where nothing fires
        (see the module notes).

    Raises
    ------
    InvalidParameterError
        For duplicate names, a rule naming an unknown variable or term, an output whose
        terms do not fit its defuzzifier, or a missing operator.
    """

    def __init__(
        self,
        inputs: Sequence[EngineVariable],
        outputs: Sequence[EngineOutput],
        blocks: Sequence[RuleBlock],
        *,
        name: str = "engine",
        semantics: str = "fuzzylite",
    ) -> None:
        self.inputs = list(inputs)
        self.outputs = list(outputs)
        self.blocks = list(blocks)
        self.name = str(name)
        if semantics not in ("fuzzylite", "matlab"):
            raise InvalidParameterError(
                f"semantics must be 'fuzzylite' or 'matlab', got {semantics!r}"
            )
        self.semantics = semantics
        if not self.inputs or not self.outputs:
            raise InvalidParameterError("an engine needs at least one input and one output")
        for what, items, kind in (
            ("inputs", self.inputs, EngineVariable),
            ("outputs", self.outputs, EngineOutput),
            ("blocks", self.blocks, RuleBlock),
        ):
            for k, item in enumerate(items):
                if not isinstance(item, kind):
                    raise InvalidParameterError(
                        f"{what}[{k}] must be an {kind.__name__}, got {type(item).__name__}"
                    )
        names = [v.name for v in self.inputs + self.outputs]
        if len(set(names)) != len(names):
            raise InvalidParameterError(f"variable names must be unique, got {names}")
        self._input_index = {v.name: i for i, v in enumerate(self.inputs)}
        self._outputs = {v.name: v for v in self.outputs}
        self._check()

    def _check(self) -> None:
        for out in self.outputs:
            kinds = {type(t) for t in out.terms.values()}
            if out.integral and LinearTerm in kinds:
                raise InvalidParameterError(
                    f"output {out.name!r}: a Linear term needs a weighted defuzzifier "
                    f"(WeightedAverage or WeightedSum), not {out.defuzzifier}"
                )
            if out.integral and any(
                b.implication is None for b in self.blocks if self._feeds(b, out)
            ):
                raise InvalidParameterError(
                    f"output {out.name!r} is integrated ({out.defuzzifier}), so its rule "
                    "blocks need an implication"
                )
            if out.integral and out.aggregation is None:
                raise InvalidParameterError(
                    f"output {out.name!r} is integrated ({out.defuzzifier}) and needs an "
                    "aggregation"
                )
        for block in self.blocks:
            for rule in block.rules:
                for c in rule.conclusions:
                    if c.variable not in self._outputs:
                        raise InvalidParameterError(
                            f"rule {rule.text!r}: {c.variable!r} is no output"
                        )

    @staticmethod
    def _feeds(block: RuleBlock, out: EngineOutput) -> bool:
        return any(c.variable == out.name for r in block.rules for c in r.conclusions)

    @property
    def rules(self) -> list[EngineRule]:
        """Every rule of every block, in order."""
        return [r for b in self.blocks for r in b.rules]

    def _check_X(self, X: ArrayLike) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if X.ndim == 1 and X.shape[0] == len(self.inputs):
            X = X[None, :]
        if X.ndim != 2 or X.shape[1] != len(self.inputs):
            raise ShapeError(
                f"X must have shape (n_samples, {len(self.inputs)}) (one column per input "
                f"{[v.name for v in self.inputs]}), got {X.shape}"
            )
        if not np.isfinite(X).all():
            raise NonFiniteError(
                f"X must be finite; got {int((~np.isfinite(X)).sum())} NaN or infinite values"
            )
        X = X.copy()
        for i, v in enumerate(self.inputs):
            if v.lock_range:
                X[:, i] = np.clip(X[:, i], *v.universe)
        return X

    def _membership(self, state: _State, clause: Clause) -> np.ndarray:
        n = state.X.shape[0]
        if clause.term is None:
            return np.zeros(n)
        if clause.variable in self._outputs:  # chained: the output's activation so far
            out = self._outputs[clause.variable]
            agg = SNORMS[out.aggregation or "UnboundedSum"]
            acts = [a.degree for a in state.fired.get(out.name, []) if a.term == clause.term]
            deg = np.zeros(n)
            if acts:
                deg = acts[0]
                for d in acts[1:]:
                    deg = agg(deg, d)
            return deg
        key = (clause.variable, clause.term)
        if key not in state.memberships:
            i = self._input_index[clause.variable]
            term = self.inputs[i].terms[clause.term]
            state.memberships[key] = np.asarray(term(state.X[:, i]), dtype=float)
        return state.memberships[key]

    def _fire(self, X: np.ndarray) -> _State:
        state = _State(X)
        for block in self.blocks:
            conj = TNORMS.get(block.conjunction or "")
            disj = SNORMS.get(block.disjunction or "")
            for rule in block.rules:
                deg = rule.weight * evaluate_premise(
                    rule.premise, lambda c: self._membership(state, c), conj, disj
                )
                for c in rule.conclusions:
                    negated = False
                    hedges = c.hedges
                    if self.semantics == "matlab" and hedges == ("not",):
                        negated, hedges = True, ()
                    # fuzzylite (C++ and Python) carries a consequent's hedges over to
                    # the conclusions after it in the same rule: do the same
                    deg = apply_hedges(hedges, deg)
                    act = _Activation(c.term or "", deg, block.implication, negated)
                    state.fired.setdefault(c.variable, []).append(act)
        return state

    def firing(self, X: ArrayLike) -> np.ndarray:
        """Activation degree (weight times premise degree) of every rule.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)

        Returns
        -------
        numpy.ndarray of shape (n_samples, n_rules)
        """
        X = self._check_X(X)
        state = _State(X)
        cols = []
        for block in self.blocks:
            conj = TNORMS.get(block.conjunction or "")
            disj = SNORMS.get(block.disjunction or "")
            for rule in block.rules:
                cols.append(
                    rule.weight
                    * evaluate_premise(
                        rule.premise, lambda c: self._membership(state, c), conj, disj
                    )
                )
        return np.stack(cols, axis=1)

    def evaluate(self, X: ArrayLike) -> np.ndarray:
        """Crisp outputs for inputs ``X``.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)
            One point of shape (n_inputs,) is accepted.

        Returns
        -------
        numpy.ndarray of shape (n_samples, n_outputs)
            NaN where nothing fires and the output has no default (fuzzylite's
            ``default: nan``), as the engines return it.

        Raises
        ------
        ShapeError
            If ``X`` does not have one column per input.
        NonFiniteError
            If ``X`` holds NaN or infinite values.
        """
        X = self._check_X(X)
        state = self._fire(X)
        cols = []
        for out in self.outputs:
            acts = state.fired.get(out.name, [])
            if out.integral:
                y = self._integral(out, acts, X.shape[0])
            else:
                y = self._weighted(out, acts, X)
            cols.append(self._finish(out, y))
        return np.stack(cols, axis=1)

    __call__ = evaluate

    # ------------------------------------------------------------ defuzzification
    def grid(self, out: EngineOutput) -> np.ndarray:
        """The samples of an integral defuzzifier (see the module notes).

        Parameters
        ----------
        out : EngineOutput

        Returns
        -------
        numpy.ndarray of shape (resolution,)
        """
        lo, hi = out.universe
        if self.semantics == "matlab":
            return np.linspace(lo, hi, out.resolution)
        return lo + (np.arange(out.resolution) + 0.5) * ((hi - lo) / out.resolution)

    def output_set(self, X: ArrayLike, output: int | str = 0) -> np.ndarray:
        """The aggregated fuzzy set of an integrated output on :meth:`grid`.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_inputs)
        output : int or str, default 0
            The output, by position or name.

        Returns
        -------
        numpy.ndarray of shape (n_samples, resolution)
        """
        out = self.outputs[output] if isinstance(output, int) else self._outputs[output]
        state = self._fire(self._check_X(X))
        return self._aggregate(out, state.fired.get(out.name, []), self.grid(out))

    def _aggregate(self, out: EngineOutput, acts: list[_Activation], x: np.ndarray) -> np.ndarray:
        n = acts[0].degree.shape[0] if acts else 0
        agg = SNORMS[out.aggregation or "Maximum"]
        y = np.zeros((n, x.size))
        shapes = {t: np.asarray(term(x), dtype=float) for t, term in out.terms.items()}
        for a in acts:
            mu = shapes[a.term]
            if a.negated:
                mu = 1.0 - mu
            y = agg(y, TNORMS[a.implication or "Minimum"](a.degree[:, None], mu[None, :]))
        return y

    def _integral(self, out: EngineOutput, acts: list[_Activation], n: int) -> np.ndarray:
        x = self.grid(out)
        res = np.full(n, np.nan)
        if not acts:
            return res
        for s in range(0, n, _CHUNK):
            chunk = [
                _Activation(a.term, a.degree[s : s + _CHUNK], a.implication, a.negated)
                for a in acts
            ]
            res[s : s + _CHUNK] = _defuzzify(
                out.defuzzifier, x, self._aggregate(out, chunk, x), self.semantics
            )
        return res

    def _weighted(self, out: EngineOutput, acts: list[_Activation], X: np.ndarray) -> np.ndarray:
        n = X.shape[0]
        if not acts:
            return np.full(n, np.nan)
        agg = SNORMS[out.aggregation or "UnboundedSum"]
        groups: dict[str, np.ndarray] = {}
        if self.semantics == "matlab":  # evalfis weighs every rule on its own
            pairs = [(a.term, a.degree) for a in acts]
        else:
            for a in acts:
                groups[a.term] = a.degree if a.term not in groups else agg(groups[a.term], a.degree)
            pairs = list(groups.items())
        tsukamoto = out.weighting == "Tsukamoto" or (
            out.weighting == "Automatic"
            and all(
                isinstance(out.terms[t], ShapeTerm) and out.terms[t].monotonic for t, _ in pairs
            )
        )
        num = np.zeros(n)
        den = np.zeros(n)
        for t, w in pairs:
            term = out.terms[t]
            if isinstance(term, LinearTerm):
                z = term.at(X)
            elif tsukamoto:
                z = term.tsukamoto(w)
            else:
                z = np.asarray(term(w), dtype=float)
            num = num + w * z
            den = den + w
        with np.errstate(divide="ignore", invalid="ignore"):
            y = num / den
            if out.defuzzifier == "WeightedSum":
                y = y * den if self.semantics == "fuzzylite" else np.where(den > 0, num, np.nan)
        return y

    def _finish(self, out: EngineOutput, y: np.ndarray) -> np.ndarray:
        y = np.array(y, dtype=float)
        if out.lock_previous:
            prev = math.nan
            for k in range(y.size):
                if np.isnan(y[k]):
                    y[k] = prev
                else:
                    prev = y[k]
        if self.semantics == "matlab":
            y = np.where(np.isnan(y), 0.5 * (out.universe[0] + out.universe[1]), y)
        elif not math.isnan(out.default):
            y = np.where(np.isnan(y), out.default, y)
        if out.lock_range:
            y = np.clip(y, *out.universe)
        return y


def _defuzzify(kind: str, x: np.ndarray, y: np.ndarray, semantics: str) -> np.ndarray:
    """An integral defuzzifier of the sets ``y`` (n, R) sampled at ``x`` (R,)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        if kind == "Centroid":
            return (x * y).sum(axis=1) / y.sum(axis=1)
        if kind == "Bisector":
            area = np.nancumsum(y, axis=1)
            total = area[:, -1:]
            if semantics == "matlab":
                idx = np.argmax(area >= total / 2.0, axis=1)
                return np.where(total[:, 0] > 0, x[idx], np.nan)
            dev = np.abs(area / total - 0.5)
            at = dev == np.nanmin(dev, axis=1, keepdims=True)
            return _nan_reduce(np.nanmean, np.where(at, x, np.nan))
        top = y.max(axis=1, keepdims=True)
        at = (y > 0) & (y == top)
        picked = np.where(at, x, np.nan)
        if kind == "MeanOfMaximum":
            return _nan_reduce(np.nanmean, picked)
        if semantics == "matlab":  # evalfis: the maximiser smallest / largest in magnitude
            mag = np.where(at, np.abs(x), np.nan)
            pick = np.nanargmin if kind == "SmallestOfMaximum" else np.nanargmax
            any_ = at.any(axis=1)
            idx = pick(np.where(any_[:, None], mag, 0.0), axis=1)
            return np.where(any_, x[idx], np.nan)
        return _nan_reduce(np.nanmin if kind == "SmallestOfMaximum" else np.nanmax, picked)


def _nan_reduce(fn: Any, a: np.ndarray) -> np.ndarray:
    out = np.full(a.shape[0], np.nan)
    ok = ~np.all(np.isnan(a), axis=1)
    if ok.any():
        out[ok] = fn(a[ok], axis=1)
    return out
