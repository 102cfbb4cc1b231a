"""The package's file layer: checked destinations, atomic writes, strict JSON, one npz format.

Everything nimc_toolbox writes goes through here, so every file

* is checked *before* a long computation (:func:`check_destination`): the folder exists
  and is writable, and an existing file is only replaced when asked (``overwrite=True``);
* appears atomically (:func:`atomic_path`): it is written to a temporary file in the
  same folder and moved into place with :func:`os.replace`, so an error or Ctrl-C
  half-way leaves the old file (or no file) and never a truncated one;
* is standard JSON when it is text (:func:`strict_json`: NaN and infinity become
  ``null``, never the ``NaN`` / ``Infinity`` tokens other JSON readers refuse);
* is one versioned, pickle-free format family when it holds arrays
  (:func:`write_npz` / :func:`read_npz`): an ``.npz`` archive whose ``__header__`` entry
  is the JSON ``{"format": "nimc_toolbox", "kind": ..., "version": ..., "meta": ...}``.

This module imports only the standard library, numpy and the package's exceptions.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import stat
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ._folders import (
    MARKER,
    check_folder_destination,
    discard_stage,
    new_stage,
    publish_directory,
)
from ._limits import LIMITS, load_json, over_limit
from .exceptions import FileFormatError, InvalidParameterError

__all__ = [
    "FORMAT",
    "REPORT_MARKER",
    "atomic_path",
    "check_destination",
    "check_folder_destination",
    "check_npz_content",
    "discard_stage",
    "new_stage",
    "open_npz",
    "publish_directory",
    "read_npz",
    "read_npz_header",
    "strict_json",
    "write_npz",
    "write_text_atomic",
]

FORMAT = "nimc_toolbox"
"""The ``format`` field of every npz header this package writes."""

_HEADER = "__header__"
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # local file header, empty archive
_NPY_MAGIC = b"\x93NUMPY"
_RESERVED = frozenset({"file", "allow_pickle"})  # numpy.savez's own keyword arguments


def _as_path(path: Any, name: str = "path") -> Path:
    if isinstance(path, str | os.PathLike) and not isinstance(path, bytes):
        text = os.fspath(path)
        if isinstance(text, str) and text:
            return Path(text)
    raise InvalidParameterError(
        f"{name} must be a non-empty str or os.PathLike, got {path!r} ({type(path).__name__})"
    )


def _check_overwrite(overwrite: Any) -> bool:
    if not isinstance(overwrite, bool | np.bool_):
        raise InvalidParameterError(
            f"overwrite must be True or False, got {overwrite!r} ({type(overwrite).__name__})"
        )
    return bool(overwrite)


def check_destination(
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    suffix: str | None = None,
    is_dir: bool = False,
) -> Path:
    """Check that ``path`` can be written, before any long computation.

    Parameters
    ----------
    path : str or path-like
        The file (or, with ``is_dir=True``, the folder) to be written.
    overwrite : bool, default False
        Allow replacing an existing file (or an existing non-empty folder).
    suffix : str, optional
        Appended to the file name when the name does not already end with it
        (``".npz"``; a missing leading dot is added).
    is_dir : bool, default False
        The destination is a folder: it may exist (as a folder) and be empty, or be
        non-empty with ``overwrite=True``; otherwise it must not exist yet.

    Returns
    -------
    pathlib.Path
        ``path``, with ``suffix`` appended if it was missing.

    Raises
    ------
    InvalidParameterError
        Naming ``path``: the parent folder is missing, is not a folder or is not
        writable; the path is a folder where a file is expected (or a file where a
        folder is); or the destination exists and ``overwrite`` is False.
    """
    p = _as_path(path)
    overwrite = _check_overwrite(overwrite)
    if not isinstance(is_dir, bool | np.bool_):
        raise InvalidParameterError(f"is_dir must be True or False, got {is_dir!r}")
    if suffix is not None:
        if not isinstance(suffix, str) or suffix in ("", "."):
            raise InvalidParameterError(f"suffix must be a non-empty str, got {suffix!r}")
        if not suffix.startswith("."):
            suffix = "." + suffix
        if not p.name.endswith(suffix):
            p = p.with_name(p.name + suffix)
    parent = p.parent
    if not parent.exists():
        raise InvalidParameterError(f"path {str(p)!r}: the folder {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise InvalidParameterError(f"path {str(p)!r}: {str(parent)!r} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InvalidParameterError(f"path {str(p)!r}: the folder {str(parent)!r} is not writable")
    if is_dir:
        if p.exists() and not p.is_dir():
            raise InvalidParameterError(f"path {str(p)!r} is a file, but a folder is expected here")
        if p.is_dir() and any(p.iterdir()) and not overwrite:
            raise InvalidParameterError(
                f"path {str(p)!r} is a folder that is not empty; pass overwrite=True to "
                "write into it (files of the same names are replaced)"
            )
        return p
    if p.is_dir():
        raise InvalidParameterError(f"path {str(p)!r} is a folder, but a file is expected here")
    if (p.exists() or p.is_symlink()) and not overwrite:
        raise InvalidParameterError(
            f"path {str(p)!r} already exists; pass overwrite=True to replace it"
        )
    return p


def _new_temp(target: Path) -> Path:
    """Create an empty temporary file next to ``target`` (mode from the umask), return it.

    Its name ends with the target's suffix, so writers that append a suffix (numpy's
    ``savez``) leave the name alone.
    """
    for _ in range(100):
        tmp = target.with_name(f".{target.name}.{secrets.token_hex(6)}.tmp{target.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(f"could not create a temporary file next to {str(target)!r}")


def _fsync(path: Path) -> None:
    with contextlib.suppress(OSError), open(path, "rb") as fh:
        os.fsync(fh.fileno())


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, overwrite: bool = False) -> Iterator[Path]:
    """Write a file atomically: yield a temporary path, move it onto ``path`` on success.

    Parameters
    ----------
    path : str or path-like
        The final file.
    overwrite : bool, default False
        Allow replacing an existing file. Without it an existing file is refused both
        on entry and at the final move (a file that appeared meanwhile is not clobbered
        where the file system supports hard links).

    Yields
    ------
    pathlib.Path
        A new, empty file in the same folder as ``path``, with the same suffix; write
        the content there (and close it) inside the ``with`` block.

    Raises
    ------
    InvalidParameterError
        As :func:`check_destination`.

    Notes
    -----
    On success the temporary file is flushed to disk and renamed onto ``path`` with
    :func:`os.replace` (atomic on POSIX and Windows); a replaced file's permission bits
    are kept. On any exception, ``KeyboardInterrupt`` included, the temporary file is
    removed, the exception propagates, and an old file at ``path`` is untouched.
    """
    target = check_destination(path, overwrite=overwrite)
    tmp = _new_temp(target)
    try:
        yield tmp
        _fsync(tmp)
        if overwrite:
            with contextlib.suppress(OSError):
                os.chmod(tmp, stat.S_IMODE(os.stat(target).st_mode))
            os.replace(tmp, target)
        else:
            _move_no_clobber(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _move_no_clobber(tmp: Path, target: Path) -> None:
    try:
        os.link(tmp, target)  # fails if target exists: no race with another writer
    except FileExistsError:
        raise InvalidParameterError(
            f"path {str(target)!r} already exists (it appeared while writing); pass "
            "overwrite=True to replace it"
        ) from None
    except OSError:  # no hard links here (some network or FAT file systems)
        if target.exists():
            raise InvalidParameterError(
                f"path {str(target)!r} already exists; pass overwrite=True to replace it"
            ) from None
        os.replace(tmp, target)
    else:
        os.unlink(tmp)


def write_text_atomic(path: str | os.PathLike[str], text: str, *, overwrite: bool = False) -> Path:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` atomically.

    Parameters
    ----------
    path : str or path-like
    text : str
    overwrite : bool, default False
        Allow replacing an existing file.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    if not isinstance(text, str):
        raise InvalidParameterError(f"text must be a str, got {type(text).__name__}")
    target = check_destination(path, overwrite=overwrite)
    with atomic_path(target, overwrite=overwrite) as tmp:
        tmp.write_bytes(text.encode("utf-8"))
    return target


def _clean(obj: Any) -> Any:
    """``obj`` with numpy values made Python values and NaN/inf made None, recursively."""
    if isinstance(obj, float | np.floating):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, str | type(None)):
        return obj
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):  # complex, datetime, ...: let json's default decide
        return obj.item()
    if isinstance(obj, Mapping):
        return {_key(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return obj


def _key(k: Any) -> Any:
    """A dict key as JSON writes it (so mixed keys can be sorted); other types unchanged."""
    if isinstance(k, np.generic):
        k = k.item()
    if isinstance(k, bool) or k is None:
        return json.dumps(k)  # "true", "false", "null", as json.dumps would
    if isinstance(k, int):
        return str(k)
    if isinstance(k, float):
        return repr(k) if math.isfinite(k) else str(k)  # "nan", "inf": no NaN token
    return k


def strict_json(obj: Any, **dumps_kwargs: Any) -> str:
    """``json.dumps`` that writes only standard JSON: NaN and infinity become ``null``.

    numpy scalars and arrays are converted to Python numbers and lists first (so
    ``np.float64(nan)`` is ``null`` too), recursively through dicts, lists and tuples;
    whatever a ``default=`` function returns is cleaned the same way.

    Parameters
    ----------
    obj : object
    **dumps_kwargs
        Passed to :func:`json.dumps` (``indent``, ``sort_keys``, ``default``, ...), except
        ``allow_nan``, which is always False.

    Returns
    -------
    str
    """
    if "allow_nan" in dumps_kwargs:
        raise InvalidParameterError("strict_json always uses allow_nan=False; do not pass it")
    default = dumps_kwargs.pop("default", None)
    if default is not None:
        user_default = default

        def default(o: Any) -> Any:
            return _clean(user_default(o))

    return json.dumps(_clean(obj), allow_nan=False, default=default, **dumps_kwargs)


def _strict_constant(token: str) -> Any:
    raise ValueError(f"non-standard JSON constant {token}")


def write_npz(
    path: str | os.PathLike[str],
    kind: str,
    version: int,
    meta: dict,
    arrays: dict[str, np.ndarray],
    *,
    overwrite: bool = False,
) -> Path:
    """Write arrays and metadata as a versioned nimc_toolbox ``.npz`` archive, atomically.

    Parameters
    ----------
    path : str or path-like
        Destination; ``.npz`` is appended when missing.
    kind : str
        What the file holds (e.g. ``"FBFRegressor"``); :func:`read_npz` checks it.
    version : int
        Version of this kind's layout, >= 1; :func:`read_npz` refuses newer ones.
    meta : dict
        JSON-able metadata (written with :func:`strict_json`: NaN and inf become null;
        keep non-finite numbers in ``arrays`` if they must survive).
    arrays : dict of str to numpy.ndarray
        The arrays; names must not start with ``"__"``; no object arrays (no pickle).
    overwrite : bool, default False
        Allow replacing an existing file.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    target = check_destination(path, overwrite=overwrite, suffix=".npz")
    if not isinstance(kind, str) or not kind:
        raise InvalidParameterError(f"kind must be a non-empty str, got {kind!r}")
    if isinstance(version, bool) or not isinstance(version, int | np.integer) or version < 1:
        raise InvalidParameterError(f"version must be an integer >= 1, got {version!r}")
    if not isinstance(meta, Mapping):
        raise InvalidParameterError(f"meta must be a dict, got {type(meta).__name__}")
    if not isinstance(arrays, Mapping):
        raise InvalidParameterError(f"arrays must be a dict, got {type(arrays).__name__}")
    out: dict[str, np.ndarray] = {}
    for name, value in arrays.items():
        if (
            not isinstance(name, str)
            or not name
            or name.startswith("__")
            or "/" in name
            or name in _RESERVED
        ):
            raise InvalidParameterError(
                f"array names must be non-empty str without '/', not starting with '__' "
                f"and not {sorted(_RESERVED)}, got {name!r}"
            )
        arr = np.asarray(value)
        if arr.dtype.hasobject:
            raise InvalidParameterError(
                f"array {name!r} has dtype object, which would need pickle; convert it to "
                "a numeric or string array"
            )
        out[name] = arr
    header = strict_json(
        {"format": FORMAT, "kind": kind, "version": int(version), "meta": dict(meta)}
    )
    with atomic_path(target, overwrite=overwrite) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{_HEADER: np.array(header)}, **out)
    return target


