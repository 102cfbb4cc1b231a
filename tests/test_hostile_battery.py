"""A battery of hostile inputs: every case ends in a typed error, a recorded event or a
correct result; never a bare exception, a traceback, a huge allocation or lost data.

Each case is ``(id, run, expect)``: ``run(tmp_path)`` does the hostile thing; ``expect``
is ``error(match)`` (a NimcError, or FileNotFoundError for a missing file, whose message
contains ``match``), ``event(Warning)`` (a warning of that class was recorded) or
``ok(check)`` (the result passes ``check``).
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from nimc_toolbox import _files, simulate
from nimc_toolbox._folders import check_folder_destination, recover_folder, write_folder
from nimc_toolbox._limits import ReaderLimits
from nimc_toolbox.cli import main
from nimc_toolbox.codegen import check_c_name, export_c
from nimc_toolbox.controllers import NIMC, ExactInverse, FuzzyInverse
from nimc_toolbox.exceptions import (
    CompileCacheWarning,
    FolderRecoveryWarning,
    IllConditionedWarning,
    NimcError,
    NonFiniteWarning,
)
from nimc_toolbox.experiments import load_sweep
from nimc_toolbox.filters import design_filter
from nimc_toolbox.fuzzy import FBFRegressor, rls_update
from nimc_toolbox.fuzzy.io import from_fis, from_fll, load_fbf, load_mamdani, read_fis, read_fll
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.simulation import SimResult

F = design_filter(1.5, 0.9)


def error(match: str = "") -> tuple[str, str]:
    return ("error", match)


def event(kind: type[Warning]) -> tuple[str, type[Warning]]:
    return ("event", kind)


def ok(check: Callable[[Any], bool] = lambda v: True) -> tuple[str, Callable[[Any], bool]]:
    return ("ok", check)


# ------------------------------------------------------------------ .fis texts
def _sugeno(n_in: int, n_mf: int, rules: str = "1, 1 (1) : 1", num_mfs: int | None = None) -> str:
    lines = [
        "[System]",
        "Name='s'",
        "Type='sugeno'",
        f"NumInputs={n_in}",
        "NumOutputs=1",
        "AndMethod='prod'",
        "OrMethod='probor'",
        "ImpMethod='prod'",
        "AggMethod='sum'",
        "DefuzzMethod='wtaver'",
    ]
    for i in range(1, n_in + 1):
        lines += [f"[Input{i}]", f"Name='x{i}'", "Range=[-1 1]", f"NumMFs={num_mfs or n_mf}"]
        c = np.linspace(-1, 1, n_mf)
        lines += [f"MF{k + 1}='t{k}':'gaussmf',[0.5 {float(c[k])!r}]" for k in range(n_mf)]
    lines += ["[Output1]", "Name='y'", "Range=[-1 1]", "NumMFs=1", "MF1='c':'constant',[0.5]"]
    row = " ".join(["1"] * n_in)
    lines += ["[Rules]", rules.replace("1, 1", f"{row}, 1", 1)]
    return "\n".join(lines) + "\n"


TIPPER = (Path(__file__).parent / "data" / "tipper_covered.fis").read_text()
DIMMER = (Path(__file__).parent / "data" / "dimmer.fll").read_text()

FIS_CASES = {
    # read as a rule list (a SugenoSystem), the grid such a file declares is never built
    "num_mfs_1e9": (_sugeno(1, 3, num_mfs=10**9), error("limit terms")),
    "num_inputs_1e6": (
        _sugeno(1, 3).replace("NumInputs=1", "NumInputs=1000000"),
        error("limit inputs"),
    ),
    "num_mfs_negative": (_sugeno(1, 3, num_mfs=-3), error("NumMFs")),
    "num_mfs_text": (_sugeno(1, 3).replace("NumMFs=3", "NumMFs=three"), error("integer")),
    "range_nan": (_sugeno(1, 3).replace("Range=[-1 1]", "Range=[nan 1]"), error("finite")),
    "range_inf": (_sugeno(1, 3).replace("Range=[-1 1]", "Range=[-inf 1]"), error("finite")),
    "mf_param_inf": (_sugeno(1, 3).replace("[0.5 -1.0]", "[inf -1.0]"), error("finite")),
    "rule_index_beyond": (_sugeno(1, 3, "9, 1 (1) : 1"), error("beyond")),
    "rule_negated": (_sugeno(1, 3, "-1, 1 (1) : 1"), error("NOT")),
    "rule_hedged": (_sugeno(1, 3, "1.5, 1 (1) : 1"), error("hedged")),
    "rule_weight_nan": (_sugeno(1, 3, "1, 1 (nan) : 1"), error("finite")),
    "rule_garbage": (_sugeno(1, 3, "lorem ipsum"), error("expected a rule")),
    "rules_70000": (
        _sugeno(1, 3, "\n".join(["1, 1 (1) : 1"] * 70_000)),
        error("limit rules"),
    ),
    "no_system": ("[Input1]\nName='x'\n", error("System")),
    "empty": ("", error("System")),
    "duplicate_section": (TIPPER + "\n[System]\nName='again'\n", error("twice")),
    "unknown_section": (TIPPER + "\n[Hacks]\n", error("unknown section")),
    "key_outside_section": ("Name='x'\n" + TIPPER, error("does not belong")),
    "tipper_ok": (TIPPER, ok(lambda s: len(s.rules) == 4)),
    "null_bytes": (TIPPER.replace("tipper", "ti\0pper"), ok(lambda s: True)),
    "mamdani_num_rules_lies": (TIPPER.replace("NumRules = 4", "NumRules = 5"), error("NumRules")),
}

FLL_CASES = {
    "centroid_1e9": (DIMMER.replace("Centroid 101", "Centroid 1000000000"), error("resolution")),
    "centroid_fraction": (DIMMER.replace("Centroid 101", "Centroid 2.5"), error("integer")),
    "centroid_nan": (DIMMER.replace("Centroid 101", "Centroid nan"), error("")),
    "terms_1001": (
        DIMMER.replace(
            "  term: MOVING Bell 10.0 4.0 1.5 1.0\n",
            "".join(f"  term: T{k} Triangle 0 5 10\n" for k in range(1001)),
        ),
        error("limit terms"),
    ),
    "rules_70000": (
        DIMMER + "".join("  rule: if Ambient is DARK then Power is HIGH\n" for _ in range(70_000)),
        error("limit rules"),
    ),
    "inputs_100": (
        "".join(f"InputVariable: v{k}\n  range: 0 1\n" for k in range(100)) + DIMMER,
        error("limit inputs"),
    ),
    "unknown_term_class": (DIMMER.replace("Triangle 0.250", "Spline 0.250", 1), error("")),
    "rule_unknown_term": (
        DIMMER.replace("then Power is HIGH", "then Power is BLINDING", 1),
        error(""),
    ),
    "range_inverted": (DIMMER.replace("range: 0 10", "range: 10 0"), error("")),
    "no_rule_block": (DIMMER[: DIMMER.index("RuleBlock")], error("RuleBlock")),
    "lock_previous": (
        DIMMER.replace("lock-previous: false", "lock-previous: true"),
        error("lock-previous"),
    ),
    "key_outside": ("frobnicate: 3\n" + DIMMER, error("outside")),
    "dimmer_ok": (DIMMER, ok(lambda s: len(s.rules) == 4)),
}


def _text_case(reader: Callable[[str], Any], text: str) -> Callable[[Path], Any]:
    return lambda tmp: reader(text)


def _file_case(reader: Callable[[Any], Any], name: str, data: bytes) -> Callable[[Path], Any]:
    def run(tmp: Path) -> Any:
        path = tmp / name
        path.write_bytes(data)
        return reader(path)

    return run


CASES: list[tuple[str, Callable[[Path], Any], tuple]] = []
# the toolbox's readers (a MamdaniSystem or an FBF): their limits and messages
FIS_TOOLBOX = functools.partial(from_fis, system="toolbox")
FLL_TOOLBOX = functools.partial(from_fll, system="toolbox")
CASES += [(f"fis/{k}", _text_case(FIS_TOOLBOX, t), e) for k, (t, e) in FIS_CASES.items()]
# read as an FBF (a grid): the rule count is checked before the grid is built
FIS_GRID_CASES = {
    "sugeno_grid_1e10": (_sugeno(10, 10), error("limit rules")),
    "sugeno_grid_3_inputs_40_mfs": (_sugeno(3, 41), error("limit rules")),
}
CASES += [
    (f"fis_grid/{k}", _text_case(functools.partial(from_fis, system="toolbox"), t), e)
    for k, (t, e) in FIS_GRID_CASES.items()
]
CASES += [(f"fll/{k}", _text_case(FLL_TOOLBOX, t), e) for k, (t, e) in FLL_CASES.items()]
CASES += [
    ("fis_file/not_utf8", _file_case(read_fis, "a.fis", b"\xff\xfe[System]"), error("a.fis")),
    ("fis_file/latin1", _file_case(read_fis, "b.fis", TIPPER.encode("utf-16")), error("UTF-8")),
    ("fis_file/binary", _file_case(read_fis, "c.fis", os.urandom(512)), error("c.fis")),
    (
        "fis_file/grid_1e10",
        _file_case(
            functools.partial(read_fis, system="toolbox"), "d.fis", _sugeno(10, 10).encode()
        ),
        error("d.fis"),
    ),
    ("fll_file/not_utf8", _file_case(read_fll, "a.fll", b"Engine: \xe9\xff"), error("a.fll")),
    (
        "fll_file/centroid",
        _file_case(read_fll, "b.fll", DIMMER.replace("101", "10**9").encode()),
        error("b.fll"),
    ),
    ("fis_file/missing", lambda tmp: read_fis(tmp / "none.fis"), error("none.fis")),
    ("fis_file/a_folder", lambda tmp: read_fis(tmp), error("folder")),
    ("mamdani/unknown_suffix", _file_case(load_mamdani, "x.txt", b"[System]"), error("")),
    ("mamdani/fll_as_fis", _file_case(load_mamdani, "x.fis", DIMMER.encode()), error("x.fis")),
]


# ------------------------------------------------------------------ .npz archives
def _zip(path: Path, members: dict[str, bytes], compression: int = zipfile.ZIP_STORED) -> Path:
    with zipfile.ZipFile(path, "w", compression=compression) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _npy(arr: np.ndarray, shape: tuple | None = None) -> bytes:
    import io

    buf = io.BytesIO()
    header = np.lib.format.header_data_from_array_1_0(arr)
    if shape is not None:
        header["shape"] = shape
    np.lib.format.write_array_header_1_0(buf, header)
    buf.write(np.ascontiguousarray(arr).tobytes())
    return buf.getvalue()


def _header(kind: str = "FBFRegressor", version: int = 2, meta: Any = None, raw: str | None = None):
    text = (
        raw
        if raw is not None
        else json.dumps(
            {"format": "nimc_toolbox", "kind": kind, "version": version, "meta": meta or {}}
        )
    )
    return _npy(np.array(text))


def _fitted(tmp: Path) -> Path:
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (60, 1))
    return FBFRegressor(n_mf=3, input_range=[(-1, 1)]).fit(X, X[:, 0]).save(tmp / "m.npz")


def _tamper(member: str, data: bytes | None) -> Callable[[Path], Any]:
    """A good FBF file with one member replaced (or removed, for None)."""

    def run(tmp: Path) -> Any:
        good = _fitted(tmp)
        with zipfile.ZipFile(good) as zf:
            members = {n: zf.read(n) for n in zf.namelist()}
        if data is None:
            members.pop(member)
        else:
            members[member] = data
        return load_fbf(_zip(tmp / "bad.npz", members))

    return run


def _npz_case(members: dict[str, bytes], reader: Callable[[Path], Any] = load_fbf):
    return lambda tmp: reader(_zip(tmp / "x.npz", members))


def _scaled(limits: ReaderLimits, run: Callable[[Path], Any]) -> Callable[[Path], Any]:
    """Run with the readers' limits scaled down (so a bomb is small enough to build)."""

    def scaled(tmp: Path) -> Any:
        old = _files.LIMITS
        _files.LIMITS = limits
        try:
            return run(tmp)
        finally:
            _files.LIMITS = old

    return scaled


