"""The file layer: checked destinations, atomic writes, strict JSON, the npz format family."""

import json
import math
import os
import zipfile

import numpy as np
import pytest

from nimc_toolbox import _files
from nimc_toolbox._files import (
    FORMAT,
    atomic_path,
    check_destination,
    read_npz,
    read_npz_header,
    strict_json,
    write_npz,
    write_text_atomic,
)
from nimc_toolbox.exceptions import FileFormatError, InvalidParameterError


def strict_loads(text):
    """json.loads that refuses the NaN / Infinity / -Infinity tokens."""

    def refuse(token):
        raise AssertionError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# ---------------------------------------------------------------------- check_destination
def test_destination_is_returned_with_its_suffix(tmp_path):
    assert check_destination(tmp_path / "a.npz", suffix=".npz") == tmp_path / "a.npz"
    assert check_destination(tmp_path / "a", suffix=".npz") == tmp_path / "a.npz"
    assert check_destination(tmp_path / "a.v1", suffix="npz") == tmp_path / "a.v1.npz"
    assert check_destination(str(tmp_path / "b.txt")) == tmp_path / "b.txt"


def test_destination_refuses_an_existing_file_unless_overwrite(tmp_path):
    (tmp_path / "a.npz").write_text("old")
    with pytest.raises(InvalidParameterError, match=r"path '.*a\.npz' already exists"):
        check_destination(tmp_path / "a", suffix=".npz")
    assert check_destination(tmp_path / "a.npz", overwrite=True) == tmp_path / "a.npz"