def open_npz(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """All arrays of an ``.npz`` archive, loaded without pickle; typed errors otherwise.

    Unlike :func:`read_npz` this does not require a nimc_toolbox header: a reader of an
    older layout (an archive without ``__header__``) looks at the arrays first and
    passes the others on to :func:`check_npz_content`.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    dict of str to numpy.ndarray
        Every entry of the archive (``__header__`` included if present), loaded in
        full; the file is closed.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    FileFormatError
        Saying what the file is if it is not a readable, pickle-free npz archive.
    """
    p = _as_path(path)
    if p.is_dir():
        raise FileFormatError(f"{str(p)!r} is a folder, not an .npz file")
    if not p.exists():
        raise FileNotFoundError(f"{str(p)!r}: no such file")
    with open(p, "rb") as fh:
        head = fh.read(8)
    if head.startswith(_NPY_MAGIC):
        raise FileFormatError(
            f"{str(p)!r} is a single-array .npy file, not an .npz archive written by nimc_toolbox"
        )
    if not head.startswith(_ZIP_MAGIC):
        what = "an empty file" if not head else f"it starts with {head!r}"
        raise FileFormatError(
            f"{str(p)!r} is not an .npz archive ({what}; an npz file is a zip archive)"
        )
    _check_declared_sizes(p)
    out: dict[str, np.ndarray] = {}
    try:
        with np.load(p, allow_pickle=False) as data:
            for name in data.files:
                try:
                    out[name] = np.array(data[name])
                except ValueError as err:
                    if "pickle" in str(err):
                        raise FileFormatError(
                            f"{str(p)!r}: entry {name!r} holds pickled Python objects; "
                            "nimc_toolbox files never do, so this file was not written by "
                            "nimc_toolbox and is not loaded"
                        ) from None
                    raise
    except FileFormatError:
        raise
    except MemoryError:
        raise FileFormatError(f"{str(p)!r}: its arrays do not fit in memory") from None
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError) as err:
        raise FileFormatError(
            f"{str(p)!r} is a corrupt or truncated .npz archive ({type(err).__name__}: {err})"
        ) from None
    return out


