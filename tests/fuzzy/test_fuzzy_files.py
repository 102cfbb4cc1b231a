"""Real fuzzy files (fuzzylite's examples, MATLAB's originals) against pyfuzzylite's outputs.

``tests/data/fuzzy_files/reference.json`` holds pyfuzzylite 8's outputs (the MATLAB way
for ``.fis``) at 42 points of each file; see the folder's README.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.fuzzy import FuzzyEngine, MamdaniSystem, ShapeTerm, SugenoSystem
from nimc_toolbox.fuzzy.io import from_fis, from_fll

DATA = Path(__file__).resolve().parents[1] / "data" / "fuzzy_files"
REFERENCE = json.loads((DATA / "reference.json").read_text())


def _read(name: str, system: str = "engine"):
    read = from_fll if name.endswith(".fll") else from_fis
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read((DATA / name).read_text(encoding="utf-8"), system=system)


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_example_files_agree_with_pyfuzzylite(name):
    ref = REFERENCE[name]
    engine = _read(name)
    assert isinstance(engine, FuzzyEngine)
    X = np.array(ref["inputs"])
    want = np.array([[math.nan if v is None else v for v in row] for row in ref["outputs"]])
    got = engine.evaluate(X)
    assert got.shape == want.shape
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))  # nothing fires: NaN alike
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6, equal_nan=True)


def test_the_sample_covers_the_features():
    """The committed sample exercises what issue 29 lists (guards against a thin sample)."""
    engines = {n: _read(n) for n in REFERENCE}
    defuzz = {o.defuzzifier for e in engines.values() for o in e.outputs}
    assert {"Centroid", "MeanOfMaximum", "WeightedAverage"} <= defuzz
    assert any(isinstance(e, SugenoSystem) for e in engines.values())
    assert any(len(e.outputs) > 1 for e in engines.values())
    assert any(e.semantics == "matlab" for e in engines.values())
    texts = " ".join(r.text for e in engines.values() for r in e.rules)
    assert " or " in texts or ": 2" in texts  # OR rules
    assert any(
        " very " in r.text or " extremely " in r.text for e in engines.values() for r in e.rules
    )


def test_matlab_tipper_loads_and_keeps_its_name():
    e = _read("mamdani/matlab/tipper.fis", "auto")  # OR rules with several clauses
    assert isinstance(e, FuzzyEngine) and e.name == "tipper"
    f = _read("mamdani/matlab/tipper.fll", "auto")  # a gap in the universe
    assert isinstance(f, FuzzyEngine) and f.name == "tipper"


def test_auto_keeps_the_toolbox_types_where_they_fit():
    text = (Path(__file__).resolve().parents[1] / "data" / "mam21.fll").read_text()
    assert isinstance(from_fll(text), MamdaniSystem)
    assert isinstance(from_fll(text, system="engine"), FuzzyEngine)
    with pytest.raises(InvalidParameterError, match="system must be"):
        from_fll(text, system="fuzzylite")


def test_nothing_fires_gives_the_default_or_nan_as_the_engines_do():
    fll = """Engine: gap
InputVariable: x
  range: 0 10
  term: low Triangle 0 1 2
  term: high Triangle 8 9 10
OutputVariable: y
  range: 0 1
  aggregation: Maximum
  defuzzifier: Centroid 100
  default: nan
  term: a Triangle 0 0.2 0.4
  term: b Triangle 0.6 0.8 1
RuleBlock: r
  implication: Minimum
  rule: if x is low then y is a
  rule: if x is high then y is b
