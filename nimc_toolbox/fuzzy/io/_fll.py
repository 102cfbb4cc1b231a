"""Fuzzy systems in the FuzzyLite Language (``.fll``) of fuzzylite 6/7.

:func:`to_fll` writes a :class:`~nimc_toolbox.fuzzy.MamdaniSystem` as a Mamdani engine
and a fitted :class:`~nimc_toolbox.fuzzy.FBFRegressor` as a zero-order Takagi-Sugeno
engine; :func:`from_fll` reads either back. Numbers are written with ``repr`` (the
shortest text that reads back as the same double, at most 17 significant digits), so
``from_fll(to_fll(obj))`` evaluates like ``obj``: bit for bit for a Mamdani system,
except that a Gaussian's width, stored as ``sd = sigma / sqrt(2)``, may come back one
ulp away (when no double ``sd`` has ``sd * sqrt(2) == sigma``; the writer looks for one).

Names follow fuzzylite's ``FllImporter``/``FllExporter``:

* ``Triangular(a, b, c)``: ``Triangle a b c``; ``Trapezoidal(a, b, c, d)``:
  ``Trapezoid a b c d``; ``Gaussian(c, sigma)``: ``Gaussian c sd``;
  ``GeneralizedBell(a, b, c)``: ``Bell c a b`` (centre, width, slope);
  ``Sigmoid(a, c)``: ``Sigmoid c a`` (inflection, slope).
* ``and_method`` min, product, bounded: ``conjunction: Minimum``, ``AlgebraicProduct``,
  ``BoundedDifference``; ``implication`` mini, product: ``implication: Minimum``,
  ``AlgebraicProduct``; ``aggregation`` max, algebraic_sum, bounded_sum:
  ``aggregation: Maximum``, ``AlgebraicSum``, ``BoundedSum``.
* ``defuzzifier`` centroid, maximum: ``Centroid <resolution>``,
  ``LargestOfMaximum <resolution>``; ``default`` None: ``default: nan``.
* Rule weight ``w``: ``rule: if ... then ... with w``; a don't-care input is left out
  of the rule; input clipping: ``lock-range: true`` on every input.

Reading (``from_fll(text, system=...)``): ``"toolbox"`` gives a :class:`MamdaniSystem` or
an FBF and refuses what they cannot hold (hedges, ``or``, parentheses, several outputs or
rule blocks, other terms, norms and defuzzifiers, heights other than 1, gaps in the
universe, ``lock-previous``); ``"engine"`` gives a :class:`~nimc_toolbox.fuzzy.FuzzyEngine`
(a :class:`~nimc_toolbox.fuzzy.SugenoSystem` for Takagi-Sugeno files) for any standard
file, evaluated as fuzzylite 8 does (measured: 71 of fuzzylite's 73 example ``.fll``
files agree with pyfuzzylite 8.0.6 to 1e-6; the other two hold ``Function`` terms,
fuzzylite's formula scripting); ``"auto"`` (the default) the first where it fits, else
the second. Refused in every mode: ``Function`` terms, rule activations other than
``General``, disabled variables. Writing refuses, never approximates, the implications
max-min (eq 2.6), Boolean (2.7) and arithmetic (2.8), aggregation by a t-norm and
centre-average defuzzification of a Mamdani system (fuzzylite's ``WeightedAverage``
needs constant or monotonic terms); names are fuzzylite identifiers (letters and digits
of any script, ``_``).

Where fuzzylite computes differently (the file is the same, the numbers are not):

* ``Centroid N`` / ``LargestOfMaximum N``: fuzzylite samples N *midpoints*
  ``lo + (i + 1/2) (hi - lo) / N``; :class:`MamdaniSystem` samples ``np.linspace(lo,
  hi, N)`` and integrates by the trapezoidal rule, so the two differ by the
  discretisation error (up to 1.3e-3 for MATLAB's ``mam21`` example, N = 200 on a
  [-5, 5] output).
* An input with ``lock-range: false`` is read as is, but :class:`MamdaniSystem`
  clips every input to its universe; outside it the two differ.
* fuzzylite compares at the vertices of triangles and trapezoids with a tolerance
  of 1e-6.

An FBF is written in physical units: input ``i``'s Gaussians have centres
``(c - offset_i) / scale_i`` and widths ``sigma / scale_i`` (from ``z = x scale +
offset``), one ``Constant`` output term per rule (``theta_``), product conjunction
and ``WeightedAverage TakagiSugeno``, ``lock-range: false``. The normalised domain is
not stored: the model read back uses the default domain (-6, 6) with the width
rescaled, the same function (bit for bit for models fitted on the default domain, to
rounding, about 1e-15 relative, on others).
Outside the input range both extrapolate alike, except that where every Gaussian
of an input underflows (about 21 widths beyond the outermost centre) the FBF moves
the weight to the nearest term while fuzzylite divides 0 by 0 and returns
``default`` (nan).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..._limits import LIMITS, over_limit, read_text_file
from ...exceptions import InvalidParameterError
from .._engine import FuzzyEngine
from .._fbf import FBFRegressor
from .._linguistic import LinguisticVariable, Rule
from .._mamdani import Defuzzifier, MamdaniSystem
from .._membership import Gaussian, GeneralizedBell, Sigmoid, Trapezoidal, Triangular
from .._operators import Implication, TConorm, TNorm
from ._fll_engine import engine_from_fll, engine_to_fll
from ._interchange import (
    SQRT2,
    GridInput,
    GridRule,
    check_mamdani_exportable,
    check_name,
    fbf_from_grid,
    fbf_to_grid,
    format_number,
    line_error,
    read_system,
    sd_of_sigma,
    write_text_atomic,
)

__all__ = ["from_fll", "read_fll", "to_fll", "write_fll"]

_HEDGES = frozenset("not any very somewhat seldom extremely".split())

_TNORMS = dict(Minimum=TNorm.MIN, AlgebraicProduct=TNorm.PRODUCT, BoundedDifference=TNorm.BOUNDED)
_SNORMS = dict(Maximum=TConorm.MAX, AlgebraicSum=TConorm.ALGEBRAIC_SUM, BoundedSum=TConorm.BOUNDED)
_IMPLICATIONS = {"Minimum": Implication.MINI, "AlgebraicProduct": Implication.PRODUCT}
_DEFUZZIFIERS = {"Centroid": Defuzzifier.CENTROID, "LargestOfMaximum": Defuzzifier.MAXIMUM}
_N_PARAMS = {"Triangle": 3, "Trapezoid": 4, "Gaussian": 2, "Bell": 3, "Sigmoid": 2, "Constant": 1}


# ---------------------------------------------------------------- writing
def _term(mf: Any) -> str:
    """``Class p1 p2 ...`` of a membership function, in fuzzylite's parameter order."""
    if isinstance(mf, Triangular):
        kind, values = "Triangle", [mf.a, mf.b, mf.c]
    elif isinstance(mf, Trapezoidal):
        kind, values = "Trapezoid", [mf.a, mf.b, mf.c, mf.d]
    elif isinstance(mf, Gaussian):
        kind, values = "Gaussian", [mf.c, sd_of_sigma(mf.sigma)]
    elif isinstance(mf, GeneralizedBell):
        kind, values = "Bell", [mf.c, mf.a, mf.b]
    elif isinstance(mf, Sigmoid):
        kind, values = "Sigmoid", [mf.c, mf.a]
    else:
        raise InvalidParameterError(
            f"membership function {type(mf).__name__} has no fuzzylite term"
        )
    return " ".join([kind, *map(format_number, values)])


