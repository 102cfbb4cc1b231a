"""Interchange with fuzzylite (.fll) and MATLAB's Fuzzy Logic Toolbox (.fis).

Round trips must evaluate identically; the hand-written files in tests/data are checked
against membership/min/max/centroid arithmetic written out here, independently of the
package (and mam21.fll also against fuzzylite's published outputs).
"""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError, NotFittedError
from nimc_toolbox.fuzzy import (
    FBFRegressor,
    FuzzyEngine,
    Gaussian,
    GeneralizedBell,
    LinguisticVariable,
    MamdaniSystem,
    Rule,
    Sigmoid,
    Trapezoidal,
    Triangular,
)
from nimc_toolbox.fuzzy.io._fis import from_fis, read_fis, to_fis, write_fis
from nimc_toolbox.fuzzy.io._fll import from_fll, read_fll, to_fll, write_fll
from nimc_toolbox.fuzzy.io._interchange import check_name

DATA = Path(__file__).resolve().parents[1] / "data"
ATOL = 1e-12  # round trips and hand arithmetic
FORMATS = [(to_fll, from_fll), (to_fis, from_fis)]


# ---------------------------------------------------------------- systems under test
def _system(universe=(0.0, 10.0), **kwargs):
    """Two inputs using every membership class, a don't-care clause and rule weights."""
    e = LinguisticVariable(
        "e",
        (-1.0, 1.0),
        {"N": Trapezoidal(-1, -1, -0.5, 0), "Z": Gaussian(0.0, 0.4), "P": Sigmoid(8.0, 0.4)},
    )
    de = LinguisticVariable(
        "de", (-2.0, 3.0), {"L": GeneralizedBell(1.5, 2.0, -2.0), "H": Triangular(-1, 3, 3)}
    )
    lo, hi = universe
    w = hi - lo
    u = LinguisticVariable(
        "u",
        universe,
        {
            "lo": Trapezoidal(lo, lo, lo + 0.2 * w, lo + 0.5 * w),
            "mid": Triangular(lo + 0.2 * w, lo + 0.5 * w, lo + 0.8 * w),
            "hi": Gaussian(lo + 0.9 * w, 0.2 * w),
        },
    )
    rules = [
        Rule({"e": "N", "de": "L"}, "lo"),
        Rule({"e": "Z"}, "mid", 0.7),
        Rule({"e": "P", "de": "H"}, "hi"),
        Rule({"de": "H"}, "mid", 0.3),
    ]
    return MamdaniSystem([e, de], u, rules, **kwargs)


def _points(system, n=1000, seed=0):
    """``n`` points spread over each universe widened by its span on both sides."""
    rng = np.random.default_rng(seed)
    lo = np.array([v.universe[0] for v in system.inputs])
    hi = np.array([v.universe[1] for v in system.inputs])
    return rng.uniform(lo - (hi - lo), hi + (hi - lo), size=(n, len(lo)))


def _fbf(seed=0, n_in=2, **kwargs):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 2.0, size=(400, n_in)) * np.arange(1, n_in + 1) + 10.0 * np.arange(n_in)
    y = np.sin(3 * X[:, 0]) + np.cos(X[:, -1]) + 0.1 * X.sum(axis=1)
    return FBFRegressor(**kwargs).fit(X, y)


# ---------------------------------------------------------------- round trips
MAMDANI_SETTINGS = [
    dict(implication=imp, and_method=conj, aggregation=agg, defuzzifier=defuzz)
    for defuzz in ("centroid", "maximum")
    for imp in ("mini", "product")
    for conj, agg in (("min", "max"), ("product", "algebraic_sum"), ("bounded", "bounded_sum"))
]


@pytest.mark.parametrize("settings", MAMDANI_SETTINGS)
def test_mamdani_round_trip_fll(settings):
    system = _system(**settings, resolution=157, default=0.25)
    text = to_fll(system)
    assert text.count("lock-range: true") == 2  # the inputs clip, as MamdaniSystem does
    back = from_fll(text)
    X = _points(system)
    np.testing.assert_allclose(back.evaluate(X), system.evaluate(X), rtol=0, atol=ATOL)
    assert back.resolution == 157 and back.default == 0.25
    assert back.rules_text() == system.rules_text()


