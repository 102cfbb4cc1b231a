"""Read any MATLAB ``.fis`` text into a :class:`~nimc_toolbox.fuzzy.FuzzyEngine` (MATLAB semantics).

Every standard membership function (``trimf`` ... ``pimf``, ``constant``, ``linear``,
and fuzzylite's ``rampmf``, ``cosinemf``, ... that its exporter writes), several
inputs and outputs, AND (connection 1) and OR (connection 2) rules with any number of
clauses, negated clauses (``-k``: NOT), fuzzylite's hedge codes (``k.05`` somewhat,
``k.2`` very, ``k.3`` extremely, ``k.4`` very very, ``k.01`` seldom, ``0.99`` any),
rule weights; ``AndMethod`` / ``OrMethod`` ``min``, ``prod``, ``max``, ``probor`` (and
fuzzylite's other norm names), ``AggMethod`` ``max``, ``probor``, ``sum``;
``DefuzzMethod`` ``centroid``, ``bisector``, ``mom``, ``som``, ``lom``, ``wtaver``,
``wtsum``. Evaluated as MATLAB's ``evalfis`` does (see :class:`FuzzyEngine`'s
``"matlab"`` semantics: 101 output samples, the middle of the range where no rule
fires). An output whose terms are all ``constant`` / ``linear`` is a Sugeno output
(weighted average, or sum for ``wtsum``), whatever the file's type.
"""

from __future__ import annotations

import math
import re
import warnings

from ...exceptions import InvalidParameterError
from .._engine import EngineOutput, EngineRule, EngineVariable, FuzzyEngine, LinearTerm, RuleBlock
from .._expression import Clause, Connective
from .._shapes import MATLAB_SHAPES, ShapeTerm
from .._sugeno import SugenoSystem, is_sugeno
from ._interchange import check_limits, line_error

__all__ = ["FIS_POINTS", "engine_from_fis", "engine_to_fis"]

FIS_POINTS = 101  # MATLAB's default number of output samples (NumSamplePoints)
_SECTION = re.compile(r"^\[(System|Input(\d+)|Output(\d+)|Rules)\]$")
_MF = re.compile(r"^'([^']*)'\s*:\s*'([^']*)'\s*,\s*\[([^\]]*)\]$")
_RULE = re.compile(r"^(?P<ins>[^,]*),(?P<outs>[^(]*)\((?P<w>[^)]*)\)\s*:\s*(?P<conn>\S+)$")
_TNORM = {
    "min": "Minimum",
    "prod": "AlgebraicProduct",
    "bounded_difference": "BoundedDifference",
    "drastic_product": "DrasticProduct",
    "einstein_product": "EinsteinProduct",
    "hamacher_product": "HamacherProduct",
    "nilpotent_minimum": "NilpotentMinimum",
}
_SNORM = {
    "max": "Maximum",
    "probor": "AlgebraicSum",
    "sum": "UnboundedSum",
    "bounded_sum": "BoundedSum",
    "normalized_sum": "NormalizedSum",
    "drastic_sum": "DrasticSum",
    "einstein_sum": "EinsteinSum",
    "hamacher_sum": "HamacherSum",
    "nilpotent_maximum": "NilpotentMaximum",
}
_DEFUZZ = {
    "centroid": "Centroid",
    "bisector": "Bisector",
    "mom": "MeanOfMaximum",
    "som": "SmallestOfMaximum",
    "lom": "LargestOfMaximum",
    "wtaver": "WeightedAverage",
    "wtsum": "WeightedSum",
}
_HEDGE_CODES = {0.01: ("seldom",), 0.05: ("somewhat",), 0.2: ("very",), 0.3: ("extremely",)}
_HEDGE_CODES[0.4] = ("very", "very")


