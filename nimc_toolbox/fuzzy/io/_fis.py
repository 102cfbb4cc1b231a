"""Fuzzy systems in the MATLAB Fuzzy Logic Toolbox text format (``.fis``).

:func:`to_fis` writes a :class:`~nimc_toolbox.fuzzy.MamdaniSystem` as a ``'mamdani'``
FIS and a fitted :class:`~nimc_toolbox.fuzzy.FBFRegressor` as a zero-order
``'sugeno'`` FIS; :func:`from_fis` reads either back. Numbers are written with
``repr`` (at most 17 significant digits, read back exactly).

* ``Triangular(a, b, c)``: ``'trimf',[a b c]``; ``Trapezoidal(a, b, c, d)``:
  ``'trapmf',[a b c d]``; ``Gaussian(c, sigma)``: ``'gaussmf',[sd c]`` with
  ``sd = sigma / sqrt(2)``; ``GeneralizedBell(a, b, c)``: ``'gbellmf',[a b c]``;
  ``Sigmoid(a, c)``: ``'sigmf',[a c]``.
* ``and_method`` min, product: ``AndMethod='min'``, ``'prod'``; ``implication`` mini,
  product: ``ImpMethod='min'``, ``'prod'``; ``aggregation`` max, algebraic_sum:
  ``AggMethod='max'``, ``'probor'``.
* ``defuzzifier`` centroid: ``DefuzzMethod='centroid'``; maximum: ``'lom'`` on an
  output universe >= 0, ``'som'`` on one <= 0 (both the largest value there).
* Rule weight: ``(w)``; a don't-care input: index 0.

A ``resolution`` other than 101 is written with a ``UserWarning``: the file does
not store it and MATLAB samples 101 points.

Refused with :class:`~nimc_toolbox.exceptions.InvalidParameterError` (MATLAB has
no built-in for them, or the file cannot say them): the implications of eq 2.6-2.8,
the bounded t-norm and bounded sum, t-norm aggregation, centre-average
defuzzification of a Mamdani system, the ``maximum`` defuzzifier on an output
universe that straddles 0 (MATLAB's ``lom`` takes the maximiser largest in
*magnitude*) and a ``default`` other than None or the
middle of the output range (MATLAB's output when no rule fires).

Reading (``from_fis(text, system=...)``): ``"toolbox"`` gives a :class:`MamdaniSystem`
or an FBF and refuses negated or hedged clauses, ``OR`` rules with several clauses,
several outputs, ``linear`` consequents, other membership functions and methods, gaps in
the universe; ``"engine"`` gives a :class:`~nimc_toolbox.fuzzy.FuzzyEngine` (a
:class:`~nimc_toolbox.fuzzy.SugenoSystem` for Sugeno files) evaluated as MATLAB's
``evalfis`` does, for every standard file (measured on fuzzylite's 71 example ``.fis``
files: 60 agree with pyfuzzylite on their ``.fll`` twins evaluated the MATLAB way, to
1e-6; see ``tests/data/fuzzy_files``); ``"auto"`` (the default) the first where it
fits, else the second.

Where MATLAB computes differently:

* ``centroid``: MATLAB averages 101 equally weighted samples of ``linspace(lo, hi,
  101)``; :class:`MamdaniSystem` applies the trapezoidal rule (half weight at the
  ends), so outputs differ when the aggregated set is non-zero at the ends of the output
  universe (by up to 0.09 on the [0, 30] output of the tipper in tests/data).
* :class:`MamdaniSystem` clips inputs to their ranges; MATLAB evaluates the
  memberships at out-of-range inputs (with a warning), so outputs differ there.
* A system read from a file gets ``default`` = the middle of its output range, as
  in MATLAB; a system with ``default=None`` is written unchanged (it raises where
  MATLAB returns the middle).

An FBF is written as in :mod:`nimc_toolbox.fuzzy.io._fll` (Gaussians in physical
units, one ``'constant'`` output per rule, ``AndMethod='prod'``,
``DefuzzMethod='wtaver'``), with the same caveat: where every Gaussian of an input
underflows, far outside the input range, the FBF keeps the nearest rule while
MATLAB divides 0 by 0 (and returns the middle of the output range).
"""