@pytest.mark.parametrize("universe", [(0.0, 10.0), (-10.0, 0.0)])
@pytest.mark.parametrize("settings", [s for s in MAMDANI_SETTINGS if s["and_method"] != "bounded"])
def test_mamdani_round_trip_fis(settings, universe):
    system = _system(universe, **settings, resolution=101)
    back = from_fis(to_fis(system))
    X = _points(system, seed=1)
    np.testing.assert_allclose(back.evaluate(X), system.evaluate(X), rtol=0, atol=ATOL)
    assert back.resolution == 101
    assert back.default == 0.5 * sum(universe)  # MATLAB's output when no rule fires
    assert back.rules_text() == system.rules_text()


def test_gaussian_width_round_trips_to_one_ulp():
    # the files hold sd = sigma / sqrt(2); sd * sqrt(2) gives sigma back exactly when some
    # double sd does (the writer searches for it), else one ulp away
    out = LinguisticVariable("y", (0, 1), {"B": Triangular(-1, 0.5, 2)})
    exact = 0
    for sigma in np.random.default_rng(2).uniform(0.2, 10.0, 200):
        for to, back in FORMATS:
            var = LinguisticVariable("x", (-1, 1), {"A": Gaussian(0.0, float(sigma))})
            system = MamdaniSystem([var], out, ["IF x is A THEN y is B"], resolution=101)
            got = back(to(system)).inputs[0].terms["A"].sigma
            assert abs(got - sigma) <= math.ulp(sigma)
            exact += got == sigma
    assert exact > 300  # most widths come back bit for bit


FBF_SETTINGS = [
    dict(),
    dict(n_mf=3, domain=(-1.0, 1.0), sigma=0.7, n_in=3),
    dict(n_mf=4, sigma=2.5),
    dict(n_mf=1),
    dict(n_mf=7, domain=(0.0, 3.0), feature_names=["speed", "load"], target_name="torque"),
]


@pytest.mark.parametrize("to, back", FORMATS)
@pytest.mark.parametrize("settings", FBF_SETTINGS)
def test_fbf_round_trip(settings, to, back):
    model = _fbf(**settings)
    loaded = back(to(model))
    assert isinstance(loaded, FBFRegressor)
    lo, hi = model.input_range_[:, 0], model.input_range_[:, 1]
    rng = np.random.default_rng(3)
    inside = rng.uniform(lo, hi, size=(1000, lo.size))
    # far outside too: up to 10 spans, beyond where every Gaussian underflows
    outside = lo + (hi - lo) * rng.uniform(-10.0, 11.0, size=(1000, lo.size))
    for X in (inside, outside):
        np.testing.assert_allclose(loaded.predict(X), model.predict(X), rtol=1e-12, atol=ATOL)
    np.testing.assert_array_equal(loaded.input_range_, model.input_range_)
    assert loaded.feature_names == model.feature_names
    assert loaded.target_name == model.target_name
    assert loaded.rules() == model.rules()
    loaded.partial_fit(inside[:5], model.predict(inside[:5]))  # a usable fitted model


def test_fbf_on_the_default_domain_round_trips_bit_for_bit():
    model = _fbf(n_mf=5)
    X = _points(_system(), seed=4)
    for to, back in FORMATS:
        loaded = back(to(model))
        np.testing.assert_array_equal(loaded.predict(X), model.predict(X))
        assert loaded.get_params() == {**model.get_params(), "input_range": loaded.input_range}