def _variable(kind: str, name: str, universe: tuple[float, float], lock: bool) -> list[str]:
    return [
        f"{kind}: {check_name(name, 'variable name')}",
        "  enabled: true",
        f"  range: {format_number(universe[0])} {format_number(universe[1])}",
        f"  lock-range: {'true' if lock else 'false'}",
    ]


def _output_head(aggregation: str, defuzzifier: str, default: float | None) -> list[str]:
    return [
        f"  aggregation: {aggregation}",
        f"  defuzzifier: {defuzzifier}",
        f"  default: {'nan' if default is None else format_number(default)}",
        "  lock-previous: false",
    ]


def _rule_block(name: str, conjunction: str, implication: str) -> list[str]:
    return [
        f"RuleBlock: {name}",
        "  enabled: true",
        f"  conjunction: {conjunction}",
        "  disjunction: none",
        f"  implication: {implication}",
        "  activation: General",
    ]


def _key(table: dict[str, Any], value: Any) -> str:
    return next(k for k, v in table.items() if v is value)


def _mamdani_fll(system: MamdaniSystem, name: str) -> list[str]:
    check_mamdani_exportable(system, "fuzzylite")
    lines = [f"Engine: {name}"]
    out = system.output
    for var in [*system.inputs, out]:
        kind = "OutputVariable" if var is out else "InputVariable"
        lines += _variable(kind, var.name, var.universe, var is not out)
        if var is out:
            default = None if system.default is None else float(system.default)
            if default is not None and not math.isfinite(default):
                raise InvalidParameterError(f"default {default!r} must be finite or None")
            defuzz = f"{_key(_DEFUZZIFIERS, system.defuzzifier)} {system.resolution}"
            lines += _output_head(_key(_SNORMS, system.aggregation), defuzz, default)
        lines += [f"  term: {check_name(t, 'term name')} {_term(f)}" for t, f in var.terms.items()]
    lines += _rule_block(
        "mamdani", _key(_TNORMS, system.and_method), _key(_IMPLICATIONS, system.implication)
    )
    for rule in system.rules:
        body = " and ".join(f"{v} is {t}" for v, t in _ordered_premise(system, rule))
        tail = f" with {format_number(rule.weight)}" if rule.weight != 1.0 else ""
        lines.append(f"  rule: if {body} then {out.name} is {rule.consequent}{tail}")
    return lines