"""
    e = from_fll(fll)
    y = e.evaluate([[1.0], [5.0], [9.0]])[:, 0]
    assert np.isnan(y[1]) and abs(y[0] - 0.2) < 1e-9 and abs(y[2] - 0.8) < 1e-9
    e7 = from_fll(fll.replace("default: nan", "default: 0.5"))
    assert e7.evaluate([[5.0]])[0, 0] == 0.5


def test_matlab_shapes_by_hand():
    assert ShapeTerm.from_matlab("zmf", [1.0, 3.0])(2.0) == pytest.approx(0.5)
    assert ShapeTerm.from_matlab("zmf", [1.0, 3.0])(1.5) == pytest.approx(1 - 2 * 0.25**2)
    assert ShapeTerm.from_matlab("smf", [1.0, 3.0])(2.5) == pytest.approx(1 - 2 * 0.25**2)
    assert ShapeTerm.from_matlab("pimf", [0, 1, 2, 3])(1.5) == pytest.approx(1.0)
    g = ShapeTerm.from_matlab("gaussmf", [2.0, 1.0])  # [sigma c]
    assert g(3.0) == pytest.approx(math.exp(-0.5))
    g2 = ShapeTerm.from_matlab("gauss2mf", [1.0, 0.0, 2.0, 4.0])  # flat between the centres
    assert g2(2.0) == 1.0 and g2(-1.0) == pytest.approx(math.exp(-0.5))
    b = ShapeTerm.from_matlab("gbellmf", [2.0, 3.0, 1.0])  # [a b c]
    assert b(3.0) == pytest.approx(0.5)
    d = ShapeTerm.from_matlab("dsigmf", [5.0, 2.0, 5.0, 7.0])
    assert d(4.5) == pytest.approx(1 / (1 + math.exp(-12.5)) - 1 / (1 + math.exp(12.5)))
    p = ShapeTerm.from_matlab("psigmf", [2.0, 3.0, -5.0, 8.0])
    assert p(3.0) == pytest.approx(0.5 / (1 + math.exp(-25.0)))
    assert ShapeTerm.from_matlab("trimf", [0, 1, 2])(1.0) == 1.0
    # old MATLAB files pad parameters with zeros
    assert ShapeTerm.from_matlab("gbellmf", [2.0, 3.0, 1.0, 0.0]) == b


def test_error_texts_have_one_line_prefix_and_the_right_kind():
    bad = "Engine: e\nInputVariable: x\n  range: 0 1\n  term: a Trapezoid 0 1\n"
    with pytest.raises(InvalidParameterError) as info:
        from_fll(bad, system="engine")
    message = str(info.value)
    assert message.startswith("line 4: ") and message.count("line ") == 1
    assert "Trapezoid" in message and "Gaussian" not in message
    with pytest.raises(InvalidParameterError) as info:
        from_fll(bad)  # auto: the toolbox reader's error gives way to the engine's
    assert str(info.value).count("line ") == 1


def test_non_ascii_names_are_read():
    fll = (
        (DATA / "mamdani" / "SimpleDimmer.fll")
        .read_text()
        .replace("Ambient", "Umgebungshélligkeit")
    )
    e = from_fll(fll, system="engine")
    assert e.inputs[0].name == "Umgebungshélligkeit"


FIS_GAP = """[System]
Name='gap'
Type='mamdani'
NumInputs=1
NumOutputs=1
NumRules=2
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='sum'
DefuzzMethod='centroid'

[Input1]
Name='x'
Range=[0 10]
NumMFs=2
MF1='low':'trimf',[0 1 2]
MF2='high':'trimf',[8 9 10]

[Output1]
Name='y'
Range=[0 1]
NumMFs=2
MF1='a':'trimf',[0 0.2 0.4]
MF2='b':'trimf',[0.6 0.8 1]

[Rules]
1 , 1 (1) : 1
-1 , 2 (0.5) : 1
"""


def test_fis_gap_not_and_sum_as_matlab():
    e = from_fis(FIS_GAP)
    assert isinstance(e, FuzzyEngine) and e.semantics == "matlab"
    # x = 1: rule 1 fires fully, rule 2 (NOT low, weight 0.5) not at all
    assert e.evaluate([[1.0]])[0, 0] == pytest.approx(0.2, abs=1e-12)
    # x = 5: only NOT low fires (degree 0.5 after the weight): the centroid of b cut at 0.5
    assert e.evaluate([[5.0]])[0, 0] == pytest.approx(0.8, abs=1e-12)
    x = e.grid(e.outputs[0])
    assert x.size == 101 and x[0] == 0.0 and x[-1] == 1.0
    no_fire = from_fis(FIS_GAP.replace("-1 , 2 (0.5) : 1", "2 , 2 (0.5) : 1"))
    assert no_fire.evaluate([[5.0]])[0, 0] == 0.5  # MATLAB: the middle of the output range


def test_wrapped_line_errors_keep_one_prefix_and_the_inner_line():
    from nimc_toolbox.fuzzy.io._interchange import line_error

    assert str(line_error(25, "variable 'x': line 11: bad")) == "line 11: variable 'x': bad"
    assert str(line_error(3, "plain")) == "line 3: plain"


def test_toolbox_sugeno_reader_names_the_term_kind_it_got():
    from nimc_toolbox.fuzzy import FBFRegressor
    from nimc_toolbox.fuzzy.io import to_fll

    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (60, 1))
    fll = to_fll(FBFRegressor(n_mf=3).fit(X, X[:, 0] ** 2))
    first = next(line for line in fll.splitlines() if "Gaussian" in line)
    label = first.split()[1]
    text = fll.replace(first, f"  term: {label} Trapezoid -1 -0.5 0.5 1", 1)
    with pytest.raises(InvalidParameterError, match="is a Trapezoid") as info:
        from_fll(text, system="toolbox")
    assert "Gaussian with sd" not in str(info.value)
    assert isinstance(from_fll(text), SugenoSystem)  # auto: any input terms in a Sugeno system


def test_system_names_are_kept_both_ways():
    mam21 = (Path(__file__).resolve().parents[1] / "data" / "mam21.fll").read_text()
    system = from_fll(mam21.replace("Engine: mam21", "Engine: mein Regler"))
    assert isinstance(system, MamdaniSystem) and system.name == "mein Regler"
    from nimc_toolbox.fuzzy.io import to_fis, to_fll

    assert "Engine: mein Regler" in to_fll(system)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fis = to_fis(system)
    assert "Name='mein Regler'" in fis
    assert from_fis(fis).name == "mein Regler"


@pytest.mark.parametrize("name", sorted(n for n in REFERENCE if n.endswith(".fll")))
def test_engines_round_trip_through_fll_bit_for_bit(name):
    from nimc_toolbox.fuzzy.io import to_fll

    engine = _read(name)
    back = from_fll(to_fll(engine), system="engine")
    assert type(back) is type(engine) and back.name == engine.name
    X = np.array(REFERENCE[name]["inputs"])
    np.testing.assert_array_equal(back.evaluate(X), engine.evaluate(X))


def test_a_matlab_engine_written_to_fll_warns():
    from nimc_toolbox.fuzzy.io import to_fll

    with pytest.warns(UserWarning, match="MATLAB semantics"):
        to_fll(_read("mamdani/matlab/tipper.fis"))


PAREN = """Engine: paren
InputVariable: x
  range: 0 1
  term: lo Ramp 1 0
  term: hi Ramp 0 1