def _sugeno_from_text(text, fmt):
    """Gaussian centres/sds per input, constants and rules read with regexes, not the package."""
    if fmt == "fis":
        sections = re.split(r"^\[(\w+)\]$", text, flags=re.M)[1:]
        parts = dict(zip(sections[::2], sections[1::2], strict=True))
        gauss = [
            [(float(c), float(sd)) for sd, c in re.findall(r"'gaussmf',\[(\S+) (\S+)\]", parts[k])]
            for k in sorted(p for p in parts if p.startswith("Input"))
        ]
        consts = [float(v) for v in re.findall(r"'constant',\[(\S+)\]", parts["Output1"])]
        rules = [
            ([int(i) - 1 for i in ins.split()], int(out) - 1)
            for ins, out in re.findall(r"^([\d ]+), (\d+) \(1\) : 1$", parts["Rules"], flags=re.M)
        ]
        return gauss, consts, rules
    blocks = re.split(r"^(?=InputVariable|OutputVariable|RuleBlock)", text, flags=re.M)
    ins = [b for b in blocks if b.startswith("InputVariable")]
    names = [re.findall(r"term: (\w+) Gaussian", b) for b in ins]
    gauss = [
        [(float(c), float(sd)) for c, sd in re.findall(r"Gaussian (\S+) (\S+)", b)] for b in ins
    ]
    consts = [float(v) for v in re.findall(r"Constant (\S+)", text)]
    rules = []
    for body, out in re.findall(r"rule: if (.+) then \w+ is r(\d+)", text):
        terms = [t for _, t in re.findall(r"(\w+) is (\w+)", body)]
        rules.append(([names[i].index(t) for i, t in enumerate(terms)], int(out)))
    return gauss, consts, rules


def _sugeno(gauss, consts, rules, X):
    """Weighted average of product-of-Gaussians firing (fuzzylite's and MATLAB's arithmetic)."""
    num = np.zeros(len(X))
    den = np.zeros(len(X))
    for idx, out in rules:
        w = np.ones(len(X))
        for i, k in enumerate(idx):
            c, sd = gauss[i][k]
            w *= np.exp(-((X[:, i] - c) ** 2) / (2 * sd * sd))
        num += w * consts[out]
        den += w
    with np.errstate(invalid="ignore"):
        return num / den


@pytest.mark.parametrize("fmt", ["fll", "fis"])
def test_exported_fbf_is_the_sugeno_system_a_foreign_tool_evaluates(fmt):
    model = _fbf(n_mf=4, n_in=2)
    text = to_fll(model) if fmt == "fll" else to_fis(model)
    parsed = _sugeno_from_text(text, fmt)
    assert len(parsed[2]) == model.n_rules_
    lo, hi = model.input_range_[:, 0], model.input_range_[:, 1]
    X = lo + (hi - lo) * np.random.default_rng(5).uniform(-2.0, 3.0, size=(1000, 2))
    np.testing.assert_allclose(_sugeno(*parsed, X), model.predict(X), rtol=1e-9, atol=1e-9)
    # documented difference: far outside, every Gaussian underflows; the FBF keeps the
    # nearest rule, a foreign tool divides 0 by 0
    far = (hi + 1e3 * (hi - lo))[None, :]
    assert np.isnan(_sugeno(*parsed, far)[0])
    assert model.predict(far)[0] == pytest.approx(model.theta_[-1], abs=1e-12)


# ---------------------------------------------------------------- hand-written files
def _bell(x, c, width, slope):
    return 1.0 / (1.0 + abs((x - c) / width) ** (2 * slope))


def _tri(x, a, b, c):
    if x == b:
        return 1.0
    if x < b:
        return 0.0 if x <= a else (x - a) / (b - a)
    return 0.0 if x >= c else (c - x) / (c - b)


def _trap(x, a, b, c, d):
    if b <= x <= c:
        return 1.0
    if x < b:
        return 0.0 if x <= a else (x - a) / (b - a)
    return 0.0 if x >= d else (d - x) / (d - c)


def _centroid(B, lo, hi, n, rule="trapezoid"):
    """Centre of area of B sampled at n points: trapezoidal rule (nimc) or midpoints (fuzzylite)."""
    if rule == "trapezoid":
        ys = [lo + (hi - lo) * i / (n - 1) for i in range(n)]
        ws = [0.5 if i in (0, n - 1) else 1.0 for i in range(n)]
    else:
        ys = [lo + (hi - lo) * (i + 0.5) / n for i in range(n)]
        ws = [1.0] * n
    mu = [B(y) for y in ys]
    return sum(w * m * y for w, m, y in zip(ws, mu, ys, strict=True)) / sum(
        w * m for w, m in zip(ws, mu, strict=True)
    )