def _ordered_premise(system: MamdaniSystem, rule: Rule) -> list[tuple[str, str]]:
    return [(v.name, rule.premise[v.name]) for v in system.inputs if v.name in rule.premise]


def _fbf_fll(model: FBFRegressor, name: str) -> list[str]:
    inputs, theta, target = fbf_to_grid(model)
    lines = [f"Engine: {name}"]
    for var in inputs:
        lines += _variable("InputVariable", var.name, var.universe, False)
        lines += [
            f"  term: {t} Gaussian {format_number(c)} {format_number(sd)}" for t, c, sd in var.terms
        ]
    lo, hi = float(theta.min()), float(theta.max())
    lines += _variable("OutputVariable", target, (lo, hi) if lo < hi else (lo - 1, hi + 1), False)
    lines += _output_head("none", "WeightedAverage TakagiSugeno", None)
    lines += [f"  term: r{j} Constant {format_number(v)}" for j, v in enumerate(theta)]
    lines += _rule_block("fbf", "AlgebraicProduct", "none")
    labels = [[t[0] for t in var.terms] for var in inputs]
    for j in range(theta.size):
        idx = np.unravel_index(j, tuple(len(lab) for lab in labels))
        body = " and ".join(
            f"{v.name} is {lab[k]}" for v, lab, k in zip(inputs, labels, idx, strict=True)
        )
        lines.append(f"  rule: if {body} then {target} is r{j}")
    return lines