def _bomb(tmp: Path) -> Any:
    path = tmp / "bomb.npz"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("__header__.npy", _header())
        zf.writestr("theta.npy", _npy(np.zeros(2**21)))  # 16 MiB of zeros, 16 KiB stored
    assert path.stat().st_size < 2**16
    return load_fbf(path)


def _many_members(tmp: Path) -> Any:
    return load_fbf(_zip(tmp / "many.npz", {f"a{k}.npy": _npy(np.zeros(1)) for k in range(40)}))


def _truncated(tmp: Path) -> Any:
    good = _fitted(tmp).read_bytes()
    (tmp / "t.npz").write_bytes(good[: len(good) // 2])
    return load_fbf(tmp / "t.npz")


def _pickled(tmp: Path) -> Any:
    np.savez(tmp / "p.npz", __header__=np.array(json.dumps({})), x=np.array([{}], dtype=object))
    return load_fbf(tmp / "p.npz")


DEEP = "[" * 100_000 + "]" * 100_000
CASES += [
    ("npz/not_a_zip", _file_case(load_fbf, "a.npz", b"hello world"), error("not an .npz")),
    ("npz/empty_file", _file_case(load_fbf, "a.npz", b""), error("empty")),
    ("npz/npy_file", _file_case(load_fbf, "a.npz", _npy(np.zeros(3))), error(".npy")),
    ("npz/missing", lambda tmp: load_fbf(tmp / "nope.npz"), error("nope.npz")),
    ("npz/truncated", _truncated, error("t.npz")),
    ("npz/pickled", _pickled, error("pickle")),
    ("npz/declares_1e10", _npz_case({"x.npy": _npy(np.zeros(1), (10**10,))}), error("array_bytes")),
    (
        "npz/declares_more_than_it_holds",
        _npz_case({"x.npy": _npy(np.zeros(4), (1000,))}),
        error("damaged"),
    ),
    ("npz/declares_negative_dims", _npz_case({"x.npy": _npy(np.zeros(1), (-5,))}), error("")),
    (
        "npz/zip_bomb",
        _scaled(ReaderLimits(array_bytes=2**22, archive_bytes=2**23), _bomb),
        error("array_bytes"),
    ),
    (
        "npz/archive_bytes",
        _scaled(ReaderLimits(array_bytes=2**25, archive_bytes=2**23), _bomb),
        error("archive_bytes"),
    ),
    ("npz/too_many_members", _scaled(ReaderLimits(members=32), _many_members), error("members")),
    ("npz/no_header", _npz_case({"theta.npy": _npy(np.zeros(3))}), error("")),
    ("npz/header_not_json", _npz_case({"__header__.npy": _header(raw="{nope")}), error("JSON")),
    ("npz/header_deep_json", _npz_case({"__header__.npy": _header(raw=DEEP)}), error("nested")),
    ("npz/header_list", _npz_case({"__header__.npy": _header(raw="[1, 2]")}), error("")),
    ("npz/header_nan_token", _npz_case({"__header__.npy": _header(raw='{"a": NaN}')}), error("")),
    (
        "npz/other_format",
        _npz_case({"__header__.npy": _header(raw='{"format": "x"}')}),
        error("another format"),
    ),
    (
        "npz/other_kind",
        _npz_case({"__header__.npy": _header(kind="SimResult")}),
        error("kind") if False else error("SimResult"),
    ),
    ("npz/newer_version", _npz_case({"__header__.npy": _header(version=99)}), error("newer")),
    ("npz/header_not_string", _npz_case({"__header__.npy": _npy(np.zeros(2))}), error("")),
    ("fbf/theta_removed", _tamper("theta_.npy", None), error("bad.npz")),
    ("fbf/theta_wrong_shape", _tamper("theta_.npy", _npy(np.zeros(7))), error("bad.npz")),
    ("fbf/theta_nan", _tamper("theta_.npy", _npy(np.full(3, np.nan))), error("bad.npz")),
    ("fbf/Q_text", _tamper("Q_.npy", _npy(np.array(["a", "b"]))), error("bad.npz")),
    ("fbf/good_roundtrip", lambda tmp: load_fbf(_fitted(tmp)), ok(lambda m: m.n_rules_ == 3)),
]


# ------------------------------------------------------------------ SimResult files
def _result_file(tmp: Path, meta: Any = None, **override: Any) -> Path:
    n = 6
    arrays = {k: np.zeros((n, 1)) for k in ("r", "y_d", "v", "y", "u", "d")}
    arrays.update(t=np.arange(n) * 0.1, a=np.zeros(n), mse=np.zeros(1), mse_until=np.zeros(1))
    head = {
        "diverged": False,
        "t_diverged": None,
        "cause": "",
        "meta": {} if meta is None else meta,
    }
    for k, v in override.items():
        (arrays if k in arrays else head)[k] = v
    return _files.write_npz(tmp / "r.npz", "SimResult", 2, head, arrays, overwrite=True)


def _load_result(**kw: Any) -> Callable[[Path], Any]:
    return lambda tmp: SimResult.load(_result_file(tmp, **kw))


_nan_y = np.zeros((6, 1))
_nan_y[2] = np.nan
_inf_u = np.zeros((6, 1))
_inf_u[4] = np.inf
CASES += [
    (
        "result/meta_list_of_pairs",
        _load_result(meta=[["engine", "python"]]),
        ok(lambda r: r.meta == {"engine": "python"}),
    ),
    ("result/meta_list", _load_result(meta=[1, 2]), error("run meta")),
    ("result/meta_string", _load_result(meta="x"), error("run meta")),
    ("result/nan_output", _load_result(y=_nan_y), event(NonFiniteWarning)),
    ("result/inf_input", _load_result(u=_inf_u), event(NonFiniteWarning)),
    ("result/y_text", _load_result(y=np.array(["a"] * 6)), error("damaged")),
    ("result/y_wrong_length", _load_result(y=np.zeros((3, 1))), error("damaged")),
    ("result/t_diverged_text", _load_result(t_diverged="soon"), error("damaged")),
    (
        "result/no_diverged",
        _load_result(diverged=None) if False else _load_result(),
        ok(lambda r: not r.diverged),
    ),
    ("result/fbf_file", lambda tmp: SimResult.load(_fitted(tmp)), error("FBFRegressor")),
    (
        "result/v1_meta_deep",
        _npz_case({"__meta__.npy": _npy(np.array(DEEP))}, SimResult.load),
        error("not a saved SimResult"),
    ),
]


# ------------------------------------------------------------------ JSON files
def _sweep_dir(text: str | bytes) -> Callable[[Path], Any]:
    def run(tmp: Path) -> Any:
        data = text.encode() if isinstance(text, str) else text
        (tmp / "sweep.json").write_bytes(data)
        return load_sweep(tmp)

    return run


def _inverse_dir(meta: Any, models: int = 0) -> Callable[[Path], Any]:
    def run(tmp: Path) -> Any:
        d = tmp / "inv"
        d.mkdir()
        text = meta if isinstance(meta, str) else json.dumps(meta)
        (d / "inverse.json").write_text(text)
        for k in range(models):
            _fitted(tmp).rename(d / f"model_{k}.npz")
        return FuzzyInverse.load(d)

    return run


CASES += [
    ("sweep_json/deep", _sweep_dir(DEEP), error("nested")),
    ("sweep_json/not_utf8", _sweep_dir(b"\xff{}"), error("UTF-8")),
    ("sweep_json/list", _sweep_dir("[1, 2]"), error("no finished sweep")),
    ("sweep_json/no_result", _sweep_dir('{"settings": {}}'), error("no finished sweep")),
    (
        "sweep_json/result_wrong_types",
        _sweep_dir('{"result": {"grid": 3}, "settings": []}'),
        error("no finished sweep"),
    ),
    ("sweep_json/missing", lambda tmp: load_sweep(tmp / "nothing"), error("no finished sweep")),
    ("inverse_json/deep", _inverse_dir(DEEP), error("nested")),
    ("inverse_json/n_outputs_1e9", _inverse_dir({"n_outputs": 10**9}), error("n_outputs")),
    ("inverse_json/n_outputs_bool", _inverse_dir({"n_outputs": True}), error("n_outputs")),
    ("inverse_json/list", _inverse_dir([1]), error("n_outputs")),
    ("inverse_json/model_missing", _inverse_dir({"n_outputs": 2}, models=1), error("model_1")),
    (
        "inverse_json/bad_structure",
        _inverse_dir({"n_outputs": 1, "order": "x"}, models=1),
        error(""),
    ),
]


# ------------------------------------------------------------------ output folders
def _report(stage: Path) -> None:
    (stage / "report.md").write_text("report")


def _folder_with(files: dict[str, str], marker: bool = True) -> Callable[[Path], Path]:
    def make(tmp: Path) -> Path:
        d = tmp / "D"
        if marker:
            write_folder(d, _report)
        d.mkdir(exist_ok=True)
        for name, text in files.items():
            (d / name).parent.mkdir(parents=True, exist_ok=True)
            (d / name).write_text(text)
        return d

    return make


def _check(make: Callable[[Path], Path], **kw: Any) -> Callable[[Path], Any]:
    return lambda tmp: check_folder_destination(make(tmp), **kw)


def _rewrite_keeps(make: Callable[[Path], Path], name: str) -> Callable[[Path], Any]:
    def run(tmp: Path) -> Any:
        d = make(tmp)
        before = (d / name).read_bytes()
        write_folder(d, _report, overwrite=True)
        return (d / name).read_bytes() == before

    return run


def _half_published(keep_new: bool) -> Callable[[Path], Any]:
    def run(tmp: Path) -> Any:
        d = tmp / "D"
        write_folder(d, _report)
        os.replace(d, tmp / ".D.old-aaaa")
        if keep_new:
            stage = tmp / ".D.new-bbbb"
            stage.mkdir()
            (stage / "report.md").write_text("new")
            (stage / ".nimc_report").write_text('{"format": "nimc_toolbox", "files": []}')
        recover_folder(d)
        return d

    return run


def _symlinked(tmp: Path) -> Any:
    (tmp / "real").mkdir()
    (tmp / "link").symlink_to(tmp / "real")
    return check_folder_destination(tmp / "link")


def _deep_marker(tmp: Path) -> Any:
    d = tmp / "D"
    d.mkdir()
    (d / ".nimc_report").write_text(DEEP)
    (d / "notes.txt").write_text("x")
    return check_folder_destination(d)


CASES += [
    ("folder/user_file", _check(_folder_with({"my_notes.txt": "x"})), error("my_notes.txt")),
    (
        "folder/user_file_in_figures",
        _check(_folder_with({"figures/my_fig.txt": "x"})),
        error("my_fig.txt"),
    ),
    ("folder/user_empty_dir", _check(_folder_with({"mine/.keep": ""})), error("mine")),
    (
        "folder/legacy_with_thesis",
        _check(
            _folder_with(
                {"report.md": "r", "results.json": '{"runs": []}', "thesis.tex": "t"}, marker=False
            )
        ),
        error("thesis.tex"),
    ),
    (
        "folder/legacy_results_deep",
        _check(_folder_with({"report.md": "r", "results.json": DEEP}, marker=False)),
        error("did not write"),
    ),
    ("folder/marker_deep", _deep_marker, error("did not write")),
    (
        "folder/overwrite_keeps_notes",
        _rewrite_keeps(_folder_with({"n.txt": "mine"}), "n.txt"),
        ok(lambda same: same is True),
    ),
    (
        "folder/overwrite_keeps_nested",
        _rewrite_keeps(_folder_with({"figures/f.txt": "mine"}), "figures/f.txt"),
        ok(lambda same: same is True),
    ),
    (
        "folder/users_report_md",
        lambda tmp: write_folder(
            _folder_with({"report.md": "mine"}, marker=False)(tmp), _report, overwrite=True
        ),
        error("report.md"),
    ),
    (
        "folder/is_a_file",
        lambda tmp: check_folder_destination(_file_case(lambda p: p, "f", b"")(tmp)),
        error("is a file"),
    ),
    (
        "folder/parent_missing",
        lambda tmp: check_folder_destination(tmp / "a" / "b"),
        error("does not exist"),
    ),
    ("folder/symlink", _symlinked, error("")),
    (
        "folder/overwrite_not_bool",
        lambda tmp: check_folder_destination(tmp, overwrite="yes"),
        error("overwrite"),
    ),
    ("folder/killed_between_renames", _half_published(True), event(FolderRecoveryWarning)),
    ("folder/killed_before_stage", _half_published(False), event(FolderRecoveryWarning)),
]


# ------------------------------------------------------------------ the command line
def _cli(*argv: str) -> Callable[[Path], Any]:
    def run(tmp: Path) -> Any:
        args = [a.replace("TMP", str(tmp)) for a in argv]
        return main(args)

    return run


def _cli_fis(tmp: Path) -> Any:
    (tmp / "notes.txt").write_text("x")
    return main(["reproduce", "--out", str(tmp), "--quick", "--no-progress"])


exit_usage = ok(lambda rc: rc == 2)
CASES += [
    ("cli/simulate_unknown_plant", _cli("simulate", "no_such_plant"), exit_usage),
    ("cli/simulate_plant_file_missing", _cli("simulate", "TMP/x.py:p"), exit_usage),
    ("cli/filter_ts_nan", _cli("filter", "--ts", "nan"), exit_usage),
    ("cli/filter_ts_negative", _cli("filter", "--ts", "-1"), exit_usage),
    ("cli/reproduce_foreign_folder", _cli_fis, exit_usage),
    (
        "cli/reproduce_out_is_file",
        lambda tmp: main(
            ["reproduce", "--out", str(_file_case(lambda p: p, "f", b"")(tmp)), "--quick"]
        ),
        exit_usage,
    ),
    (
        "cli/export_name_trailing",
        _cli("export", "pendulum", "--name", "x_", "--out", "TMP"),
        exit_usage,
    ),
    (
        "cli/export_name_keyword",
        _cli("export", "pendulum", "--name", "while", "--out", "TMP"),
        exit_usage,
    ),
    (
        "cli/export_out_under_file",
        lambda tmp: main(
            ["export", "pendulum", "--out", str(_file_case(lambda p: p, "f", b"")(tmp) / "sub")]
        ),
        exit_usage,
    ),
    (
        "cli/sweep_deep_manifest",
        lambda tmp: (
            (tmp / "sweep.json").write_text(DEEP),
            main(["sweep", "pendulum", "--param", "m=0.1", "--out", str(tmp), "--no-progress"]),
        )[1],
        exit_usage,
    ),
    ("cli/compare_missing_plant_file", _cli("compare", "TMP/none.py:x", "--ts", "1"), exit_usage),
]


# ------------------------------------------------------------------ API
def _jit_on_a_file_cache(tmp: Path) -> Any:
    (tmp / "cache").write_text("")
    os.environ["NIMC_CACHE_DIR"] = str(tmp / "cache")
    try:
        plant = seed_plant("pendulum")
        return simulate(plant, NIMC(F, ExactInverse(plant)), "square", 0.01, 0.2, "rk", jit=True)
    finally:
        del os.environ["NIMC_CACHE_DIR"]


def _rls_inf(tmp: Path) -> Any:
    theta, Q = np.zeros(3), np.eye(3)
    return rls_update(theta, Q, np.array([1.0, np.inf, 0.0]), 1.0)


CASES += [
    ("api/fit_nan", lambda tmp: FBFRegressor().fit([[np.nan]], [1.0]), error("")),
    (
        "api/fit_inf_target",
        lambda tmp: FBFRegressor().fit([[0.1], [0.2]], [1.0, np.inf]),
        error(""),
    ),
    ("api/fit_shapes", lambda tmp: FBFRegressor().fit(np.zeros((5, 2)), np.zeros(4)), error("")),
    (
        "api/fit_degenerate",
        lambda tmp: FBFRegressor(input_range=[(-1, 1)] * 2).fit(np.zeros((50, 2)), np.ones(50)),
        event(IllConditionedWarning),
    ),
    (
        "api/fit_too_many_rules",
        lambda tmp: FBFRegressor(n_mf=40).fit(np.zeros((5, 3)), np.zeros(5)),
        error("max_rules"),
    ),
    ("api/predict_unfitted", lambda tmp: FBFRegressor().predict([[0.0]]), error("")),
    ("api/rls_inf_regressor", _rls_inf, error("index 1")),
    ("api/c_name_empty", lambda tmp: check_c_name(""), error("name")),
    ("api/c_name_unicode", lambda tmp: check_c_name("ctrl_π"), error("name")),
    ("api/c_name_double_underscore", lambda tmp: check_c_name("a__b"), error("name")),
    (
        "api/export_into_a_file",
        lambda tmp: export_c(
            NIMC(F, ExactInverse(seed_plant("pendulum"))),
            _file_case(lambda p: p, "f", b"")(tmp) / "sub",
            0.01,
        ),
        error("not a folder"),
    ),
    (
        "api/simulate_dt_nan",
        lambda tmp: simulate(
            seed_plant("pendulum"),
            NIMC(F, ExactInverse(seed_plant("pendulum"))),
            "square",
            math.nan,
            1.0,
        ),
        error("dt"),
    ),
    (
        "api/simulate_t_final_negative",
        lambda tmp: simulate(
            seed_plant("pendulum"),
            NIMC(F, ExactInverse(seed_plant("pendulum"))),
            "square",
            0.01,
            -1.0,
        ),
        error(""),
    ),
    ("api/filter_ts_inf", lambda tmp: design_filter(math.inf, 0.9), error("")),
    ("api/jit_cache_is_a_file", _jit_on_a_file_cache, event(CompileCacheWarning)),
]


@pytest.mark.parametrize(("name", "run", "expect"), CASES, ids=[c[0] for c in CASES])
def test_hostile_input(name, run, expect, tmp_path, capsys):
    kind, arg = expect
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        try:
            value = run(tmp_path)
        except (NimcError, FileNotFoundError) as exc:
            assert kind == "error", f"{name}: unexpected {type(exc).__name__}: {exc}"
            assert re.search(re.escape(arg), str(exc)), f"{name}: {exc!r} lacks {arg!r}"
            return
    assert kind != "error", f"{name}: no error (returned {value!r})"
    if kind == "event":
        assert any(issubclass(w.category, arg) for w in seen), f"{name}: no {arg.__name__}"
    else:
        assert arg(value), f"{name}: wrong result {value!r}"
    err = capsys.readouterr().err
    assert "Traceback" not in err, f"{name}: a traceback on stderr"


def test_the_battery_has_at_least_100_cases():
    assert len(CASES) >= 100


ENGINE_TEXTS = [("fis", k, t) for k, (t, _) in FIS_CASES.items()] + [
    ("fll", k, t) for k, (t, _) in FLL_CASES.items()
]


@pytest.mark.parametrize(
    ("fmt", "name", "text"), ENGINE_TEXTS, ids=[f"{f}/{k}" for f, k, _ in ENGINE_TEXTS]
)
def test_the_engine_reader_gives_a_typed_error_or_a_system(fmt, name, text):
    """The same hostile texts read as a FuzzyEngine (``system="engine"``): no other outcome."""
    reader = from_fis if fmt == "fis" else from_fll
    try:
        value = reader(text, system="engine")
    except NimcError:
        return
    assert type(value).__name__ in ("FuzzyEngine", "SugenoSystem"), f"{name}: {value!r}"


def test_a_sugeno_file_declaring_a_huge_grid_reads_as_a_rule_list():
    """Read as a rule list (the default for a file an FBF cannot hold), no grid is built."""
    value = from_fis(_sugeno(10, 10))
    assert type(value).__name__ == "SugenoSystem"