def _mam21(angle, velocity, n, rule="trapezoid"):
    small_a, big_a = _bell(angle, -5, 5, 8), _bell(angle, 5, 5, 8)
    small_v, big_v = _bell(velocity, -5, 5, 2), _bell(velocity, 5, 5, 2)
    fire = [min(small_a, small_v), min(small_a, big_v), min(big_a, small_v), min(big_a, big_v)]
    centres = [-5.0, -1.67, 1.67, 5.0]

    def B(y):
        return max(min(f, _bell(y, c, 1.67, 8)) for f, c in zip(fire, centres, strict=True))

    return _centroid(B, -5.0, 5.0, n, rule)


# fuzzylite's published outputs for mam21 (examples/mamdani/matlab/mam21.fld), on its
# 32 x 32 grid -5 + 10 k / 31
MAM21_PUBLISHED = [
    ((0, 0), -3.841910378),
    ((9, 10), -3.155222672),
    ((16, 3), 0.308870563),
    ((24, 30), 3.795896160),
]


def test_mam21_fll_against_hand_arithmetic_and_fuzzylite():
    system = read_fll(DATA / "mam21.fll")
    assert system.resolution == 200
    for (i, j), published in MAM21_PUBLISHED:
        a, v = -5 + 10 * i / 31, -5 + 10 * j / 31
        ours = system.evaluate([[a, v]])[0]
        assert ours == pytest.approx(_mam21(a, v, 200), abs=ATOL)
        # fuzzylite samples 200 midpoints: the same engine, another quadrature ...
        assert _mam21(a, v, 200, "midpoint") == pytest.approx(published, abs=1e-9)
        # ... so our value differs from fuzzylite's by the discretisation error only
        assert abs(ours - published) < 1e-3


def _dimmer(ambient, motion):
    x, m = min(max(ambient, 0.0), 1.0), min(max(motion, 0.0), 10.0)  # inputs are clipped
    dark, medium = _trap(x, 0, 0, 0.25, 0.5), _tri(x, 0.25, 0.5, 0.75)
    bright = 1 / (1 + math.exp(-20 * (x - 0.625)))
    still, moving = math.exp(-(m**2) / (2 * 2.0**2)), _bell(m, 10.0, 4.0, 1.5)
    fired = [  # product conjunction, times the rule weight
        (dark * moving, lambda y: _tri(y, 0.5, 1.0, 1.0)),
        (0.8 * medium, lambda y: _tri(y, 0.25, 0.5, 0.75)),
        (bright, lambda y: _tri(y, 0.0, 0.0, 0.5)),
        (0.5 * still * dark, lambda y: _tri(y, 0.25, 0.5, 0.75)),
    ]

    def B(y):  # product implication, algebraic-sum aggregation
        return 1 - math.prod(1 - w * G(y) for w, G in fired)

    return _centroid(B, 0.0, 1.0, 101)


def test_dimmer_fll_against_hand_arithmetic():
    system = read_fll(DATA / "dimmer.fll")
    assert (system.resolution, system.default) == (101, 0.5)
    text = (DATA / "dimmer.fll").read_text()
    assert from_fll(text.replace("Centroid 101", "Centroid")).resolution == 1000  # fuzzylite's
    points = [(0.1, 7.0), (0.4, 1.0), (0.9, 3.0), (0.3, 9.5), (-0.5, 25.0)]
    got = system.evaluate(points)
    np.testing.assert_allclose(got, [_dimmer(*p) for p in points], rtol=0, atol=ATOL)