def to_fll(obj: MamdaniSystem | FBFRegressor | FuzzyEngine, *, name: str | None = None) -> str:
    """The FuzzyLite Language text of a Mamdani system or a fitted FBF.

    Parameters
    ----------
    obj : MamdaniSystem, FuzzyEngine or FBFRegressor
        A fitted FBF becomes a zero-order Takagi-Sugeno engine with ``n_mf ** n_inputs``
        rules (see the module notes); a :class:`~nimc_toolbox.fuzzy.FuzzyEngine` (or
        :class:`~nimc_toolbox.fuzzy.SugenoSystem`) is written as it is.
    name : str, optional
        Engine name; default ``"mamdani"`` or ``"fbf"``.

    Returns
    -------
    str
        The ``.fll`` text, ending with a newline.

    Raises
    ------
    InvalidParameterError
        For a feature fuzzylite cannot express (the message names it).
    """
    if isinstance(obj, FuzzyEngine):
        return engine_to_fll(obj, name)
    if isinstance(obj, MamdaniSystem):
        text_name = name or obj.name or "mamdani"
        lines = _mamdani_fll(obj, check_name(text_name, "engine name", identifier=False))
    elif isinstance(obj, FBFRegressor):
        lines = _fbf_fll(obj, check_name(name or "fbf", "engine name"))
    else:
        raise InvalidParameterError(
            "to_fll expects a MamdaniSystem, a FuzzyEngine or a fitted FBFRegressor, got "
            f"{type(obj).__name__}"
        )
    return "\n".join(lines) + "\n"


def write_fll(
    obj: MamdaniSystem | FBFRegressor, path: str | os.PathLike[str], *, overwrite: bool = False
) -> Path:
    """Write :func:`to_fll` of ``obj`` to ``path`` atomically (temporary file, then rename).

    Parameters
    ----------
    obj : MamdaniSystem or FBFRegressor
    path : str or path-like
    overwrite : bool, default False
        Replace an existing file; otherwise an existing ``path`` raises.

    Returns
    -------
    pathlib.Path
    """
    return write_text_atomic(to_fll(obj), path, overwrite)


# ---------------------------------------------------------------- reading
@dataclass
class _Block:
    kind: str
    name: str
    line: int
    keys: dict[str, tuple[str, int]] = field(default_factory=dict)
    terms: list[tuple[str, int]] = field(default_factory=list)
    rules: list[tuple[str, int]] = field(default_factory=list)

    def get(self, key: str, default: str) -> tuple[str, int]:
        """(value, line) of ``key``, or (default, line of the block header)."""
        return self.keys.get(key, (default, self.line))


_VAR_KEYS = "description enabled range lock-range"
_BLOCK_KEYS = {
    "InputVariable": set(_VAR_KEYS.split()),
    "OutputVariable": set(f"{_VAR_KEYS} aggregation accumulation defuzzifier default".split())
    | {"lock-previous", "lock-valid"},
    "RuleBlock": set("description enabled conjunction disjunction implication activation".split()),
}


def _blocks(text: str) -> tuple[list[_Block], _Block, _Block]:
    """The input blocks, the output block and the rule block of an FLL text."""
    blocks: list[_Block] = []
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        key, colon, value = (s.strip() for s in line.partition(":"))
        cur = blocks[-1] if blocks else None
        if not colon:
            raise line_error(n, f"expected 'key: value', got {line!r}")
        if key in _BLOCK_KEYS:
            if len(blocks) > LIMITS.inputs + 1:
                raise line_error(
                    n, over_limit("the engine", "blocks beyond", len(blocks), "inputs")
                )
            blocks.append(_Block(key, value, n))
        elif cur is None:
            if key not in ("Engine", "description"):
                raise line_error(
                    n, f"{key!r} outside an InputVariable, OutputVariable or RuleBlock"
                )
        elif key == "term" and cur.kind != "RuleBlock":
            if len(cur.terms) >= LIMITS.terms:
                raise line_error(
                    n, over_limit(repr(cur.name), "terms beyond", len(cur.terms), "terms")
                )
            cur.terms.append((value, n))
        elif key == "rule" and cur.kind == "RuleBlock":
            if len(cur.rules) >= LIMITS.rules:
                raise line_error(
                    n, over_limit("the rule block", "rules beyond", len(cur.rules), "rules")
                )
            cur.rules.append((value, n))
        elif key not in _BLOCK_KEYS[cur.kind]:
            raise line_error(n, f"key {key!r} is not valid in a {cur.kind}")
        elif key in cur.keys:
            raise line_error(n, f"{key!r} given twice in {cur.kind} {cur.name!r}")
        else:
            cur.keys[key] = (value, n)
    found = {k: [b for b in blocks if b.kind == k] for k in _BLOCK_KEYS}
    for kind, bs in found.items():
        if not bs:
            raise line_error(len(text.splitlines()), f"missing section: the file has no {kind}")
        if kind != "InputVariable" and len(bs) > 1:
            raise line_error(bs[1].line, f"a second {kind}: only one output and one rule block")
    return found["InputVariable"], found["OutputVariable"][0], found["RuleBlock"][0]