def test_destination_refuses_missing_or_bad_folders_naming_the_path(tmp_path):
    with pytest.raises(InvalidParameterError, match=r"path '.*x\.npz': the folder .* not exist"):
        check_destination(tmp_path / "missing" / "x.npz")
    (tmp_path / "file").write_text("")
    with pytest.raises(InvalidParameterError, match="is not a folder"):
        check_destination(tmp_path / "file" / "x.npz")
    with pytest.raises(InvalidParameterError, match="is a folder, but a file is expected"):
        check_destination(tmp_path, overwrite=True)
    with pytest.raises(InvalidParameterError, match="path must be a non-empty str"):
        check_destination(3)
    with pytest.raises(InvalidParameterError, match="overwrite must be True or False"):
        check_destination(tmp_path / "y", overwrite=1)


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root may write anywhere")
def test_destination_refuses_a_read_only_folder(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(InvalidParameterError, match="is not writable"):
            check_destination(folder / "x.txt")
    finally:
        folder.chmod(0o700)


def test_destination_folders(tmp_path):
    assert check_destination(tmp_path / "new", is_dir=True) == tmp_path / "new"
    (tmp_path / "empty").mkdir()
    assert check_destination(tmp_path / "empty", is_dir=True) == tmp_path / "empty"
    full = tmp_path / "full"
    full.mkdir()
    (full / "f").write_text("")
    with pytest.raises(InvalidParameterError, match="not empty; pass overwrite=True"):
        check_destination(full, is_dir=True)
    assert check_destination(full, is_dir=True, overwrite=True) == full
    with pytest.raises(InvalidParameterError, match="is a file, but a folder is expected"):
        check_destination(full / "f", is_dir=True, overwrite=True)


# ---------------------------------------------------------------------- atomic writes
def test_atomic_path_writes_in_the_same_folder_and_moves_into_place(tmp_path):
    target = tmp_path / "out.npz"
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".npz" and tmp != target
        assert not target.exists()
        tmp.write_text("new")
    assert target.read_text() == "new"
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("error", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_an_error_mid_write_leaves_the_old_file_intact(tmp_path, error):
    target = tmp_path / "out.txt"
    target.write_text("old content")
    with pytest.raises(type(error)), atomic_path(target, overwrite=True) as tmp:
        with open(tmp, "w") as fh:
            fh.write("half of the new")
            raise error
    assert target.read_text() == "old content"
    assert leftovers(tmp_path) == []


def test_atomic_path_refuses_to_overwrite(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(InvalidParameterError, match="already exists"):
        with atomic_path(target):
            pass
    assert target.read_text() == "old"
    assert leftovers(tmp_path) == []


def test_a_file_that_appears_while_writing_is_not_clobbered(tmp_path):
    target = tmp_path / "out.txt"
    with pytest.raises(InvalidParameterError, match="appeared while writing"):
        with atomic_path(target) as tmp:
            tmp.write_text("mine")
            target.write_text("someone else's")
    assert target.read_text() == "someone else's"
    assert leftovers(tmp_path) == []


@pytest.mark.skipif(os.name != "posix", reason="POSIX permission bits")
def test_new_files_follow_the_umask_and_replaced_ones_keep_their_mode(tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    fresh = write_text_atomic(tmp_path / "fresh.txt", "x")
    assert fresh.stat().st_mode & 0o777 == 0o666 & ~umask
    kept = tmp_path / "kept.txt"
    kept.write_text("old")
    kept.chmod(0o640)
    write_text_atomic(kept, "new", overwrite=True)
    assert kept.read_text() == "new" and kept.stat().st_mode & 0o777 == 0o640


def test_write_text_atomic(tmp_path):
    path = write_text_atomic(tmp_path / "a.txt", "línea 1\nline 2\r\n")
    assert path.read_bytes() == "línea 1\nline 2\r\n".encode()
    with pytest.raises(InvalidParameterError, match="already exists"):
        write_text_atomic(path, "again")
    assert write_text_atomic(path, "again", overwrite=True).read_text() == "again"
    with pytest.raises(InvalidParameterError, match="text must be a str"):
        write_text_atomic(tmp_path / "b.txt", b"bytes")


# ---------------------------------------------------------------------- strict JSON
def test_strict_json_writes_nan_and_inf_as_null_and_round_trips():
    obj = {
        "a": math.nan,
        "b": [1.0, math.inf, -math.inf, np.float64("nan")],
        "c": np.array([[1.5, np.nan], [np.inf, 2.0]]),
        "d": (np.int64(3), np.float32(0.5), np.bool_(True)),
        "e": {"nested": [np.nan, {"deep": -np.inf}]},
        np.int64(7): "numpy key",
        "ok": [0.1, -2, "text", None, False],
    }
    text = strict_json(obj, sort_keys=True)
    assert "NaN" not in text and "Infinity" not in text
    back = strict_loads(text)
    assert back == {
        "7": "numpy key",
        "a": None,
        "b": [1.0, None, None, None],
        "c": [[1.5, None], [None, 2.0]],
        "d": [3, 0.5, True],
        "e": {"nested": [None, {"deep": None}]},
        "ok": [0.1, -2, "text", None, False],
    }
    assert back["ok"][0] == 0.1  # exact float round trip


def test_strict_json_cleans_what_default_returns_and_keeps_allow_nan_off():
    class Thing:
        pass

    text = strict_json({"t": Thing()}, default=lambda o: [np.nan, 1.0])
    assert strict_loads(text) == {"t": [None, 1.0]}
    with pytest.raises(InvalidParameterError, match="allow_nan"):
        strict_json(1.0, allow_nan=True)
    with pytest.raises(TypeError):
        strict_json({"t": Thing()})


# ---------------------------------------------------------------------- npz format
def test_npz_round_trip(tmp_path):
    arrays = {"theta": np.arange(5.0), "Q": np.eye(3), "cond": np.array(np.inf), "n": np.int32(4)}
    meta = {"params": {"n_mf": 5, "domain": [-6.0, 6.0]}, "missing": np.nan}
    path = write_npz(tmp_path / "m", "Thing", 3, meta, arrays)
    assert path == tmp_path / "m.npz"
    got_meta, got = read_npz(path, "Thing", max_version=3)
    assert got_meta == {"params": {"n_mf": 5, "domain": [-6.0, 6.0]}, "missing": None}
    assert sorted(got) == ["Q", "cond", "n", "theta"]
    for name, value in arrays.items():
        np.testing.assert_array_equal(got[name], value)
    header = read_npz_header(path)
    assert (header["format"], header["kind"], header["version"]) == (FORMAT, "Thing", 3)
    with np.load(path, allow_pickle=False) as data:  # plain numpy can read it, no pickle
        assert strict_loads(str(data["__header__"]))["kind"] == "Thing"


def test_npz_refuses_overwrite_and_object_arrays(tmp_path):
    path = write_npz(tmp_path / "m.npz", "Thing", 1, {}, {"a": np.zeros(2)})
    with pytest.raises(InvalidParameterError, match="already exists"):
        write_npz(path, "Thing", 1, {}, {"a": np.ones(2)})
    np.testing.assert_array_equal(read_npz(path, "Thing", max_version=1)[1]["a"], np.zeros(2))
    write_npz(path, "Thing", 1, {}, {"a": np.ones(2)}, overwrite=True)
    np.testing.assert_array_equal(read_npz(path, "Thing", max_version=1)[1]["a"], np.ones(2))
    with pytest.raises(InvalidParameterError, match="dtype object"):
        write_npz(tmp_path / "o.npz", "Thing", 1, {}, {"a": np.array([{}, 1], dtype=object)})
    for bad in ("__header__", "allow_pickle", "file", "a/b", ""):
        with pytest.raises(InvalidParameterError, match="array names"):
            write_npz(tmp_path / "o.npz", "Thing", 1, {}, {bad: np.zeros(1)})
    with pytest.raises(InvalidParameterError, match="version must be an integer >= 1"):
        write_npz(tmp_path / "o.npz", "Thing", True, {}, {})
    assert not (tmp_path / "o.npz").exists()


def test_an_error_mid_npz_write_leaves_the_old_file_readable(tmp_path, monkeypatch):
    path = write_npz(tmp_path / "m.npz", "Thing", 1, {"v": 1}, {"a": np.zeros(3)})

    def broken_savez(fh, **arrays):
        fh.write(b"PK\x03\x04 half an archive")
        raise OSError("no space left on device")

    monkeypatch.setattr(_files.np, "savez", broken_savez)
    with pytest.raises(OSError, match="no space left"):
        write_npz(path, "Thing", 1, {"v": 2}, {"a": np.ones(3)}, overwrite=True)
    monkeypatch.undo()
    meta, arrays = read_npz(path, "Thing", max_version=1)
    assert meta == {"v": 1}
    np.testing.assert_array_equal(arrays["a"], np.zeros(3))
    assert leftovers(tmp_path) == []


def _no_pickle_hint(err):
    text = str(err.value)
    assert "allow_pickle" not in text and "KeyError" not in text
    return text


def test_read_npz_says_what_a_foreign_file_is(tmp_path):
    text = tmp_path / "notes.npz"
    text.write_text("just some text\n")
    with pytest.raises(FileFormatError, match=r"is not an \.npz archive") as err:
        read_npz(text, "Thing", max_version=1)
    _no_pickle_hint(err)

    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    with pytest.raises(FileFormatError, match="an empty file"):
        read_npz(empty, "Thing", max_version=1)

    npy = tmp_path / "single.npz"
    with open(npy, "wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(FileFormatError, match=r"single-array \.npy file"):
        read_npz(npy, "Thing", max_version=1)

    plain = tmp_path / "plain.npz"
    np.savez(plain, x=np.zeros(2), y=np.ones(1))
    with pytest.raises(FileFormatError, match=r"not a nimc_toolbox file .*holds x, y") as err:
        read_npz(plain, "Thing", max_version=1)
    _no_pickle_hint(err)

    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, x=np.array([{"a": 1}], dtype=object))
    with pytest.raises(FileFormatError, match="pickled Python objects") as err:
        read_npz(pickled, "Thing", max_version=1)
    _no_pickle_hint(err)

    other = tmp_path / "other.npz"
    np.savez(other, __header__=np.array(json.dumps({"format": "someone-else"})))
    with pytest.raises(FileFormatError, match=r"another format .*'someone-else'"):
        read_npz(other, "Thing", max_version=1)

    with pytest.raises(FileFormatError, match="is a folder"):
        read_npz(tmp_path, "Thing", max_version=1)
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_npz(tmp_path / "absent.npz", "Thing", max_version=1)


def test_read_npz_checks_kind_and_version(tmp_path):
    path = write_npz(tmp_path / "m.npz", "Other", 1, {}, {})
    with pytest.raises(FileFormatError, match="is a nimc_toolbox 'Other' file, not a 'Thing'"):
        read_npz(path, "Thing", max_version=1)
    newer = write_npz(tmp_path / "n.npz", "Thing", 4, {}, {})
    with pytest.raises(FileFormatError, match=r"version 4, written by a newer .* up to 2"):
        read_npz(newer, "Thing", max_version=2)


def test_read_npz_reports_corrupt_archives(tmp_path):
    good = write_npz(tmp_path / "m.npz", "Thing", 1, {}, {"a": np.arange(1000.0)})
    data = good.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(FileFormatError, match="corrupt or truncated") as err:
        read_npz(cut, "Thing", max_version=1)
    _no_pickle_hint(err)

    bad_header = tmp_path / "bad_header.npz"
    np.savez(bad_header, __header__=np.array('{"format": "nimc_toolbox", "version": NaN}'))
    with pytest.raises(FileFormatError, match="not valid JSON"):
        read_npz(bad_header, "Thing", max_version=1)
    damaged = tmp_path / "damaged.npz"
    np.savez(damaged, __header__=np.array('{"format": "nimc_toolbox", "kind": "Thing"}'))
    with pytest.raises(FileFormatError, match="header is damaged"):
        read_npz(damaged, "Thing", max_version=1)

    flipped = tmp_path / "flipped.npz"
    raw = bytearray(data)
    with zipfile.ZipFile(good) as zf:
        info = zf.getinfo("a.npy")
    start = info.header_offset + 30 + len(info.filename) + 200
    raw[start : start + 8] = b"\xff" * 8  # damage the data: the CRC no longer matches
    flipped.write_bytes(bytes(raw))
    with pytest.raises(FileFormatError, match="corrupt or truncated"):
        read_npz(flipped, "Thing", max_version=1)