def _tipper(service, food, n=101):
    s, f = min(max(service, 0.0), 10.0), min(max(food, 0.0), 10.0)
    poor, good, excellent = (math.exp(-((s - c) ** 2) / (2 * 1.5**2)) for c in (0, 5, 10))
    rancid, delicious = _trap(f, 0, 0, 1, 7), 1 / (1 + math.exp(-2 * (f - 7)))
    fired = [  # AndMethod prod, times the rule weight
        (poor * rancid, lambda y: _trap(y, 0, 0, 5, 12)),
        (good, lambda y: _tri(y, 8, 15, 22)),
        (0.8 * excellent * delicious, lambda y: _bell(y, 25, 5, 3)),
        (0.5 * delicious, lambda y: _bell(y, 25, 5, 3)),
    ]

    def B(y):  # ImpMethod min, AggMethod max
        return max(min(w, G(y)) for w, G in fired)

    return _centroid(B, 0.0, 30.0, n)


def test_tipper_fis_against_hand_arithmetic():
    system = read_fis(DATA / "tipper_covered.fis")
    assert (system.resolution, system.default) == (101, 15.0)
    points = [(2.0, 1.0), (5.0, 5.0), (9.0, 8.5), (7.5, 3.0), (12.0, -1.0)]
    got = system.evaluate(points)
    np.testing.assert_allclose(got, [_tipper(*p) for p in points], rtol=0, atol=ATOL)


def test_matlab_tipper_is_refused_by_the_toolbox_reader_and_read_as_an_engine():
    text = (DATA / "tipper.fis").read_text()
    with pytest.raises(InvalidParameterError, match=r"line 41: OR rules"):
        from_fis(text, system="toolbox")
    and_rules = text.replace(") : 2", ") : 1")
    with pytest.raises(InvalidParameterError, match=r"line 25: variable 'food'.*gap"):
        from_fis(and_rules, system="toolbox")
    engine = from_fis(text)  # auto: what MamdaniSystem cannot hold is a FuzzyEngine
    assert isinstance(engine, FuzzyEngine) and engine.name == "tipper"


def test_sugeno_grid_written_elsewhere_loads_as_fbf():
    text = """[System]
Type='sugeno'
NumInputs=1
NumOutputs=1
AndMethod='prod'
ImpMethod='prod'
AggMethod='sum'
DefuzzMethod='wtaver'
[Input1]
Name='x'
Range=[0 2]
NumMFs=3
MF3='high':'gaussmf',[0.5 2]
MF1='low':'gaussmf',[0.5 0]
MF2='mid':'gaussmf',[0.5 1]
[Output1]
Name='y'
Range=[-1 4]
NumMFs=2
MF1='a':'constant',[-1]
MF2='b':'constant',[4]
[Rules]
2, 2 (1) : 1
1, 1 (1) : 1
3, 1 (1) : 1
"""
    model = from_fis(text)
    assert model.feature_names == ["x"]
    np.testing.assert_array_equal(model.theta_, [-1.0, 4.0, -1.0])
    for x in (-1.0, 0.3, 1.0, 1.7, 3.5):
        w = [math.exp(-((x - c) ** 2) / (2 * 0.25)) for c in (0, 1, 2)]
        expected = (-w[0] + 4 * w[1] - w[2]) / sum(w)
        assert model.predict([[x]])[0] == pytest.approx(expected, abs=ATOL)


# ---------------------------------------------------------------- what cannot be written
@pytest.mark.parametrize("to", [to_fll, to_fis])
@pytest.mark.parametrize(
    "settings, feature",
    [
        (dict(implication="max_min"), "implication 'max_min'"),
        (dict(implication="boolean"), "implication 'boolean'"),
        (dict(implication="arithmetic"), "implication 'arithmetic'"),
        (dict(implication="mini", aggregation="min"), "aggregation by the t-norm 'min'"),
        (dict(defuzzifier="centre_average"), "centre_average defuzzifier"),
    ],
)
def test_unsupported_mamdani_features_raise(to, settings, feature):
    with pytest.raises(InvalidParameterError, match=re.escape(feature)):
        to(_system(resolution=101, **settings))


@pytest.mark.parametrize(
    "system, feature",
    [
        (_system(resolution=101, and_method="bounded"), "and_method 'bounded'"),
        (_system(resolution=101, aggregation="bounded_sum"), "aggregation 'bounded_sum'"),
        (_system((-5.0, 5.0), resolution=101, defuzzifier="maximum"), "maximum defuzzifier"),
        (_system(resolution=101, default=1.0), "default 1.0"),
    ],
)
def test_features_matlab_cannot_express_raise(system, feature):
    with pytest.raises(InvalidParameterError, match=re.escape(feature)):
        to_fis(system)