OutputVariable: y
  range: 0 1
  aggregation: Maximum
  defuzzifier: WeightedAverage TakagiSugeno
  default: nan
  term: a Constant 0.25
  term: b Constant 0.75
RuleBlock: r
  conjunction: Minimum
  disjunction: Maximum
  activation: General
  rule: if (x is lo or x is hi) and x is very lo then y is a
  rule: if x is lo or x is hi and x is very lo then y is b
"""


def test_parentheses_and_precedence_as_fuzzylite_and_written_back():
    from nimc_toolbox.fuzzy.io import to_fll

    e = from_fll(PAREN)
    lo, hi = 0.2, 0.8  # at x = 0.8: lo = 0.2, hi = 0.8, very lo = 0.04
    deg = e.firing([[0.8]])[0]
    assert deg[0] == pytest.approx(min(max(lo, hi), lo**2))  # (lo or hi) and very lo
    assert deg[1] == pytest.approx(max(lo, min(hi, lo**2)))  # and binds tighter than or
    back = from_fll(to_fll(e))
    X = np.linspace(0, 1, 11)[:, None]
    np.testing.assert_array_equal(back.firing(X), e.firing(X))


@pytest.mark.parametrize("name", sorted(n for n in REFERENCE if n.endswith(".fis")))
def test_fis_engines_round_trip_through_fis(name):
    from nimc_toolbox.fuzzy.io import to_fis

    engine = _read(name)
    back = from_fis(to_fis(engine), system="engine")
    assert type(back) is type(engine) and back.name == engine.name
    X = np.array(REFERENCE[name]["inputs"])
    np.testing.assert_array_equal(back.evaluate(X), engine.evaluate(X))


def test_fis_writer_refuses_what_fis_cannot_say():
    from nimc_toolbox.fuzzy.io import to_fis

    with pytest.raises(InvalidParameterError, match="all AND or all OR"), pytest.warns(UserWarning):
        to_fis(from_fll(PAREN))


def test_engine_bad_input_raises_typed_errors():
    from nimc_toolbox.exceptions import NonFiniteError, ShapeError
    from nimc_toolbox.fuzzy import EngineOutput, EngineVariable, RuleBlock

    e = _read("mamdani/SimpleDimmer.fll")
    with pytest.raises(NonFiniteError, match="finite"):
        e.evaluate([[math.nan]])
    with pytest.raises(ShapeError, match=r"one column per input"):
        e.evaluate(np.zeros((3, 2)))
    X = np.array([[0.3]])
    e.evaluate(X)
    assert X[0, 0] == 0.3  # never mutates what it is given
    var = EngineVariable("x", (0.0, 1.0), {"a": ShapeTerm("Triangle", (0, 0.5, 1))})
    out = EngineOutput("y", (0.0, 1.0), {"b": ShapeTerm("Constant", (1.0,))}, "WeightedAverage")
    with pytest.raises(InvalidParameterError, match=r"inputs\[0\] must be an EngineVariable"):
        FuzzyEngine(["x"], [out], [RuleBlock(())])
    with pytest.raises(InvalidParameterError, match="defuzzifier 'Middle'"):
        EngineOutput("y", (0.0, 1.0), {}, "Middle")
    assert isinstance(SugenoSystem([var], [out], [RuleBlock(())]), SugenoSystem)