def _sections(text: str) -> dict[str, tuple[int, dict[str, tuple[str, int]]]]:
    out: dict[str, tuple[int, dict[str, tuple[str, int]]]] = {}
    cur: dict[str, tuple[str, int]] | None = None
    rules: list[tuple[str, int]] = []
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("%", 1)[0].strip()
        if not line or line.startswith("#"):
            continue
        m = _SECTION.match(line)
        if m:
            if line in out:
                raise line_error(n, f"section {line} given twice")
            cur = {}
            out[line] = (n, cur)
            continue
        if cur is None:
            raise line_error(n, f"{line!r} before the first [section]")
        if line.startswith("[") and not line.startswith("[Rules"):
            raise line_error(n, f"unknown section {line!r}")
        if out and list(out)[-1] == "[Rules]":
            rules.append((line, n))
            cur[f"rule{len(rules)}"] = (line, n)
            continue
        key, eq, value = (s.strip() for s in line.partition("="))
        if not eq:
            raise line_error(n, f"expected 'Key=value', got {line!r}")
        cur[key] = (value, n)
    return out


def _text(value: str) -> str:
    return value[1:-1] if len(value) >= 2 and value[0] == value[-1] == "'" else value


def _num(token: str, what: str) -> float:
    try:
        return float(token)
    except ValueError:
        raise InvalidParameterError(f"{what}: {token!r} is not a number") from None


def _variable(head: str, sec: tuple[int, dict[str, tuple[str, int]]]) -> tuple[str, tuple, dict]:
    line, keys = sec
    name = _text(keys.get("Name", ("", line))[0])
    rng, n = keys.get("Range", ("", line))
    parts = rng.strip("[]").split()
    if len(parts) != 2:
        raise line_error(n, f"{head} Range takes [low high], got {rng!r}")
    universe = (_num(parts[0], "Range"), _num(parts[1], "Range"))
    if math.isnan(universe[0]) or math.isnan(universe[1]) or universe[0] > universe[1]:
        raise line_error(n, f"{head} Range must be [low high] with low <= high, got {rng!r}")
    count, n_count = keys.get("NumMFs", ("0", line))
    check_limits(terms=round(_num(count, "NumMFs")), line=n_count)
    terms: dict[str, object] = {}
    for k in range(1, round(_num(count, "NumMFs")) + 1):
        value, n = keys.get(f"MF{k}", ("", line))
        m = _MF.match(value)
        if m is None:
            what = f"there is no MF{k} (NumMFs={count})" if not value else repr(value)
            raise line_error(n, f"{head} MF{k}: expected 'name':'type',[params], got {what}")
        label, kind = m[1], m[2]
        if kind == "function":
            raise line_error(
                n,
                f"{head} MF{k} {label!r} is a 'function' term (a formula, fuzzylite's "
                "scripting), not a membership function of the .fis shapes",
            )
        params = [_num(p, f"MF{k}") for p in m[3].replace(",", " ").split()]
        try:
            term: object = (
                LinearTerm(tuple(params))
                if kind == "linear"
                else ShapeTerm.from_matlab(kind, params)
            )
        except InvalidParameterError as exc:
            raise line_error(n, f"{head} MF{k} {label!r}: {exc}") from None
        if kind not in MATLAB_SHAPES and kind != "linear":
            raise line_error(n, f"{head} MF{k}: unknown membership function {kind!r}")
        if label in terms:  # rules name terms by index: keep both
            label = f"{label}#{k}"
        terms[label] = term
    return name, universe, terms


def _clause(code: float, var: str, labels: list[str], n: int) -> Clause | None:
    if code == 0:
        return None
    k = math.floor(abs(code)) - 1
    frac = round(abs(code) - math.floor(abs(code)), 6)
    hedges: tuple[str, ...] = ("not",) if code < 0 else ()
    if frac == 0.99:
        return Clause(var, None, (*hedges, "any"))
    if frac:
        if frac not in _HEDGE_CODES:
            raise line_error(n, f"rule code {code!r}: no hedge has the fraction {frac!r}")
        hedges = (*hedges, *_HEDGE_CODES[frac])
    if not 0 <= k < len(labels):
        raise line_error(
            n, f"rule code {code!r} names term {k + 1} of {var!r}, which has {len(labels)}"
        )
    return Clause(var, labels[k], hedges)