def test_a_resolution_matlab_does_not_store_is_written_with_a_warning():
    system = _system(resolution=201)
    with pytest.warns(UserWarning, match="resolution 201 is not stored"):
        text = to_fis(system)
    assert isinstance(from_fis(text), MamdaniSystem)  # read back on MATLAB's 101 points


def test_non_ascii_names_go_to_fll_and_back():
    fis = (DATA / "tipper_covered.fis").read_text().replace("'service'", "'Bedienungsqualität'")
    system = from_fis(fis)
    assert isinstance(system, MamdaniSystem)
    assert system.inputs[0].name == "Bedienungsqualität"
    back = from_fll(to_fll(system))
    assert back.inputs[0].name == "Bedienungsqualität"
    X = _points(system, n=20)
    np.testing.assert_allclose(back.evaluate(X), system.evaluate(X), rtol=0, atol=1e-12)
    with pytest.raises(InvalidParameterError, match="not an identifier"):
        check_name("2x", "variable name")
    assert check_name("none", "term name") == "none"  # MATLAB's tanksg names a term so


def test_names_and_objects_that_cannot_be_written():
    out = LinguisticVariable("y", (0, 1), {"B": Triangular(-1, 0.5, 2)})
    spaced = LinguisticVariable("x rate", (-1, 1), {"A": Triangular(-2, 0, 2)})
    system = MamdaniSystem([spaced], out, [Rule({"x rate": "A"}, "B")], resolution=101)
    with pytest.raises(InvalidParameterError, match=r"'x rate' is not an identifier"):
        to_fll(system)
    assert from_fis(to_fis(system)).inputs[0].name == "x rate"  # MATLAB quotes names
    quoted = LinguisticVariable("x'", (-1, 1), {"A": Triangular(-2, 0, 2)})
    system = MamdaniSystem([quoted], out, [Rule({"x'": "A"}, "B")], resolution=101)
    with pytest.raises(InvalidParameterError, match="cannot be written"):
        to_fis(system)
    for to in (to_fll, to_fis):
        with pytest.raises(NotFittedError):
            to(FBFRegressor())
        with pytest.raises(InvalidParameterError, match="expects a MamdaniSystem"):
            to(object())


# ---------------------------------------------------------------- malformed files
FLL = (DATA / "dimmer.fll").read_text()
FIS = (DATA / "tipper_covered.fis").read_text()


def _line_of(text, fragment):
    return next(n for n, line in enumerate(text.splitlines(), 1) if fragment in line)


FLL_CASES = [
    (FLL[FLL.index("RuleBlock: dimmer") :], "", "missing section: the file has no RuleBlock"),
    (
        "MEDIUM Triangle 0.250 0.500 0.750\n  term: BRIGHT",
        "MEDIUM Ramp 0.25 0.75\n  term: BRIGHT",
        "unsupported term class 'Ramp'",
    ),
    ("MEDIUM Triangle 0.250 0.500 0.750", "MEDIUM Triangle 0.250 0.500", "Triangle takes 3"),
    ("STILL Gaussian 0.0 2.0", "STILL Gaussian 0.0 2.0 0.5", "height 0.5"),
    ("lock-previous: false", "lock-previous: maybe", "must be true or false"),
    ("default: 0.5", "default 0.5", "expected 'key: value'"),
    ("default: 0.5", "defaults: 0.5", "key 'defaults' is not valid"),
    ("is MEDIUM with 0.8", "is very MEDIUM with 0.8", "hedge 'very'"),
    (
        "Ambient is DARK and Motion is MOVING",
        "Ambient is DARK or Motion is MOVING",
        "disjunction ('or')",
    ),
    ("then Power is LOW", "then Power is LOW and Power is HIGH", "several consequents"),
    ("Ambient is BRIGHT then", "(Ambient is BRIGHT) then", "parentheses"),
    ("Ambient is BRIGHT then", "Ambient is DIM then", "unknown clause Ambient is DIM"),
    ("activation: General", "activation: Highest", "activation 'Highest'"),
    ("Centroid 101", "Bisector 101", "defuzzifier 'Bisector 101'"),
    ("implication: AlgebraicProduct", "implication: BoundedDifference", "implication 'Bo"),
    ("aggregation: AlgebraicSum", "aggregation: EinsteinSum", "aggregation 'EinsteinSum'"),
    ("lock-previous: false", "lock-previous: true", "lock-previous: true"),
    (
        "  enabled: true\n  range: 0.000 1.000\n  lock-range: true",
        "  enabled: false\n  range: 0.000 1.000\n  lock-range: true",
        "disabled",
    ),
    ("range: 0 10 ", "range: 0 ten ", "range: 'ten' is not a number"),
    ("Centroid 101", "Centroid 2", "resolution must be an integer >= 3"),
    ("defuzzifier: Centroid 101", "defuzzifier:", "defuzzifier '' is not supported"),
]