from __future__ import annotations

import math
import os
import re
import warnings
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
from ._fis_engine import engine_from_fis, engine_to_fis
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

__all__ = ["from_fis", "read_fis", "to_fis", "write_fis"]

_POINTS = 101  # MATLAB's default number of output samples (evalfisOptions NumSamplePoints)
_AND = {"min": TNorm.MIN, "prod": TNorm.PRODUCT}
_OR = ("max", "probor")
_IMP = {"min": Implication.MINI, "prod": Implication.PRODUCT}
_AGG = {"max": TConorm.MAX, "probor": TConorm.ALGEBRAIC_SUM}
_N_PARAMS = {"trimf": 3, "trapmf": 4, "gaussmf": 2, "gbellmf": 3, "sigmf": 2, "constant": 1}
_REQUIRED = "Type NumInputs NumOutputs AndMethod ImpMethod AggMethod DefuzzMethod".split()
_SYSTEM_KEYS = {*_REQUIRED, "Name", "Version", "NumRules", "OrMethod"}
_SECTION = re.compile(r"^\[(System|Input(\d+)|Output(\d+)|Rules)\]$")
_RANGE = re.compile(r"^\[\s*(\S+)\s+(\S+)\s*\]$")
_MF = re.compile(r"^'([^']*)'\s*:\s*'([^']*)'\s*,\s*\[([^\]]*)\]$")
_RULE = re.compile(r"^(?P<ins>[^,]*),(?P<outs>[^(]*)\((?P<w>[^)]*)\)\s*:\s*(?P<conn>\S+)$")


# ---------------------------------------------------------------- writing
def _mf(mf: Any) -> str:
    """``'type',[p1 p2 ...]`` of a membership function, in MATLAB's parameter order."""
    if isinstance(mf, Triangular):
        kind, values = "trimf", [mf.a, mf.b, mf.c]
    elif isinstance(mf, Trapezoidal):
        kind, values = "trapmf", [mf.a, mf.b, mf.c, mf.d]
    elif isinstance(mf, Gaussian):
        kind, values = "gaussmf", [sd_of_sigma(mf.sigma), mf.c]
    elif isinstance(mf, GeneralizedBell):
        kind, values = "gbellmf", [mf.a, mf.b, mf.c]
    elif isinstance(mf, Sigmoid):
        kind, values = "sigmf", [mf.a, mf.c]
    else:
        raise InvalidParameterError(f"membership function {type(mf).__name__} has no MATLAB type")
    return f"'{kind}',[{' '.join(map(format_number, values))}]"


def _mfs(var: LinguisticVariable) -> list[str]:
    return [f"'{check_name(t, 'term', identifier=False)}':{_mf(f)}" for t, f in var.terms.items()]


def _system(name: str, kind: str, n_in: int, n_rules: int, methods: tuple[str, ...]) -> list[str]:
    keys = ("AndMethod", "OrMethod", "ImpMethod", "AggMethod", "DefuzzMethod")
    return [
        "[System]",
        f"Name='{check_name(name, 'system name', identifier=False)}'",
        f"Type='{kind}'",
        "Version=2.0",
        f"NumInputs={n_in}",
        "NumOutputs=1",
        f"NumRules={n_rules}",
        *(f"{k}='{v}'" for k, v in zip(keys, methods, strict=True)),
        "",
    ]


def _section(head: str, name: str, universe: tuple[float, float], mfs: list[str]) -> list[str]:
    return [
        head,
        f"Name='{check_name(name, 'variable name', identifier=False)}'",
        f"Range=[{format_number(universe[0])} {format_number(universe[1])}]",
        f"NumMFs={len(mfs)}",
        *(f"MF{k}={text}" for k, text in enumerate(mfs, start=1)),
        "",
    ]