def engine_from_fis(text: str) -> FuzzyEngine:
    """A :class:`FuzzyEngine` (or :class:`SugenoSystem`) evaluated as MATLAB's ``evalfis``.

    Parameters
    ----------
    text : str
        ``.fis`` text.

    Returns
    -------
    FuzzyEngine

    Raises
    ------
    InvalidParameterError
        For a malformed file or a construct outside the format, naming the line.
    """
    secs = _sections(text)
    if "[System]" not in secs:
        raise line_error(1, "missing section [System]")
    line, system = secs["[System]"]

    def method(key: str, table: dict[str, str], default: str = "") -> str | None:
        value, n = system.get(key, (f"'{default}'", line))
        name = _text(value)
        if not name:
            return None
        if name not in table:
            raise line_error(n, f"{key} {name!r} is not one of {sorted(table)}")
        return table[name]

    n_in = int(_num(system.get("NumInputs", ("0", line))[0], "NumInputs"))
    n_out = int(_num(system.get("NumOutputs", ("0", line))[0], "NumOutputs"))
    inputs, outputs = [], []
    for k in range(1, n_in + 1):
        if f"[Input{k}]" not in secs:
            raise line_error(line, f"NumInputs={n_in} but there is no [Input{k}]")
        name, universe, terms = _variable(f"Input{k}", secs[f"[Input{k}]"])
        inputs.append(EngineVariable(name, universe, terms))
    defuzz = method("DefuzzMethod", _DEFUZZ, "centroid") or "Centroid"
    agg = method("AggMethod", _SNORM)
    for k in range(1, n_out + 1):
        if f"[Output{k}]" not in secs:
            raise line_error(line, f"NumOutputs={n_out} but there is no [Output{k}]")
        name, universe, terms = _variable(f"Output{k}", secs[f"[Output{k}]"])
        kinds = {type(t) for t in terms.values()}
        sugeno = all(
            isinstance(t, LinearTerm) or (isinstance(t, ShapeTerm) and t.kind == "Constant")
            for t in terms.values()
        )
        d = defuzz
        if sugeno and defuzz not in ("WeightedAverage", "WeightedSum"):
            d = "WeightedAverage"  # a hybrid file: one DefuzzMethod for every output
        if LinearTerm in kinds and not sugeno:
            raise line_error(secs[f"[Output{k}]"][0], f"Output{k} mixes linear and other terms")
        outputs.append(
            EngineOutput(
                name,
                universe,
                terms,
                d,
                FIS_POINTS,
                agg if d not in ("WeightedAverage", "WeightedSum") else None,
                weighting="TakagiSugeno" if sugeno else "Automatic",
            )
        )
    rules = []
    r_line, r_keys = secs.get("[Rules]", (line, {}))
    check_limits(rules=len(r_keys), line=r_line)
    in_labels = [list(v.terms) for v in inputs]
    out_labels = [list(v.terms) for v in outputs]
    for value, n in r_keys.values():
        m = _RULE.match(value)
        if m is None:
            raise line_error(n, f"expected 'in ... , out ... (weight) : connection', got {value!r}")
        ins = [_num(t, "rule") for t in m["ins"].replace(",", " ").split()]
        outs = [_num(t, "rule") for t in m["outs"].split()]
        if len(ins) != n_in or len(outs) != n_out:
            raise line_error(n, f"a rule has {n_in} input and {n_out} output codes, got {value!r}")
        conn = m["conn"]
        if conn not in ("1", "2"):
            raise line_error(n, f"connection must be 1 (AND) or 2 (OR), got {conn!r}")
        clauses = [
            c
            for c in (
                _clause(code, v.name, lab, n)
                for code, v, lab in zip(ins, inputs, in_labels, strict=True)
            )
            if c is not None
        ]
        conclusions = tuple(
            c
            for c in (
                _clause(code, v.name, lab, n)
                for code, v, lab in zip(outs, outputs, out_labels, strict=True)
            )
            if c is not None
        )
        if not clauses or not conclusions:
            warnings.warn(
                f"line {n}: rule {value!r} has no premise or no conclusion: it never fires",
                stacklevel=2,
            )
            continue
        premise: Clause | Connective = clauses[0]
        for c in clauses[1:]:
            premise = Connective("and" if conn == "1" else "or", premise, c)
        rules.append(EngineRule(premise, conclusions, _num(m["w"], "rule weight"), value))
    block = RuleBlock(
        tuple(rules),
        method("AndMethod", _TNORM),
        method("OrMethod", _SNORM),
        method("ImpMethod", _TNORM),
    )
    name = _text(system.get("Name", ("'fis'", line))[0]) or "fis"
    cls = SugenoSystem if is_sugeno(outputs) else FuzzyEngine
    try:
        return cls(inputs, outputs, [block], name=name, semantics="matlab")
    except InvalidParameterError as exc:
        raise line_error(line, str(exc)) from None