@pytest.mark.parametrize("old, new, message", FLL_CASES)
def test_malformed_fll_raises_with_the_line(old, new, message):
    assert old in FLL
    text = FLL.replace(old, new, 1)
    with pytest.raises(InvalidParameterError, match=r"^line \d+: .*" + re.escape(message)):
        from_fll(text, system="toolbox")


@pytest.mark.parametrize("fmt", ["fll", "fis"])
def test_every_case_loads_as_an_engine_or_raises_with_one_line_prefix(fmt):
    base, cases, read = (FLL, FLL_CASES, from_fll) if fmt == "fll" else (FIS, FIS_CASES, from_fis)
    loaded = 0
    for old, new, _ in cases:
        try:
            result = read(base.replace(old, new, 1))
        except InvalidParameterError as exc:
            assert re.match(r"^line \d+: ", str(exc)) and str(exc).count("line ") == 1, exc
        else:
            assert isinstance(result, FuzzyEngine)
            loaded += 1
    assert loaded >= 8  # the features the toolbox reader refuses (or, hedges, ...) now load


def test_fll_error_line_numbers_point_at_the_line():
    text = FLL.replace("MEDIUM Triangle 0.250 0.500 0.750", "MEDIUM Triangle 0.250 0.500", 1)
    n = _line_of(text, "MEDIUM Triangle 0.250 0.500")
    with pytest.raises(InvalidParameterError, match=rf"^line {n}: Triangle takes 3"):
        from_fll(text, system="toolbox")
    text = FLL + "OutputVariable: Second\n  range: 0 1\n"
    n = _line_of(text, "OutputVariable: Second")
    with pytest.raises(InvalidParameterError, match=rf"^line {n}: a second OutputVariable"):
        from_fll(text, system="toolbox")


FIS_CASES = [
    ("[Rules]", "[Ruled]", "unknown section '[Ruled]'"),
    ("[Input2]", "[Input9]", "missing section [Input2]"),
    (
        "MF2='delicious':'sigmf',[2 7]",
        "MF2='delicious':'pimf',[1 2 3 4]",
        "unsupported membership function 'pimf'",
    ),
    ("'trimf',[8 15 22]", "'trimf',[8 15]", "trimf takes 3 parameters, got 2"),
    ("NumMFs = 2", "NumMFs = 3", "NumMFs=3 but [Input2]"),
    ("2 0, 2 (1) : 1", "2 -1, 2 (1) : 1", "negated clause"),
    ("2 0, 2 (1) : 1", "2 1.2, 2 (1) : 1", "hedged clause"),
    ("1 1, 1 (1) : 1", "1 1, 1 (1) : 2", "OR rules (connection 2) with several clauses"),
    ("2 0, 2 (1) : 1", "2 0, 2 : 1", "expected a rule"),
    ("2 0, 2 (1) : 1", "0 0, 2 (1) : 1", "no premise"),
    ("2 0, 2 (1) : 1", "2 0, 4 (1) : 1", "index 4 is beyond the 3 terms of tip"),
    ("AggMethod = 'max'", "AggMethod = 'sum'", "AggMethod 'sum' is not supported"),
    ("DefuzzMethod = 'centroid'", "DefuzzMethod = 'bisector'", "DefuzzMethod 'bisector'"),
    ("Type = 'mamdani'", "Type = 'tsukamoto'", "Type 'tsukamoto'"),
    ("NumOutputs = 1", "NumOutputs = 2", "only one output"),
    ("NumInputs = 2", "NumInputs = 0", "NumInputs=0"),
    ("NumRules = 4", "NumRules = 5", "NumRules disagrees"),
    ("Version = 2.0", "Colour = 'blue'", "key 'Colour' is not valid in [System]"),
    ("Range = [0 10]\nNumMFs = 3", "Range = 0 10\nNumMFs = 3", "Range must be '[low high]'"),
    ("[System]", "Name = 'orphan'\n[System]", "does not belong to any section"),
]