def _mamdani_fis(system: MamdaniSystem, name: str) -> list[str]:
    check_mamdani_exportable(system, "a MATLAB .fis file")
    if system.and_method is TNorm.BOUNDED:
        raise InvalidParameterError("and_method 'bounded' has no MATLAB AndMethod (min, prod)")
    if system.aggregation is TConorm.BOUNDED:
        raise InvalidParameterError(
            "aggregation 'bounded_sum' has no MATLAB AggMethod (max, probor; 'sum' is unbounded)"
        )
    lo, hi = system.output.universe
    if system.defuzzifier is Defuzzifier.MAXIMUM:
        if lo < 0.0 < hi:
            raise InvalidParameterError(
                f"the maximum defuzzifier on the output universe {system.output.universe} "
                "cannot be written: MATLAB's lom/som pick the maximiser largest/smallest in "
                "magnitude, which is the largest value only if the universe does not straddle 0"
            )
        defuzz = "lom" if lo >= 0.0 else "som"
    else:
        defuzz = "centroid"
    if system.resolution != _POINTS:
        warnings.warn(
            f"resolution {system.resolution} is not stored by a .fis file: MATLAB (and this "
            f"reader) sample the output at {_POINTS} points, so the file evaluates on "
            f"{_POINTS} points",
            UserWarning,
            stacklevel=4,
        )
    if system.default is not None and float(system.default) != 0.5 * (lo + hi):
        raise InvalidParameterError(
            f"default {system.default!r} cannot be written: when no rule fires MATLAB returns "
            f"the middle of the output range, {0.5 * (lo + hi)!r}"
        )
    methods = (
        {v: k for k, v in _AND.items()}[system.and_method],
        "max",
        {v: k for k, v in _IMP.items()}[system.implication],
        {v: k for k, v in _AGG.items()}[system.aggregation],
        defuzz,
    )
    lines = _system(name, "mamdani", len(system.inputs), len(system.rules), methods)
    for i, var in enumerate(system.inputs, start=1):
        lines += _section(f"[Input{i}]", var.name, var.universe, _mfs(var))
    out = system.output
    lines += _section("[Output1]", out.name, out.universe, _mfs(out))
    lines.append("[Rules]")
    for rule in system.rules:
        ins = " ".join(
            str(v.labels.index(rule.premise[v.name]) + 1) if v.name in rule.premise else "0"
            for v in system.inputs
        )
        lines.append(
            f"{ins}, {out.labels.index(rule.consequent) + 1} ({format_number(rule.weight)}) : 1"
        )
    return lines


def _fbf_fis(model: FBFRegressor, name: str) -> list[str]:
    inputs, theta, target = fbf_to_grid(model)
    methods = ("prod", "probor", "prod", "sum", "wtaver")
    lines = _system(name, "sugeno", len(inputs), theta.size, methods)
    for i, var in enumerate(inputs, start=1):
        mfs = [
            f"'{t}':'gaussmf',[{format_number(sd)} {format_number(c)}]" for t, c, sd in var.terms
        ]
        lines += _section(f"[Input{i}]", var.name, var.universe, mfs)
    lo, hi = float(theta.min()), float(theta.max())
    mfs = [f"'r{j}':'constant',[{format_number(v)}]" for j, v in enumerate(theta)]
    lines += _section("[Output1]", target, (lo, hi) if lo < hi else (lo - 1, hi + 1), mfs)
    lines.append("[Rules]")
    shape = tuple(len(var.terms) for var in inputs)
    for j in range(theta.size):
        idx = np.unravel_index(j, shape)
        lines.append(f"{' '.join(str(int(k) + 1) for k in idx)}, {j + 1} (1) : 1")
    return lines