# ---------------------------------------------------------------- writing
_CODES = {v: k for k, v in _HEDGE_CODES.items()}
_MATLAB_OF = {kind: name for name, (kind, _) in MATLAB_SHAPES.items()}
_MATLAB_OF.update({"Binary": "binarymf"})


def _fis_number(v: float) -> str:
    return repr(float(v))


def _mf_text(label: str, term: object) -> str:
    if isinstance(term, LinearTerm):
        kind, params = "linear", list(term.coefficients)
    elif isinstance(term, ShapeTerm) and term.kind in _MATLAB_OF:
        if term.height != 1.0:
            raise InvalidParameterError(
                f"term {label!r} has height {term.height!r}: a .fis term has none"
            )
        kind = _MATLAB_OF[term.kind]
        perm = MATLAB_SHAPES[kind][1]
        params = list(term.params)
        if perm is not None:  # fuzzylite order -> MATLAB order
            inverse = [0] * len(perm)
            for i, j in enumerate(perm):
                inverse[j] = i
            params = [params[inverse[j]] for j in range(len(perm))]
    else:
        what = term.kind if isinstance(term, ShapeTerm) else type(term).__name__
        raise InvalidParameterError(f"term {label!r}: a {what} has no .fis membership function")
    if "'" in label or "\n" in label:
        raise InvalidParameterError(f"term name {label!r} cannot be quoted in a .fis file")
    return f"'{label}':'{kind}',[{' '.join(map(_fis_number, params))}]"


def _code(clause: Clause | None, labels: list[str]) -> str:
    if clause is None:
        return "0"
    hedges = list(clause.hedges)
    sign = "-" if hedges[:1] == ["not"] else ""
    if sign:
        hedges = hedges[1:]
    if clause.term is None:
        return f"{sign}0.99"
    k = labels.index(clause.term) + 1
    if not hedges:
        return f"{sign}{k}"
    key = tuple(hedges)
    if key not in _CODES:
        raise InvalidParameterError(f"hedges {' '.join(hedges)!r} have no .fis code")
    return f"{sign}{k + _CODES[key]:g}"


def _flat(node: Clause | Connective, op: str | None = None) -> tuple[str | None, list[Clause]]:
    if isinstance(node, Clause):
        return op, [node]
    if op is not None and node.op != op:
        raise InvalidParameterError(
            "a .fis rule is all AND or all OR: this premise mixes them (use .fll)"
        )
    _, left = _flat(node.left, node.op)
    _, right = _flat(node.right, node.op)
    return node.op, left + right