def _check_declared_sizes(p: Path) -> None:
    """Refuse an archive whose entries declare more than :data:`LIMITS` allows, unread."""
    where = repr(str(p))
    try:
        with zipfile.ZipFile(p) as zf:
            infos = zf.infolist()
            if len(infos) > LIMITS.members:
                raise FileFormatError(over_limit(where, "entries", len(infos), "members"))
            total = 0
            for info in infos:
                name = f"entry {info.filename!r} of"
                if info.file_size > LIMITS.array_bytes:
                    raise FileFormatError(
                        over_limit(
                            where, f"{name} decompressed bytes", info.file_size, "array_bytes"
                        )
                    )
                total += info.file_size
                if total > LIMITS.archive_bytes:
                    raise FileFormatError(
                        over_limit(where, "decompressed bytes of", total, "archive_bytes")
                    )
                if not info.filename.endswith(".npy"):
                    continue
                with zf.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    shape, _, dtype = _read_npy_header(fh, version)
                    declared = math.prod(shape) * dtype.itemsize
                    room = info.file_size - fh.tell()
                if declared > LIMITS.array_bytes:
                    raise FileFormatError(
                        over_limit(where, f"{name} array bytes", declared, "array_bytes")
                    )
                if declared > room and not dtype.hasobject:
                    raise FileFormatError(
                        f"{where}: entry {info.filename!r} declares shape {shape} "
                        f"({declared:,} bytes) but holds {room:,}: the file is damaged"
                    )
    except FileFormatError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError) as err:
        raise FileFormatError(
            f"{where} is a corrupt or truncated .npz archive ({type(err).__name__}: {err})"
        ) from None