def to_fis(obj: MamdaniSystem | FBFRegressor | FuzzyEngine, *, name: str | None = None) -> str:
    """The MATLAB ``.fis`` text of a Mamdani system or a fitted FBF.

    Parameters
    ----------
    obj : MamdaniSystem, FuzzyEngine or FBFRegressor
        A fitted FBF becomes a zero-order Sugeno FIS with ``n_mf ** n_inputs`` rules; a
        :class:`~nimc_toolbox.fuzzy.FuzzyEngine` is written as MATLAB reads it (with a
        warning where its numbers will differ).
    name : str, optional
        ``Name`` of the FIS; default the system's name, ``"mamdani"`` or ``"fbf"``.

    Returns
    -------
    str
        The ``.fis`` text, ending with a newline.

    Raises
    ------
    InvalidParameterError
        For a feature the format or MATLAB cannot express (the message names it).
    """
    if isinstance(obj, FuzzyEngine):
        return engine_to_fis(obj, name)
    if isinstance(obj, MamdaniSystem):
        lines = _mamdani_fis(obj, name or obj.name or "mamdani")
    elif isinstance(obj, FBFRegressor):
        lines = _fbf_fis(obj, name or "fbf")
    else:
        raise InvalidParameterError(
            "to_fis expects a MamdaniSystem, a FuzzyEngine or a fitted FBFRegressor, got "
            f"{type(obj).__name__}"
        )
    return "\n".join(lines) + "\n"