def engine_to_fis(engine: FuzzyEngine, name: str | None = None) -> str:
    """The MATLAB ``.fis`` text of an engine (what :func:`engine_from_fis` reads back).

    Parameters
    ----------
    engine : FuzzyEngine
    name : str, optional
        The FIS ``Name``; default ``engine.name``.

    Returns
    -------
    str

    Raises
    ------
    InvalidParameterError
        For what a ``.fis`` cannot say (the message names the construct): several rule
        blocks, a premise mixing AND and OR or naming an input twice, hedges without a
        code, chained rules, outputs integrated differently, locked ranges, term heights.

    Warns
    -----
    UserWarning
        When the numbers of the file will differ (an engine of fuzzylite semantics, a
        resolution other than 101, a default other than MATLAB's middle of the range).
    """
    if len(engine.blocks) != 1:
        raise InvalidParameterError(
            f"a .fis file has one rule block, this engine {len(engine.blocks)}"
        )
    block = engine.blocks[0]
    integral = [o for o in engine.outputs if o.integral]
    weighted = [o for o in engine.outputs if not o.integral]
    defuzz = {o.defuzzifier for o in integral} or {o.defuzzifier for o in weighted}
    aggs = {o.aggregation for o in integral}
    if len(defuzz) > 1 or len(aggs) > 1 or len({o.defuzzifier for o in weighted}) > 1:
        raise InvalidParameterError(
            "a .fis file has one DefuzzMethod and one AggMethod for every output; this "
            f"engine has {sorted(defuzz)} and {sorted(map(str, aggs))}"
        )
    notes = []
    if engine.semantics != "matlab":
        notes.append("the engine has fuzzylite semantics (midpoint samples, NaN or the default)")
    for o in integral:
        if o.resolution != FIS_POINTS:
            notes.append(
                f"output {o.name!r} has resolution {o.resolution}, MATLAB samples {FIS_POINTS}"
            )
    for v in [*engine.inputs, *engine.outputs]:
        if v.lock_range:
            raise InvalidParameterError(f"{v.name!r} has lock-range: a .fis file cannot say it")
    if notes:
        warnings.warn(
            "the .fis file evaluates as MATLAB does: " + "; ".join(notes), UserWarning, stacklevel=3
        )
    rev_t = {v: k for k, v in _TNORM.items()}
    rev_s = {v: k for k, v in _SNORM.items()}
    rev_d = {v: k for k, v in _DEFUZZ.items()}
    kind = "sugeno" if not integral else ("mamdani" if not weighted else "hybrid")
    text_name = name or engine.name
    if "'" in text_name or "\n" in text_name:
        raise InvalidParameterError(f"system name {text_name!r} cannot be quoted in a .fis file")
    agg = next(iter(aggs)) if aggs else None
    lines = [
        "[System]",
        f"Name='{text_name}'",
        f"Type='{kind}'",
        "Version=2.0",
        f"NumInputs={len(engine.inputs)}",
        f"NumOutputs={len(engine.outputs)}",
        f"NumRules={len(block.rules)}",
        f"AndMethod='{rev_t.get(block.conjunction or '', 'min')}'",
        f"OrMethod='{rev_s.get(block.disjunction or '', 'max')}'",
        f"ImpMethod='{rev_t.get(block.implication or '', 'min')}'",
        f"AggMethod='{rev_s.get(agg or '', 'max')}'",
        f"DefuzzMethod='{rev_d[next(iter(defuzz))]}'",
    ]
    for head, variables in (("Input", engine.inputs), ("Output", engine.outputs)):
        for k, v in enumerate(variables, start=1):
            if "'" in v.name or "\n" in v.name:
                raise InvalidParameterError(f"variable name {v.name!r} cannot be quoted")
            lines += ["", f"[{head}{k}]", f"Name='{v.name}'"]
            lines.append(f"Range=[{_fis_number(v.universe[0])} {_fis_number(v.universe[1])}]")
            lines.append(f"NumMFs={len(v.terms)}")
            lines += [
                f"MF{j}={_mf_text(t, term)}" for j, (t, term) in enumerate(v.terms.items(), 1)
            ]
    lines += ["", "[Rules]"]
    for rule in block.rules:
        op, clauses = _flat(rule.premise)
        by_var: dict[str, Clause] = {}
        for c in clauses:
            if c.variable not in {v.name for v in engine.inputs}:
                raise InvalidParameterError(
                    f"rule {rule.text!r} reads an output: a .fis rule cannot"
                )
            if c.variable in by_var:
                raise InvalidParameterError(f"rule {rule.text!r} names {c.variable!r} twice")
            by_var[c.variable] = c
        concl = {c.variable: c for c in rule.conclusions}
        ins = [_code(by_var.get(v.name), list(v.terms)) for v in engine.inputs]
        outs = [_code(concl.get(o.name), list(o.terms)) for o in engine.outputs]
        conn = "2" if op == "or" else "1"
        lines.append(f"{' '.join(ins)}, {' '.join(outs)} ({_fis_number(rule.weight)}) : {conn}")
    return "\n".join(lines) + "\n"