def _read_npy_header(fh: Any, version: tuple[int, int]) -> tuple[tuple[int, ...], bool, np.dtype]:
    if version == (1, 0):
        return np.lib.format.read_array_header_1_0(fh, max_header_size=LIMITS.header_bytes)
    if version == (2, 0):
        return np.lib.format.read_array_header_2_0(fh, max_header_size=LIMITS.header_bytes)
    raise ValueError(f"unsupported .npy format version {version}")


def _parse_header(p: str, arrays: dict[str, np.ndarray]) -> dict:
    if _HEADER not in arrays:
        names = ", ".join(sorted(arrays)) or "nothing"
        raise FileFormatError(
            f"{p!r} is an .npz archive but not a nimc_toolbox file (no {_HEADER!r} entry; "
            f"it holds {names})"
        )
    raw = arrays[_HEADER]
    if raw.shape != () or raw.dtype.kind != "U":
        raise FileFormatError(f"{p!r}: its {_HEADER!r} entry is not a JSON string")
    header = load_json(str(raw), f"{p!r}: its {_HEADER!r} entry", parse_constant=_strict_constant)
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        fmt = header.get("format") if isinstance(header, dict) else None
        raise FileFormatError(
            f"{p!r} is an .npz archive of another format ({fmt!r}), not a nimc_toolbox file"
        )
    version = header.get("version")
    if (
        not isinstance(header.get("kind"), str)
        or isinstance(version, bool)
        or not isinstance(version, int)
        or version < 1
        or not isinstance(header.get("meta"), dict)
    ):
        raise FileFormatError(
            f"{p!r}: its nimc_toolbox header is damaged (kind, version or meta missing or "
            f"of the wrong type): {header!r}"
        )
    return header


