"""Read any FuzzyLite Language text into a :class:`~nimc_toolbox.fuzzy.FuzzyEngine`.

Everything fuzzylite 8's ``FllImporter`` reads except what is scripting rather than a
fuzzy system: ``Function`` terms (formulas) and the rule activations other than
``General`` (``First``, ``Highest``, ... select rules by their degree at run time).
Errors are :class:`~nimc_toolbox.exceptions.InvalidParameterError` prefixed by the
line once (``"line 12: ..."``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

from ...exceptions import InvalidParameterError
from .._engine import (
    INTEGRAL,
    WEIGHTED,
    EngineOutput,
    EngineRule,
    EngineVariable,
    FuzzyEngine,
    LinearTerm,
    RuleBlock,
)
from .._expression import Clause, Connective, parse_premise, parse_proposition
from .._shapes import SHAPES, ShapeTerm
from .._sugeno import SugenoSystem, is_sugeno
from ._interchange import check_limits, check_name, line_error

__all__ = ["engine_from_fll", "engine_to_fll"]

_VAR_KEYS = {"description", "enabled", "range", "lock-range"}
_KEYS = {
    "InputVariable": _VAR_KEYS,
    "OutputVariable": _VAR_KEYS
    | {"aggregation", "accumulation", "defuzzifier", "default", "lock-previous", "lock-valid"},
    "RuleBlock": {
        "description",
        "enabled",
        "conjunction",
        "disjunction",
        "implication",
        "activation",
    },
}


@dataclass
class _Block:
    kind: str
    name: str
    line: int
    keys: dict[str, tuple[str, int]] = field(default_factory=dict)
    items: list[tuple[str, int]] = field(default_factory=list)

    def get(self, key: str, default: str) -> tuple[str, int]:
        return self.keys.get(key, (default, self.line))


def _split(text: str) -> tuple[str, list[_Block]]:
    name, blocks = "engine", []
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        key, colon, value = (s.strip() for s in line.partition(":"))
        if not colon:
            raise line_error(n, f"expected 'key: value', got {line!r}")
        if key in _KEYS:
            blocks.append(_Block(key, value, n))
        elif key == "Engine":
            name = value or name
        elif not blocks:
            if key != "description":
                raise line_error(
                    n, f"{key!r} outside an InputVariable, OutputVariable or RuleBlock"
                )
        elif key in ("term", "rule"):
            want = "rule" if blocks[-1].kind == "RuleBlock" else "term"
            if key != want:
                raise line_error(n, f"a {key} in a {blocks[-1].kind} (expected {want})")
            blocks[-1].items.append((value, n))
        elif key not in _KEYS[blocks[-1].kind]:
            raise line_error(n, f"key {key!r} is not valid in a {blocks[-1].kind}")
        else:
            blocks[-1].keys[key] = (value, n)
    return name, blocks


def _flag(b: _Block, key: str, default: bool) -> bool:
    value, n = b.get(key, "true" if default else "false")
    if value not in ("true", "false"):
        raise line_error(n, f"{key} must be true or false, got {value!r}")
    return value == "true"


def _num(token: str, what: str) -> float:
    try:
        return float(token)
    except ValueError:
        raise InvalidParameterError(f"{what}: {token!r} is not a number") from None


def _range(b: _Block) -> tuple[float, float]:
    value, n = b.get("range", "")
    parts = value.split()
    if len(parts) != 2:
        raise line_error(n, f"range takes two numbers, got {value!r}")
    lo, hi = (_at(n, _num, p, "range") for p in parts)
    if math.isnan(lo) or math.isnan(hi) or lo > hi:
        raise line_error(n, f"range must be two numbers low <= high, got {value!r}")
    return lo, hi


def _at(n: int, fn, *args, **kwargs):  # type: ignore[no-untyped-def]
    """Call ``fn``; an InvalidParameterError gets the line prefix once."""
    try:
        return fn(*args, **kwargs)
    except InvalidParameterError as exc:
        if str(exc).startswith("line "):
            raise
        raise line_error(n, str(exc)) from None


def _term(value: str) -> tuple[str, object]:
    tokens = value.split()
    if len(tokens) < 2:
        raise InvalidParameterError(f"expected 'term: name Class parameters', got {value!r}")
    label, cls, params = tokens[0], tokens[1], tokens[2:]
    if cls == "Function":
        raise InvalidParameterError(
            f"term {label!r} is a Function (a formula evaluated by fuzzylite's scripting), "
            "not a membership function of the .fll/.fis shapes"
        )
    if cls == "Linear":
        return label, LinearTerm(tuple(_num(p, f"Linear term {label!r}") for p in params))
    if cls not in SHAPES:
        raise InvalidParameterError(
            f"term {label!r}: unknown term class {cls!r}; known: {sorted([*SHAPES, 'Linear'])}"
        )
    values = [_num(p, f"{cls} term {label!r}") for p in params]
    k = SHAPES[cls][0]
    height = 1.0
    if (k >= 0 and len(values) == k + 1 and cls != "Constant") or (k < 0 and len(values) % 2):
        height, values = values[-1], values[:-1]
    try:
        return label, ShapeTerm(cls, tuple(values), height)
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"{cls} term {label!r}: {exc}") from None


def _terms(b: _Block) -> dict[str, object]:
    check_limits(terms=len(b.items), line=b.line)
    terms: dict[str, object] = {}
    for value, n in b.items:
        label, term = _at(n, _term, value)
        if label in terms:  # fuzzylite's rules then name the last one
            warnings.warn(
                f"line {n}: term {label!r} defined twice in {b.kind} {b.name!r}; rules "
                "name the last one, as in fuzzylite",
                stacklevel=4,
            )
            terms.pop(label)
        terms[label] = term
    return terms


def _output(b: _Block) -> EngineOutput:
    value, n = b.get("defuzzifier", "none")
    parts = value.split()
    if not parts or parts[0] not in INTEGRAL + WEIGHTED:
        raise line_error(n, f"defuzzifier {value!r} is not one of {list(INTEGRAL + WEIGHTED)}")
    resolution, weighting = 1000, "Automatic"
    if parts[0] in INTEGRAL and len(parts) > 1:
        r = _at(n, _num, parts[1], "resolution")
        resolution = check_limits(resolution=r, line=n)
    elif parts[0] in WEIGHTED and len(parts) > 1:
        weighting = parts[1]
    agg_key = "aggregation" if "aggregation" in b.keys else "accumulation"
    agg, _ = b.get(agg_key, "none")
    default, n_def = b.get("default", "nan")
    if _flag(b, "lock-valid", False):
        raise line_error(b.keys["lock-valid"][1], "lock-valid is fuzzylite 5's lock-previous")
    return _at(
        b.line,
        EngineOutput,
        b.name,
        _range(b),
        _terms(b),
        parts[0],
        resolution,
        None if agg == "none" else agg,
        _at(n_def, _num, default, "default"),
        _flag(b, "lock-range", False),
        _flag(b, "lock-previous", False),
        weighting,
    )


def _rule(text: str, names: dict[str, list[str]], outputs: dict[str, list[str]]) -> EngineRule:
    tokens = text.split()
    if not tokens or tokens[0] != "if" or "then" not in tokens:
        raise InvalidParameterError(f"expected 'if ... then ... [with w]', got {text!r}")
    t = tokens.index("then")
    rest, weight = tokens[t + 1 :], 1.0
    if "with" in rest:
        if rest.index("with") != len(rest) - 2:
            raise InvalidParameterError(f"'with' must end the rule with one weight: {text!r}")
        weight, rest = _num(rest[-1], "rule weight"), rest[:-2]
    premise = parse_premise(" ".join(tokens[1:t]), names)
    groups: list[list[str]] = [[]]
    for tok in rest:
        if tok == "and":
            groups.append([])
        else:
            groups[-1].append(tok)
    conclusions = tuple(parse_proposition(g, outputs, "consequent") for g in groups)
    return EngineRule(premise, conclusions, weight, text)


def _rule_block(b: _Block, names: dict[str, list[str]], outputs: dict[str, list[str]]) -> RuleBlock:
    activation, n = b.get("activation", "General")
    if activation.split()[0] not in ("General", "none"):
        raise line_error(
            n,
            f"activation {activation!r} selects rules by their degree at run time "
            "(fuzzylite-specific, no MATLAB counterpart): only General is read",
        )
    check_limits(rules=len(b.items), line=b.line)
    rules = tuple(_at(n, _rule, text, names, outputs) for text, n in b.items)
    ops = {}
    for key in ("conjunction", "disjunction", "implication"):
        value, _ = b.get(key, "none")
        ops[key] = None if value == "none" else value
    return _at(
        b.line, RuleBlock, rules, ops["conjunction"], ops["disjunction"], ops["implication"], b.name
    )


def engine_from_fll(text: str) -> FuzzyEngine:
    """A :class:`FuzzyEngine` (or :class:`SugenoSystem`) with fuzzylite 8's semantics.

    Parameters
    ----------
    text : str
        ``.fll`` text.

    Returns
    -------
    FuzzyEngine
        A :class:`SugenoSystem` when every output is weighted with Constant/Linear terms.

    Raises
    ------
    InvalidParameterError
        For a malformed file or a construct outside the formats, naming the line.
    """
    name, blocks = _split(text)
    for b in blocks:
        if b.kind != "RuleBlock" and not _flag(b, "enabled", True):
            raise line_error(b.line, f"{b.kind} {b.name!r} is disabled (enabled: false)")
    ins = [
        _at(b.line, EngineVariable, b.name, _range(b), _terms(b), _flag(b, "lock-range", False))
        for b in blocks
        if b.kind == "InputVariable"
    ]
    outs = [_output(b) for b in blocks if b.kind == "OutputVariable"]
    last = len(text.splitlines()) or 1
    for kind in ("InputVariable", "OutputVariable", "RuleBlock"):
        if not any(b.kind == kind for b in blocks):
            raise line_error(last, f"missing section: the file has no {kind}")
    names = {v.name: list(v.terms) for v in [*ins, *outs]}
    out_names = {v.name: list(v.terms) for v in outs}
    rbs = [
        _rule_block(b, names, out_names)
        for b in blocks
        if b.kind == "RuleBlock" and _flag(b, "enabled", True)
    ]
    line = blocks[-1].line if blocks else 1
    cls = SugenoSystem if is_sugeno(outs) else FuzzyEngine
    return _at(line, cls, ins, outs, rbs, name=name, semantics="fuzzylite")


# ---------------------------------------------------------------- writing
def _number(v: float) -> str:
    return repr(float(v))


def _term_text(label: str, term: object) -> str:
    if isinstance(term, LinearTerm):
        body = "Linear " + " ".join(map(_number, term.coefficients))
    elif isinstance(term, ShapeTerm):
        body = " ".join([term.kind, *map(_number, term.params)])
        if term.height != 1.0 and term.kind != "Constant":
            body += f" {_number(term.height)}"
    else:
        raise InvalidParameterError(
            f"term {label!r} is a {type(term).__name__}, which has no fuzzylite term; "
            "use ShapeTerm or LinearTerm"
        )
    return f"  term: {check_name(label, 'term name')} {body}"


def _clause_text(c: Clause) -> str:
    return " ".join([c.variable, "is", *c.hedges, *([] if c.term is None else [c.term])])


def _premise_text(node: Clause | Connective, top: bool = True) -> str:
    if isinstance(node, Clause):
        return _clause_text(node)
    text = f"{_premise_text(node.left, False)} {node.op} {_premise_text(node.right, False)}"
    return text if top else f"({text})"


def engine_to_fll(engine: FuzzyEngine, name: str | None = None) -> str:
    """The FuzzyLite Language text of an engine (what :func:`engine_from_fll` reads back).

    Parameters
    ----------
    engine : FuzzyEngine
    name : str, optional
        Engine name; default ``engine.name``.

    Returns
    -------
    str

    Warns
    -----
    UserWarning
        For an engine read from a ``.fis`` (MATLAB semantics): fuzzylite samples
        midpoints and returns NaN where no rule fires, so the numbers may differ.
    """
    if engine.semantics != "fuzzylite":
        warnings.warn(
            f"engine {engine.name!r} has MATLAB semantics; the .fll file evaluates as fuzzylite "
            "does (midpoint samples, NaN or the default where no rule fires)",
            UserWarning,
            stacklevel=3,
        )
    text_name = name or engine.name
    if not text_name or "\n" in text_name:
        raise InvalidParameterError(f"engine name {text_name!r} cannot be written")
    lines = [f"Engine: {text_name}"]
    for v in engine.inputs:
        lo, hi = v.universe
        lines += [
            f"InputVariable: {check_name(v.name, 'variable name')}",
            "  enabled: true",
            f"  range: {_number(lo)} {_number(hi)}",
            f"  lock-range: {'true' if v.lock_range else 'false'}",
        ]
        lines += [_term_text(t, term) for t, term in v.terms.items()]
    for o in engine.outputs:
        lo, hi = o.universe
        defuzz = o.defuzzifier + (
            f" {o.resolution}"
            if o.integral
            else ("" if o.weighting == "Automatic" else f" {o.weighting}")
        )
        lines += [
            f"OutputVariable: {check_name(o.name, 'variable name')}",
            "  enabled: true",
            f"  range: {_number(lo)} {_number(hi)}",
            f"  lock-range: {'true' if o.lock_range else 'false'}",
            f"  aggregation: {o.aggregation or 'none'}",
            f"  defuzzifier: {defuzz}",
            f"  default: {_number(o.default)}",
            f"  lock-previous: {'true' if o.lock_previous else 'false'}",
        ]
        lines += [_term_text(t, term) for t, term in o.terms.items()]
    for b in engine.blocks:
        lines += [
            f"RuleBlock: {b.name}".rstrip(),
            "  enabled: true",
            f"  conjunction: {b.conjunction or 'none'}",
            f"  disjunction: {b.disjunction or 'none'}",
            f"  implication: {b.implication or 'none'}",
            "  activation: General",
        ]
        for r in b.rules:
            then = " and ".join(_clause_text(c) for c in r.conclusions)
            tail = f" with {_number(r.weight)}" if r.weight != 1.0 else ""
            lines.append(f"  rule: if {_premise_text(r.premise)} then {then}{tail}")
    return "\n".join(lines) + "\n"