@pytest.mark.parametrize("old, new, message", FIS_CASES)
def test_malformed_fis_raises_with_the_line(old, new, message):
    assert old in FIS
    text = FIS.replace(old, new, 1)
    with pytest.raises(InvalidParameterError, match=r"^line \d+: .*" + re.escape(message)):
        from_fis(text, system="toolbox")


def test_fis_error_line_numbers_point_at_the_line():
    text = FIS.replace("2 0, 2 (1) : 1", "2 -1, 2 (1) : 1")
    n = _line_of(text, "2 -1, 2 (1) : 1")
    with pytest.raises(InvalidParameterError, match=rf"^line {n}: negated clause"):
        from_fis(text, system="toolbox")


def test_sugeno_files_that_are_not_an_fbf_raise():
    text = to_fis(_fbf(n_mf=3))
    odd = re.sub(r"'gaussmf',\[(\S+) (\S+)\]", lambda m: f"'gaussmf',[{m[1]} 0.5]", text, count=1)
    with pytest.raises(InvalidParameterError, match="not evenly spaced"):
        from_fis(odd, system="toolbox")
    with pytest.raises(InvalidParameterError, match="complete grid"):
        from_fis(
            system="toolbox",
            text=text.replace("NumRules=9", "NumRules=8").replace("\n3 3, 9 (1) : 1", ""),
        )
    with pytest.raises(InvalidParameterError, match="FBF rules have no weights"):
        from_fis(system="toolbox", text=text.replace("3 3, 9 (1) : 1", "3 3, 9 (0.5) : 1"))
    fll = to_fll(_fbf(n_mf=3))
    with pytest.raises(InvalidParameterError, match="only Constant"):
        from_fll(
            system="toolbox", text=fll.replace("term: r0 Constant", "term: r0 Gaussian 1.0", 1)
        )
    with pytest.raises(InvalidParameterError, match="unsupported term class 'Linear'"):
        from_fll(system="toolbox", text=fll.replace("term: r0 Constant", "term: r0 Linear 1.0", 1))
    with pytest.raises(InvalidParameterError, match="does not clip"):
        from_fll(system="toolbox", text=fll.replace("lock-range: false", "lock-range: true", 1))


# ---------------------------------------------------------------- files on disk
@pytest.mark.parametrize(
    "write, read, suffix", [(write_fll, read_fll, ".fll"), (write_fis, read_fis, ".fis")]
)
def test_writers_are_atomic_and_refuse_to_overwrite(tmp_path, write, read, suffix):
    system = _system(resolution=101)
    path = tmp_path / f"system{suffix}"
    assert write(system, path) == path
    X = _points(system, n=50)
    np.testing.assert_allclose(read(path).evaluate(X), system.evaluate(X), rtol=0, atol=ATOL)
    with pytest.raises(InvalidParameterError, match=r"path .*system.* exists"):
        write(_fbf(), path)
    assert isinstance(read(path), MamdaniSystem)  # untouched
    write(_fbf(), path, overwrite=True)
    assert isinstance(read(path), FBFRegressor)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # no temporary left
    path.write_text("[Rules]\n" if suffix == ".fis" else "Engine: x\n")
    with pytest.raises(InvalidParameterError, match=r"system\.f(ll|is): line \d+: missing section"):
        read(path)
