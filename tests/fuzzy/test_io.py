"""Saving and loading FBFRegressor: versioned, atomic, no pickle, typed errors on bad files."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from nimc_toolbox import _files, fuzzy
from nimc_toolbox._files import read_npz, read_npz_header, write_npz
from nimc_toolbox.exceptions import FileFormatError, InvalidParameterError, NotFittedError
from nimc_toolbox.fuzzy import (
    FBFRegressor,
    Gaussian,
    LinguisticVariable,
    MamdaniSystem,
    Trapezoidal,
    Triangular,
    io,
)
from nimc_toolbox.fuzzy.io import _fis as fis
from nimc_toolbox.fuzzy.io import _fll as fll

DATA = Path(__file__).parent / "data"
XT = np.array([[-1.5, 0.3], [0.0, 0.0], [0.7, -1.9], [3.0, 5.0]])


def model(seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform([-1, -2], [1, 2], size=(60, 2))
    m = FBFRegressor(n_mf=3, forgetting=0.99, feature_names=["e", "de"])
    return m.fit(X, np.sin(X[:, 0]) + X[:, 1]).partial_fit(X[:5], X[:5, 0])


def assert_same(a, b):
    for name in ("theta_", "Q_", "input_range_", "scale_", "offset_", "centres_"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for name in ("rank_", "n_updates_", "n_windup_", "n_rules_", "sigma_"):
        assert getattr(a, name) == getattr(b, name)
    for name in ("cond_", "fit_residual_rms_"):
        x, y = getattr(a, name), getattr(b, name)
        assert x == y or (math.isnan(x) and math.isnan(y))
    X = XT[:, : a.n_features_in_]
    np.testing.assert_array_equal(a.predict(X), b.predict(X))


def test_module_api():
    assert io.__all__ == [
        "FBF_KIND",
        "FBF_VERSION",
        "from_fis",
        "from_fll",
        "load_fbf",
        "load_mamdani",
        "read_fis",
        "read_fll",
        "save_fbf",
        "save_mamdani",
        "to_fis",
        "to_fll",
        "write_fis",
        "write_fll",
    ]
    assert (io.FBF_KIND, io.FBF_VERSION) == ("FBFRegressor", 2)


def test_version_2_round_trip_keeps_inf_and_nan_statistics(tmp_path):
    m = model()
    path = m.save(tmp_path / "m")
    header = read_npz_header(path)
    assert (header["kind"], header["version"]) == ("FBFRegressor", 2)
    assert_same(FBFRegressor.load(path), m)
    rls = FBFRegressor(n_mf=3, input_range=[[-1, 1]], delta=1e-3)
    rls.partial_fit(np.array([[0.1], [0.5]]), [1.0, 2.0])  # cond_ = inf, residual nan
    back = FBFRegressor.load(rls.save(tmp_path / "rls.npz"))
    assert back.cond_ == math.inf and math.isnan(back.fit_residual_rms_)
    assert_same(back, rls)
    assert io.load_fbf(path).get_params() == {**m.get_params(), "domain": (-6.0, 6.0)}


@pytest.mark.parametrize(
    ("name", "want", "stats"),
    [
        # written by FBFRegressor.save before this module existed (format 1), with the
        # predictions at XT that model gave
        (
            "fbf_v1_fitted.npz",
            [-0.953268929107063, 0.0010059566878507509, -0.284946333187825, 1.9583602251126846],
            (9, 3491.920179416602, 0.016231683996995986, 5),
        ),
        (
            "fbf_v1_rls.npz",
            [-1.88208100523533, 0.12776733602988796, 0.10596755116617122, -0.5118365461639948],
            (0, math.inf, math.nan, 4),
        ),
    ],
)
def test_version_1_files_of_the_old_save_still_load(name, want, stats):
    with np.load(DATA / name, allow_pickle=False) as data:  # it is the old layout
        assert sorted(data.files) == ["Q_", "input_range_", "meta", "theta_"]
        assert json.loads(str(data["meta"]))["format"] == "nimc_toolbox.FBFRegressor/1"
    m = FBFRegressor.load(DATA / name)
    X = XT[:, : m.n_features_in_]
    np.testing.assert_allclose(m.predict(X), want, rtol=1e-13, atol=1e-15)
    rank, cond, resid, n_updates = stats
    assert (m.rank_, m.n_updates_) == (rank, n_updates)
    assert m.cond_ == pytest.approx(cond, rel=1e-15)
    assert m.fit_residual_rms_ == pytest.approx(resid, rel=1e-15, nan_ok=True)


def test_a_version_1_file_resaves_as_version_2(tmp_path):
    old = FBFRegressor.load(DATA / "fbf_v1_fitted.npz")
    new = FBFRegressor.load(old.save(tmp_path / "again.npz"))
    assert read_npz_header(tmp_path / "again.npz")["version"] == 2
    assert_same(new, old)


def test_save_refuses_an_existing_file_unless_overwrite(tmp_path):
    a, b = model(0), model(1)
    path = a.save(tmp_path / "m.npz")
    with pytest.raises(InvalidParameterError, match=r"m\.npz' already exists; pass overwrite"):
        b.save(path)
    assert_same(FBFRegressor.load(path), a)
    b.save(path, overwrite=True)
    assert_same(FBFRegressor.load(path), b)
    with pytest.raises(InvalidParameterError, match="overwrite must be True or False"):
        b.save(path, overwrite=1)
    with pytest.raises(InvalidParameterError, match="does not exist"):
        b.save(tmp_path / "no" / "m.npz")


def test_a_save_that_fails_half_way_leaves_the_old_file(tmp_path, monkeypatch):
    a = model(0)
    path = a.save(tmp_path / "m.npz")

    def interrupted(fh, **arrays):
        fh.write(b"PK\x03\x04 partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(_files.np, "savez", interrupted)
    with pytest.raises(KeyboardInterrupt):
        model(1).save(path, overwrite=True)
    monkeypatch.undo()
    assert_same(FBFRegressor.load(path), a)
    assert [p.name for p in tmp_path.iterdir()] == ["m.npz"]


def test_save_needs_a_fitted_model_whose_params_still_describe_it(tmp_path):
    with pytest.raises(NotFittedError, match="before save"):
        FBFRegressor().save(tmp_path / "m.npz")
    m = model()
    m.set_params(n_mf=4)
    with pytest.raises(InvalidParameterError, match="changed after fitting"):
        m.save(tmp_path / "m.npz")
    assert not (tmp_path / "m.npz").exists()


def rewrite(path, **changes):
    """Rewrite a version-2 file with some arrays replaced."""
    meta, arrays = read_npz(path, "FBFRegressor", max_version=2)
    arrays.update(changes)
    write_npz(path, "FBFRegressor", 2, meta, arrays, overwrite=True)


@pytest.mark.parametrize(
    ("name", "index", "value"),
    [("theta_", (4,), np.nan), ("Q_", (2, 7), np.inf), ("input_range_", (1, 0), -np.inf)],
)
def test_non_finite_state_is_refused_naming_the_file(tmp_path, name, index, value):
    m = model()
    path = m.save(tmp_path / "m.npz")
    arr = getattr(m, name).copy()
    arr[index] = value
    rewrite(path, **{name: arr})
    with pytest.raises(FileFormatError, match=rf"m\.npz': {name} holds .* at index"):
        FBFRegressor.load(path)


def test_a_version_1_file_with_nan_is_refused(tmp_path):
    with np.load(DATA / "fbf_v1_fitted.npz", allow_pickle=False) as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    arrays["theta_"][2] = np.nan
    np.savez(tmp_path / "old.npz", **arrays)
    with pytest.raises(FileFormatError, match=r"old\.npz': theta_ holds nan at index \(2,\)"):
        FBFRegressor.load(tmp_path / "old.npz")


def test_foreign_and_damaged_files_say_what_they_are(tmp_path):
    m = model()
    good = m.save(tmp_path / "good.npz")
    cases = {}
    (tmp_path / "text.npz").write_text("theta = 1, 2, 3\n")
    cases["text.npz"] = r"is not an \.npz archive"
    np.savez(tmp_path / "plain.npz", theta_=m.theta_)
    cases["plain.npz"] = "not a nimc_toolbox file"
    np.savez(tmp_path / "pickled.npz", theta_=np.array([object()]))
    cases["pickled.npz"] = "pickled Python objects"
    write_npz(tmp_path / "kind.npz", "SimResult", 1, {}, {})
    cases["kind.npz"] = "is a nimc_toolbox 'SimResult' file, not a 'FBFRegressor' file"
    meta, arrays = read_npz(good, "FBFRegressor", max_version=2)
    write_npz(tmp_path / "newer.npz", "FBFRegressor", 3, meta, arrays)
    cases["newer.npz"] = "format version 3, written by a newer nimc_toolbox"
    raw = good.read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 3])
    cases["cut.npz"] = "corrupt or truncated"
    write_npz(tmp_path / "shape.npz", "FBFRegressor", 2, meta, {**arrays, "theta_": np.zeros(5)})
    cases["shape.npz"] = r"do not fit the 9 rules"
    bad_meta = {**meta, "params": {**meta["params"], "n_mf": "five"}}
    write_npz(tmp_path / "params.npz", "FBFRegressor", 2, bad_meta, arrays)
    cases["params.npz"] = "saved hyper-parameters are invalid"
    unknown = {**meta, "params": {**meta["params"], "colour": "red"}}
    write_npz(tmp_path / "unknown.npz", "FBFRegressor", 2, unknown, arrays)
    cases["unknown.npz"] = "saved hyper-parameters are invalid"
    no_q = {k: v for k, v in arrays.items() if k != "Q_"}
    write_npz(tmp_path / "noq.npz", "FBFRegressor", 2, meta, no_q)
    cases["noq.npz"] = r"without the arrays \['Q_'\]"
    for name, match in cases.items():
        with pytest.raises(FileFormatError, match=match) as err:
            FBFRegressor.load(tmp_path / name)
        text = str(err.value)
        assert name in text and "allow_pickle" not in text, text


# ---------------------------------------------------------------- interchange re-exports
@pytest.mark.parametrize("name", ["to_fll", "from_fll", "write_fll", "read_fll"])
def test_io_re_exports_the_fll_functions(name):
    assert getattr(io, name) is getattr(fll, name)


@pytest.mark.parametrize("name", ["to_fis", "from_fis", "write_fis", "read_fis"])
def test_io_re_exports_the_fis_functions(name):
    assert getattr(io, name) is getattr(fis, name)


@pytest.mark.parametrize("name", ["to_fll", "from_fll", "to_fis", "from_fis"])
def test_the_package_exports_the_text_converters(name):
    assert getattr(fuzzy, name) is getattr(io, name)
    assert name in fuzzy.__all__


def test_an_fbf_round_trips_through_the_re_exported_functions(tmp_path):
    m = model()
    back = io.read_fll(io.write_fll(m, tmp_path / "m.fll"))
    np.testing.assert_allclose(back.predict(XT), m.predict(XT), rtol=0, atol=1e-12)
    back = io.from_fis(io.to_fis(m))
    np.testing.assert_allclose(back.predict(XT), m.predict(XT), rtol=0, atol=1e-12)


def test_load_fbf_refuses_a_class_that_is_not_an_fbf(tmp_path):
    path = model().save(tmp_path / "m.npz")
    with pytest.raises(InvalidParameterError, match="cls must be FBFRegressor or a subclass"):
        io.load_fbf(path, cls=dict)
    with pytest.raises(InvalidParameterError, match="save_fbf expects an FBFRegressor"):
        io.save_fbf(object(), tmp_path / "x.npz")


# ---------------------------------------------------------------- Mamdani systems
def mamdani():
    e = LinguisticVariable(
        "e", (-1.0, 1.0), {"N": Trapezoidal(-1, -1, -0.5, 0), "Z": Gaussian(0.0, 0.4)}
    )
    u = LinguisticVariable(
        "u", (0.0, 10.0), {"lo": Triangular(0, 0, 6), "hi": Triangular(4, 10, 10)}
    )
    return MamdaniSystem(
        [e], u, ["IF e is N THEN u is lo", "IF e is Z THEN u is hi"], resolution=101
    )


@pytest.mark.parametrize(("suffix", "to"), [(".fll", fll.to_fll), (".fis", fis.to_fis)])
def test_mamdani_save_and_load_choose_the_format_by_suffix(tmp_path, suffix, to):
    system = mamdani()
    path = io.save_mamdani(system, tmp_path / f"tipper{suffix}")
    assert path == tmp_path / f"tipper{suffix}"
    assert path.read_text(encoding="utf-8") == to(system)
    back = io.load_mamdani(path)
    assert isinstance(back, MamdaniSystem)
    X = np.linspace(-1.2, 1.2, 49)[:, None]
    np.testing.assert_allclose(back.evaluate(X), system.evaluate(X), rtol=0, atol=1e-12)
    assert back.rules_text() == system.rules_text()
    upper = io.save_mamdani(system, tmp_path / f"TIPPER{suffix.upper()}")
    assert upper.read_text(encoding="utf-8") == to(system)
    assert isinstance(io.load_mamdani(upper), MamdaniSystem)


def test_mamdani_format_can_be_given_for_another_suffix(tmp_path):
    system = mamdani()
    path = io.save_mamdani(system, tmp_path / "tipper.txt", format="fis")
    assert path.read_text(encoding="utf-8") == fis.to_fis(system)
    assert io.load_mamdani(path, format="fis").rules_text() == system.rules_text()
    with pytest.raises(InvalidParameterError, match=r"cannot tell the format .* \.txt"):
        io.load_mamdani(path)
    with pytest.raises(InvalidParameterError, match=r"cannot tell the format .*none"):
        io.save_mamdani(system, tmp_path / "tipper")
    with pytest.raises(InvalidParameterError, match="format must be 'fll' or 'fis'"):
        io.save_mamdani(system, tmp_path / "tipper.fll", format="json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tipper.txt"]


def test_mamdani_save_refuses_to_overwrite_and_other_objects(tmp_path):
    system = mamdani()
    path = io.save_mamdani(system, tmp_path / "s.fll")
    with pytest.raises(InvalidParameterError, match="already exists; pass overwrite"):
        io.save_mamdani(system, path)
    io.save_mamdani(system, path, overwrite=True)
    with pytest.raises(InvalidParameterError, match="save_mamdani expects a MamdaniSystem"):
        io.save_mamdani(model(), tmp_path / "m.fll")
    with pytest.raises(InvalidParameterError, match="does not exist"):
        io.save_mamdani(system, tmp_path / "no" / "s.fll")


@pytest.mark.parametrize("suffix", [".fll", ".fis"])
def test_load_mamdani_refuses_an_fbf_file(tmp_path, suffix):
    path = tmp_path / f"m{suffix}"
    (io.write_fll if suffix == ".fll" else io.write_fis)(model(), path)
    with pytest.raises(FileFormatError, match=r"m\.f(ll|is)' holds a zero-order Sugeno grid"):
        io.load_mamdani(path)
    with pytest.raises(FileNotFoundError):
        io.load_mamdani(tmp_path / f"none{suffix}")