def _flag(block: _Block, key: str, default: bool) -> bool:
    value, n = block.get(key, "true" if default else "false")
    if value not in ("true", "false"):
        raise line_error(n, f"{key} must be true or false, got {value!r}")
    return value == "true"


def _number(token: str, n: int, what: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise line_error(n, f"{what}: {token!r} is not a number") from None
    if not math.isfinite(value):
        raise line_error(n, f"{what}: {token!r} is not finite")
    return value


def _range(block: _Block) -> tuple[float, float]:
    """The range of an enabled variable block (its lock-range is checked for syntax)."""
    if not _flag(block, "enabled", True):
        raise line_error(block.line, f"{block.kind} {block.name!r} is disabled (enabled: false)")
    _flag(block, "lock-range", False)
    value, n = block.get("range", "")
    parts = value.split()
    if len(parts) != 2:
        raise line_error(n, f"range takes two numbers, got {value!r}")
    return _number(parts[0], n, "range"), _number(parts[1], n, "range")


def _parse_term(value: str, n: int) -> tuple[str, str, list[float]]:
    tokens = value.split()
    if len(tokens) < 2:
        raise line_error(n, f"expected 'term: name Class parameters', got {value!r}")
    label, cls, params = tokens[0], tokens[1], tokens[2:]
    if cls not in _N_PARAMS:
        raise line_error(n, f"unsupported term class {cls!r}; supported: {sorted(_N_PARAMS)}")
    k = _N_PARAMS[cls]
    if len(params) not in (k, k + 1):
        raise line_error(
            n, f"{cls} takes {k} parameters (and an optional height), got {len(params)}"
        )
    values = [_number(p, n, f"term {label!r}") for p in params]
    if len(values) == k + 1 and values[-1] != 1.0:
        raise line_error(n, f"term {label!r} has height {values[-1]!r}: only height 1 is supported")
    return label, cls, values[:k]


def _membership(cls: str, p: list[float], label: str, n: int) -> Any:
    makers = {
        "Triangle": lambda: Triangular(p[0], p[1], p[2]),
        "Trapezoid": lambda: Trapezoidal(p[0], p[1], p[2], p[3]),
        "Gaussian": lambda: Gaussian(p[0], p[1] * SQRT2),
        "Bell": lambda: GeneralizedBell(p[1], p[2], p[0]),
        "Sigmoid": lambda: Sigmoid(p[1], p[0]),
    }
    if cls not in makers:
        raise line_error(n, f"term {label!r}: {cls} terms are only for Takagi-Sugeno outputs")
    try:
        return makers[cls]()
    except InvalidParameterError as exc:
        raise line_error(n, f"term {label!r}: {exc}") from None


def _variable_of(block: _Block) -> LinguisticVariable:
    universe = _range(block)
    terms: dict[str, Any] = {}
    for value, n in block.terms:
        label, cls, p = _parse_term(value, n)
        if label in terms:
            raise line_error(n, f"term {label!r} defined twice in {block.name!r}")
        terms[label] = _membership(cls, p, label, n)
    try:
        return LinguisticVariable(block.name, universe, terms)
    except InvalidParameterError as exc:
        raise line_error(block.line, f"variable {block.name!r}: {exc}") from None


def _parse_rule(
    text: str, n: int, inputs: dict[str, Sequence[str]], output: str, outputs: Sequence[str]
) -> tuple[dict[str, str], str, float, bool]:
    """(premise, consequent, weight, uses 'and') of 'if x is A and ... then z is C [with w]'."""
    tokens = text.split()
    if "(" in text or ")" in text:
        raise line_error(n, "parentheses in rules are not supported")
    if not tokens or tokens[0] != "if" or "then" not in tokens:
        raise line_error(n, f"expected 'if x is A [and ...] then y is B [with w]', got {text!r}")
    t = tokens.index("then")
    antecedent, rest, weight = tokens[1:t], tokens[t + 1 :], 1.0
    if "with" in rest:
        if rest.index("with") != len(rest) - 2:
            raise line_error(n, f"'with' must end the rule with one weight: {text!r}")
        weight, rest = _number(rest[-1], n, "rule weight"), rest[:-2]
    if "and" in rest:
        raise line_error(n, "several consequents (more than one output) are not supported")
    if len(rest) > 3 and rest[1] == "is" and set(rest[2:-1]) <= _HEDGES:
        raise line_error(n, f"hedge {' '.join(rest[2:-1])!r} in the consequent is not supported")
    if len(rest) != 3 or rest[1] != "is" or rest[0] != output or rest[2] not in outputs:
        raise line_error(n, f"expected 'then {output} is TERM' with TERM in {list(outputs)}")
    if "or" in antecedent:
        raise line_error(n, "disjunction ('or') in rules is not supported")
    groups: list[list[str]] = [[]]
    for tok in antecedent:
        if tok == "and":
            groups.append([])
        else:
            groups[-1].append(tok)
    premise: dict[str, str] = {}
    for g in groups:
        if len(g) > 3 and g[1] == "is" and set(g[2:-1]) <= _HEDGES:
            raise line_error(n, f"hedge {' '.join(g[2:-1])!r} is not supported")
        if len(g) != 3 or g[1] != "is":
            raise line_error(n, f"expected 'variable is term', got {' '.join(g)!r}")
        var, _, term = g
        if var not in inputs or term not in inputs[var] or var in premise:
            what = "repeated" if var in premise else "unknown"
            raise line_error(n, f"{what} clause {var} is {term}; inputs and terms: {inputs}")
        premise[var] = term
    return premise, rest[2], weight, len(groups) > 1


def _operator(block: _Block, key: str, table: dict[str, Any], what: str) -> Any:
    value, n = block.get(key, "none")
    if value != "none" and value not in table:
        raise line_error(
            n, f"{what} {value!r} is not supported; supported: {sorted(table)} or none"
        )
    return table.get(value)


def from_fll(text: str, *, system: str = "auto") -> MamdaniSystem | FBFRegressor | FuzzyEngine:
    """Read a fuzzy system from ``.fll`` text.

    Parameters
    ----------
    text : str
        The file's text.
    system : {"auto", "engine", "toolbox"}, default "auto"
        ``"toolbox"``: a :class:`MamdaniSystem` or a fitted :class:`FBFRegressor`, or
        an error for what they cannot represent (see the module notes; their numbers
        follow :class:`MamdaniSystem`'s discretisation). ``"engine"``: a
        :class:`~nimc_toolbox.fuzzy.FuzzyEngine` (a
        :class:`~nimc_toolbox.fuzzy.SugenoSystem` for Takagi-Sugeno files) that
        evaluates as fuzzylite 8 does, for any standard file. ``"auto"``: the toolbox
        type where it represents the file, else the engine.

    Returns
    -------
    MamdaniSystem, FBFRegressor or FuzzyEngine

    Raises
    ------
    InvalidParameterError
        For a malformed file or a construct outside the format (the message names
        the line and the construct).
    """
    return read_system(text, system, _toolbox_from_fll, engine_from_fll)


def _toolbox_from_fll(text: str) -> MamdaniSystem | FBFRegressor:
    """Read a fuzzy system from FuzzyLite Language text.

    Parameters
    ----------
    text : str
        ``.fll`` text: one input block per input, one output, one rule block.

    Returns
    -------
    MamdaniSystem or FBFRegressor
        A Mamdani engine (``Centroid`` or ``LargestOfMaximum``; a missing resolution is
        fuzzylite's 1000) gives a :class:`MamdaniSystem`; a Takagi-Sugeno engine
        (``WeightedAverage`` of ``Constant`` terms) that is a complete grid of equal-width
        Gaussians gives a fitted :class:`FBFRegressor` (``input_range`` set to the file's ranges;
        ``Q_`` restarts at ``I / delta``).

    Raises
    ------
    InvalidParameterError
        For a malformed file or a feature nimc_toolbox cannot represent; the message
        gives the line number.
    """
    if not isinstance(text, str):
        raise InvalidParameterError(f"text must be a str, got {type(text).__name__}")
    if len(text) > LIMITS.text_bytes:
        raise line_error(1, over_limit("the text", "length", len(text), "text_bytes"))
    ins, out, rb = _blocks(text)
    for key in ("lock-previous", "lock-valid"):
        if _flag(out, key, False):
            raise line_error(
                out.keys[key][1], f"{key}: true (hold the previous output) is not supported"
            )
    if not _flag(rb, "enabled", True):
        raise line_error(rb.line, "the rule block is disabled (enabled: false)")
    activation, n = rb.get("activation", "General")
    if activation not in ("General", "none"):
        raise line_error(n, f"activation {activation!r} is not supported (only General)")
    value, n_def = out.get("defuzzifier", "none")
    parts = value.split() or ["none"]
    if parts[0] == "WeightedAverage":
        return _fll_fbf(ins, out, rb, parts, n_def)
    if parts[0] not in _DEFUZZIFIERS or len(parts) > 2:
        raise line_error(n_def, f"defuzzifier {value!r} is not supported; see the module notes")
    resolution = 1000.0 if len(parts) == 1 else _number(parts[1], n_def, "resolution")
    if resolution != int(resolution) or resolution < 3:
        raise line_error(n_def, f"resolution must be an integer >= 3, got {parts[1]!r}")
    if resolution > LIMITS.resolution:
        raise line_error(
            n_def, over_limit("the defuzzifier", "resolution", int(resolution), "resolution")
        )
    inputs, output = [_variable_of(b) for b in ins], _variable_of(out)
    text_default, n = out.get("default", "nan")
    default = None if text_default.lower() == "nan" else _number(text_default, n, "default")
    lo, hi = output.universe
    if _flag(out, "lock-range", False) and default is not None and not lo <= default <= hi:
        raise line_error(
            n, "lock-range: true would clip this default into the range: not supported"
        )
    agg_key = "aggregation" if "aggregation" in out.keys else "accumulation"
    agg = _operator(out, agg_key, _SNORMS, "aggregation")
    imp = _operator(rb, "implication", _IMPLICATIONS, "implication")
    conj = _operator(rb, "conjunction", _TNORMS, "conjunction")
    if agg is None or imp is None:
        what = "aggregation" if agg is None else "implication"
        raise line_error(out.line if agg is None else rb.line, f"a Mamdani engine needs an {what}")
    names = {v.name: v.labels for v in inputs}
    rules = []
    for text_, n in rb.rules:
        premise, cons, weight, uses_and = _parse_rule(text_, n, names, output.name, output.labels)
        if uses_and and conj is None:
            raise line_error(n, "the rule uses 'and' but the rule block has conjunction: none")
        try:
            rules.append(Rule(premise, cons, weight))
        except InvalidParameterError as exc:
            raise line_error(n, str(exc)) from None
    try:
        return MamdaniSystem(
            inputs,
            output,
            rules,
            implication=imp,
            and_method=conj or TNorm.MIN,
            aggregation=agg,
            defuzzifier=_DEFUZZIFIERS[parts[0]],
            resolution=int(resolution),
            default=default,
            name=_engine_name(text),
        )
    except InvalidParameterError as exc:
        raise line_error(rb.line, str(exc)) from None


def _engine_name(text: str) -> str | None:
    m = re.search(r"^\s*Engine:[ \t]*(\S[^#\n]*?)\s*(#.*)?$", text, re.M)
    return None if m is None else m[1]


def _fll_fbf(ins: list[_Block], out: _Block, rb: _Block, parts: list[str], n_def: int) -> Any:
    """A zero-order Takagi-Sugeno engine that is an FBF grid."""
    if len(parts) > 2 or parts[1:] not in ([], ["TakagiSugeno"], ["Automatic"]):
        raise line_error(
            n_def, f"defuzzifier {' '.join(parts)!r}: only WeightedAverage [TakagiSugeno]"
        )
    inputs = []
    for b in ins:
        universe = _range(b)
        if _flag(b, "lock-range", False):
            raise line_error(
                b.keys["lock-range"][1], "lock-range: true, but an FBF does not clip inputs"
            )
        terms = [(*_parse_term(value, n), n) for value, n in b.terms]
        for label, cls, p, n in terms:
            if cls != "Gaussian" or p[1] <= 0.0:
                what = f"a {cls}" if cls != "Gaussian" else f"a Gaussian with sd {p[1]!r}"
                raise line_error(
                    n, f"term {label!r} is {what}: an FBF has Gaussian input terms with sd > 0"
                )
        if not terms or len({t[0] for t in terms}) != len(terms):
            raise line_error(b.line, f"input {b.name!r} has no terms or repeats a term name")
        grid = [(label, p[0], p[1]) for label, _, p, _ in terms]
        inputs.append(GridInput(check_name(b.name, "variable name"), universe, grid, b.line))
    _range(out)
    constants: dict[str, float] = {}
    for value, n in out.terms:
        label, cls, p = _parse_term(value, n)
        if cls != "Constant":
            raise line_error(
                n, f"output term {label!r} is a {cls}: only Constant (zero-order) is read"
            )
        constants[label] = p[0]
    agg, n_agg = out.get("aggregation" if "aggregation" in out.keys else "accumulation", "none")
    conj = _operator(rb, "conjunction", {"AlgebraicProduct": TNorm.PRODUCT}, "conjunction")
    names = {v.name: [t[0] for t in v.terms] for v in inputs}
    rules, used = [], []
    for text_, n in rb.rules:
        premise, cons, weight, uses_and = _parse_rule(text_, n, names, out.name, list(constants))
        if uses_and and conj is None:
            raise line_error(n, "the rule uses 'and' but the rule block has conjunction: none")
        used.append(cons)
        rules.append(GridRule([premise.get(v.name) for v in inputs], constants[cons], weight, n))
    if agg not in ("none", "UnboundedSum") and len(set(used)) < len(used):
        raise line_error(n_agg, f"aggregation {agg!r} of rules sharing a consequent: not an FBF")
    return fbf_from_grid(inputs, rules, check_name(out.name, "variable name"))


def read_fll(
    path: str | os.PathLike[str], *, system: str = "auto"
) -> MamdaniSystem | FBFRegressor | FuzzyEngine:
    """Read a ``.fll`` file (see :func:`from_fll`).

    Parameters
    ----------
    path : str or path-like
    system : {"auto", "engine", "toolbox"}, default "auto"
        As for :func:`from_fll`.

    Returns
    -------
    MamdaniSystem, FBFRegressor or FuzzyEngine

    Raises
    ------
    FileFormatError
        A file that is not UTF-8 text or is over the size limit (naming the file).
    InvalidParameterError
        As :func:`from_fll`, with the file's name.
    """
    text = read_text_file(path, "a .fll file")
    try:
        return from_fll(text, system=system)
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"{path}: {exc}") from None