def read_npz_header(path: str | os.PathLike[str]) -> dict:
    """The header of a nimc_toolbox ``.npz`` file: ``format``, ``kind``, ``version``, ``meta``.

    Use it to find which version of a kind a file is before :func:`read_npz`.

    Raises
    ------
    FileFormatError
        As :func:`read_npz` (except that any kind and version are accepted).
    """
    return _parse_header(str(path), open_npz(path))


def read_npz(
    path: str | os.PathLike[str], kind: str, *, max_version: int
) -> tuple[dict, dict[str, np.ndarray]]:
    """Read a file written by :func:`write_npz`, checking its format, kind and version.

    Parameters
    ----------
    path : str or path-like
    kind : str
        The kind expected.
    max_version : int
        The newest version of ``kind`` the caller understands.

    Returns
    -------
    meta : dict
        The metadata as written.
    arrays : dict of str to numpy.ndarray
        The arrays (loaded in full; the file is closed).

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    FileFormatError
        Saying what the file is: not an npz archive, an npz archive that nimc_toolbox did
        not write, a nimc_toolbox file of another kind, one of a newer version than
        ``max_version``, or a truncated or corrupt one. Pickled content is never loaded.
    """
    arrays = open_npz(path)
    return check_npz_content(str(path), arrays, kind, max_version)


def check_npz_content(
    path_str: str, arrays: dict[str, np.ndarray], kind: str, max_version: int
) -> tuple[dict, dict[str, np.ndarray]]:
    """:func:`read_npz` on the arrays :func:`open_npz` loaded.

    Parameters
    ----------
    path_str : str
        The file's name, for the messages.
    arrays : dict of str to numpy.ndarray
        What :func:`open_npz` returned; its ``__header__`` entry is removed (in place)
        once the header is accepted.
    kind : str
        The kind expected.
    max_version : int
        The newest version of ``kind`` the caller understands.

    Returns
    -------
    meta : dict
        The header's metadata.
    arrays : dict of str to numpy.ndarray
        ``arrays`` without ``__header__``.

    Raises
    ------
    FileFormatError
        As :func:`read_npz`: no or a damaged header, another format or kind, or a
        version newer than ``max_version``.
    """
    p = path_str
    header = _parse_header(p, arrays)
    if header["kind"] != kind:
        raise FileFormatError(
            f"{p!r} is a nimc_toolbox {header['kind']!r} file, not a {kind!r} file"
        )
    if header["version"] > max_version:
        raise FileFormatError(
            f"{p!r} is a {kind!r} file of format version {header['version']}, written by a "
            f"newer nimc_toolbox; this one reads versions up to {max_version}: upgrade "
            "nimc_toolbox to load it"
        )
    del arrays[_HEADER]
    return header["meta"], arrays


# ------------------------------------------------------------------ folders written whole
# (in ._folders: the ownership manifest, publishing and recovery)

REPORT_MARKER = MARKER
"""The manifest in every folder :func:`publish_directory` wrote: the folder is ours."""


_open_npz = open_npz  # the private names of earlier releases
_checked_content = check_npz_content