def write_fis(
    obj: MamdaniSystem | FBFRegressor, path: str | os.PathLike[str], *, overwrite: bool = False
) -> Path:
    """Write :func:`to_fis` of ``obj`` to ``path`` atomically (temporary file, then rename).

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
    return write_text_atomic(to_fis(obj), path, overwrite)


# ---------------------------------------------------------------- reading
@dataclass
class _Section:
    name: str
    line: int
    keys: dict[str, tuple[str, int]] = field(default_factory=dict)
    rows: list[tuple[str, int]] = field(default_factory=list)


def _sections(text: str) -> dict[str, _Section]:
    sections: dict[str, _Section] = {}
    current: _Section | None = None
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line[0] in "%#":
            continue
        m = _SECTION.match(line)
        if m:
            name = m.group(1)
            if name in sections:
                raise line_error(n, f"section [{name}] appears twice")
            current = sections[name] = _Section(name, n)
        elif line.startswith("["):
            raise line_error(n, f"unknown section {line!r}")
        elif current is None:
            raise line_error(n, f"{line!r} does not belong to any section")
        elif current.name == "Rules":
            current.rows.append((line, n))
        else:
            key, eq, value = line.partition("=")
            key = key.strip()
            if not eq:
                raise line_error(n, f"expected 'Key=value' in [{current.name}], got {line!r}")
            if key in current.keys:
                raise line_error(n, f"{key} given twice in [{current.name}]")
            current.keys[key] = (value.strip(), n)
    return sections


def _text(value: str) -> str:
    return value[1:-1] if len(value) >= 2 and value[0] == value[-1] == "'" else value


def _int(section: _Section, key: str) -> int:
    value, n = section.keys[key]
    try:
        return int(value)
    except ValueError:
        raise line_error(n, f"{key} must be an integer, got {value!r}") from None


def _float(token: str, n: int, what: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise line_error(n, f"{what}: {token!r} is not a number") from None
    if not math.isfinite(value):
        raise line_error(n, f"{what}: {token!r} is not finite")
    return value


@dataclass
class _Var:
    """An [InputN] or [OutputN] section: terms are (label, type, parameters, line)."""

    name: str
    universe: tuple[float, float]
    terms: list[tuple[str, str, list[float], int]]
    line: int


def _variable(sec: _Section) -> _Var:
    for key, (_, n) in sec.keys.items():
        if key not in ("Name", "Range", "NumMFs") and not re.fullmatch(r"MF\d+", key):
            raise line_error(n, f"key {key!r} is not valid in [{sec.name}]")
    for key in ("Name", "Range", "NumMFs"):
        if key not in sec.keys:
            raise line_error(sec.line, f"[{sec.name}] has no {key}")
    value, n = sec.keys["Range"]
    m = _RANGE.match(value)
    if m is None:
        raise line_error(n, f"Range must be '[low high]', got {value!r}")
    universe = (_float(m.group(1), n, "Range"), _float(m.group(2), n, "Range"))
    count = _int(sec, "NumMFs")
    if count > LIMITS.terms:
        raise line_error(
            sec.keys["NumMFs"][1], over_limit(f"[{sec.name}]", "NumMFs", count, "terms")
        )
    found = sorted(k for k in sec.keys if k.startswith("MF"))
    if found != sorted(f"MF{k}" for k in range(1, count + 1)):
        raise line_error(sec.keys["NumMFs"][1], f"NumMFs={count} but [{sec.name}] defines {found}")
    terms: list[tuple[str, str, list[float], int]] = []
    for k in range(1, count + 1):
        value, n = sec.keys[f"MF{k}"]
        m = _MF.match(value)
        if m is None:
            raise line_error(n, f"expected MF{k}='name':'type',[parameters], got {value!r}")
        label, kind, params = m.group(1), m.group(2), m.group(3).split()
        if kind not in _N_PARAMS:
            raise line_error(
                n, f"unsupported membership function {kind!r}; use {sorted(_N_PARAMS)}"
            )
        if len(params) != _N_PARAMS[kind]:
            raise line_error(n, f"{kind} takes {_N_PARAMS[kind]} parameters, got {len(params)}")
        if any(t[0] == label for t in terms):
            raise line_error(n, f"term {label!r} defined twice in [{sec.name}]")
        terms.append((label, kind, [_float(p, n, f"term {label!r}") for p in params], n))
    return _Var(_text(sec.keys["Name"][0]), universe, terms, sec.line)


def _membership(kind: str, p: list[float], label: str, n: int) -> Any:
    makers = {
        "trimf": lambda: Triangular(p[0], p[1], p[2]),
        "trapmf": lambda: Trapezoidal(p[0], p[1], p[2], p[3]),
        "gaussmf": lambda: Gaussian(p[1], p[0] * SQRT2),
        "gbellmf": lambda: GeneralizedBell(p[0], p[1], p[2]),
        "sigmf": lambda: Sigmoid(p[0], p[1]),
    }
    if kind not in makers:
        raise line_error(n, f"term {label!r}: '{kind}' terms are only for Sugeno outputs")
    try:
        return makers[kind]()
    except InvalidParameterError as exc:
        raise line_error(n, f"term {label!r}: {exc}") from None


@dataclass
class _FisRule:
    """A rule row: a term index per input (None: 0, don't care), output index, weight."""

    terms: list[int | None]
    output: int
    weight: float
    uses_and: bool
    line: int


def _rules(sec: _Section, ins: list[_Var], out: _Var) -> list[_FisRule]:
    if len(sec.rows) > LIMITS.rules:
        raise line_error(
            sec.line, over_limit("[Rules]", "the number of rules", len(sec.rows), "rules")
        )
    rules = []
    for row, n in sec.rows:
        m = _RULE.match(row)
        if m is None:
            raise line_error(n, f"expected a rule 'i1 i2 ..., o (weight) : 1|2', got {row!r}")
        codes = [_float(t, n, "rule") for t in m["ins"].split()]
        outs = [_float(t, n, "rule") for t in m["outs"].split()]
        if len(codes) != len(ins):
            raise line_error(n, f"the rule has {len(codes)} input indices for {len(ins)} inputs")
        if len(outs) != 1:
            raise line_error(
                n, f"the rule has {len(outs)} output indices; only one output is supported"
            )
        for c, var in zip([*codes, *outs], [*ins, out], strict=True):
            if c < 0:
                raise line_error(n, f"negated clause (index {c:g}, NOT) is not supported")
            if c != int(c):
                raise line_error(n, f"hedged clause (index {c:g}) is not supported")
            if c > len(var.terms):
                raise line_error(
                    n, f"index {int(c)} is beyond the {len(var.terms)} terms of {var.name}"
                )
        if outs[0] == 0:
            raise line_error(n, "the rule has no consequent (output index 0)")
        used = [int(c) - 1 if c else None for c in codes]
        n_used = len(used) - used.count(None)
        if n_used == 0:
            raise line_error(n, "the rule has no premise (every input index is 0)")
        if m["conn"] not in ("1", "2"):
            raise line_error(n, f"connection must be 1 (AND) or 2 (OR), got {m['conn']!r}")
        if m["conn"] == "2" and n_used > 1:
            raise line_error(n, "OR rules (connection 2) with several clauses are not supported")
        weight = _float(m["w"].strip(), n, "rule weight")
        rules.append(_FisRule(used, int(outs[0]) - 1, weight, n_used > 1, n))
    return rules


def _method(system: _Section, key: str, table: Any) -> Any:
    value, n = system.keys[key]
    value = _text(value)
    if value not in table:
        raise line_error(n, f"{key} {value!r} is not supported; supported: {sorted(table)}")
    return table[value] if isinstance(table, dict) else value


def from_fis(text: str, *, system: str = "auto") -> MamdaniSystem | FBFRegressor | FuzzyEngine:
    """Read a fuzzy system from ``.fis`` text.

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
        evaluates as MATLAB's evalfis does, for any standard file. ``"auto"``: the toolbox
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
    return read_system(text, system, _toolbox_from_fis, engine_from_fis)


def _toolbox_from_fis(text: str) -> MamdaniSystem | FBFRegressor:
    """Read a fuzzy system from MATLAB ``.fis`` text.

    Parameters
    ----------
    text : str
        The file's text: ``[System]``, ``[Input1]`` ... ``[InputN]``, ``[Output1]``,
        ``[Rules]``; lines starting with ``%`` or ``#`` are comments.

    Returns
    -------
    MamdaniSystem or FBFRegressor
        ``Type='mamdani'`` gives a :class:`MamdaniSystem` with ``resolution=101`` and
        ``default`` the middle of the output range (as MATLAB); ``Type='sugeno'`` with
        constant outputs on a complete grid of equal-width Gaussians gives a fitted
        :class:`FBFRegressor` (``input_range`` set to the file's ranges; ``Q_`` restarts
        at ``I / delta``).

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
    sections = _sections(text)
    last = len(text.splitlines())
    if "System" not in sections:
        raise line_error(last, "missing section [System]")
    system = sections["System"]
    for key, (_, n) in system.keys.items():
        if key not in _SYSTEM_KEYS:
            raise line_error(n, f"key {key!r} is not valid in [System]")
    for key in _REQUIRED:
        if key not in system.keys:
            raise line_error(system.line, f"[System] has no {key}")
    kind = _method(system, "Type", ("mamdani", "sugeno"))
    n_in, n_out = _int(system, "NumInputs"), _int(system, "NumOutputs")
    if n_in > LIMITS.inputs:
        raise line_error(
            system.keys["NumInputs"][1], over_limit("[System]", "NumInputs", n_in, "inputs")
        )
    if n_in < 1:
        raise line_error(system.keys["NumInputs"][1], f"NumInputs={n_in}: a system needs an input")
    if n_out != 1:
        raise line_error(
            system.keys["NumOutputs"][1], f"NumOutputs={n_out}: only one output is read"
        )
    names = [f"Input{i}" for i in range(1, n_in + 1)]
    for name in [*names, "Output1", "Rules"]:
        if name not in sections:
            raise line_error(last, f"missing section [{name}]")
    extra = sorted(set(sections) - {"System", "Rules", "Output1", *names})
    if extra:
        raise line_error(
            sections[extra[0]].line, f"[{extra[0]}] does not match NumInputs/NumOutputs"
        )
    ins, out = [_variable(sections[s]) for s in names], _variable(sections["Output1"])
    rules = _rules(sections["Rules"], ins, out)
    if "NumRules" in system.keys and _int(system, "NumRules") != len(rules):
        raise line_error(
            system.keys["NumRules"][1], f"NumRules disagrees with the {len(rules)} rules"
        )
    if "OrMethod" in system.keys:
        _method(system, "OrMethod", _OR)  # unused (no OR rules) but must be a MATLAB method
    if kind == "sugeno":
        return _fis_fbf(system, ins, out, rules)
    variables = []
    for var in [*ins, out]:
        mfs = {label: _membership(k, p, label, n) for label, k, p, n in var.terms}
        try:
            variables.append(LinguisticVariable(var.name, var.universe, mfs))
        except InvalidParameterError as exc:
            raise line_error(var.line, f"variable {var.name!r}: {exc}") from None
    return _mamdani(system, variables, rules, sections["Rules"].line)


def _mamdani(
    system: _Section, variables: list[LinguisticVariable], rules: list[_FisRule], line: int
) -> MamdaniSystem:
    """The Mamdani system of a parsed FIS (``variables``: inputs, then the output)."""
    *inputs, output = variables
    defuzz = _method(system, "DefuzzMethod", ("centroid", "lom", "som"))
    lo, hi = output.universe
    if defuzz != "centroid" and (lo < 0.0 if defuzz == "lom" else hi > 0.0):
        raise line_error(
            system.keys["DefuzzMethod"][1],
            f"DefuzzMethod {defuzz!r} on [{lo!r} {hi!r}] picks by magnitude, not the largest value",
        )
    built = []
    for r in rules:
        premise = {
            v.name: v.labels[u] for v, u in zip(inputs, r.terms, strict=True) if u is not None
        }
        try:
            built.append(Rule(premise, output.labels[r.output], r.weight))
        except InvalidParameterError as exc:
            raise line_error(r.line, str(exc)) from None
    try:
        return MamdaniSystem(
            inputs,
            output,
            built,
            implication=_method(system, "ImpMethod", _IMP),
            and_method=_method(system, "AndMethod", _AND),
            aggregation=_method(system, "AggMethod", _AGG),
            defuzzifier="centroid" if defuzz == "centroid" else "maximum",
            resolution=_POINTS,
            default=0.5 * (lo + hi),
            name=_text(system.keys["Name"][0]) if "Name" in system.keys else None,
        )
    except InvalidParameterError as exc:
        raise line_error(line, str(exc)) from None


def _fis_fbf(system: _Section, ins: list[_Var], out: _Var, rules: list[_FisRule]) -> FBFRegressor:
    """A zero-order Sugeno FIS that is an FBF grid."""
    defuzz, n = _text(system.keys["DefuzzMethod"][0]), system.keys["DefuzzMethod"][1]
    if defuzz != "wtaver":
        raise line_error(n, f"DefuzzMethod {defuzz!r}: an FBF is a weighted average ('wtaver')")
    inputs = []
    for var in ins:
        for label, kind, p, line in var.terms:
            if kind != "gaussmf" or p[0] <= 0.0:
                raise line_error(
                    line, f"term {label!r}: an FBF has Gaussian input terms with sigma > 0"
                )
        grid = [(label, p[1], p[0]) for label, _, p, _ in var.terms]
        inputs.append(GridInput(var.name, var.universe, grid, var.line))
    for label, kind, _, line in out.terms:
        if kind != "constant":
            raise line_error(line, f"output term {label!r} is {kind!r}: only 'constant' is read")
    if any(r.uses_and for r in rules) and _text(system.keys["AndMethod"][0]) != "prod":
        raise line_error(
            system.keys["AndMethod"][1], "an FBF's premises combine by product ('prod')"
        )
    grid_rules = []
    for r in rules:
        labels = [
            v.terms[u][0] if u is not None else None for v, u in zip(ins, r.terms, strict=True)
        ]
        grid_rules.append(GridRule(labels, out.terms[r.output][2][0], r.weight, r.line))
    return fbf_from_grid(inputs, grid_rules, out.name)


def read_fis(
    path: str | os.PathLike[str], *, system: str = "auto"
) -> MamdaniSystem | FBFRegressor | FuzzyEngine:
    """Read a ``.fis`` file (see :func:`from_fis`).

    Parameters
    ----------
    path : str or path-like
    system : {"auto", "engine", "toolbox"}, default "auto"
        As for :func:`from_fis`.

    Returns
    -------
    MamdaniSystem, FBFRegressor or FuzzyEngine

    Raises
    ------
    FileFormatError
        A file that is not UTF-8 text or is over the size limit (naming the file).
    InvalidParameterError
        As :func:`from_fis`, with the file's name.
    """
    text = read_text_file(path, "a .fis file")
    try:
        return from_fis(text, system=system)
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"{path}: {exc}") from None
