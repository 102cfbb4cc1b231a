"""JIT compilation of CasADi functions with the system C compiler, cached on disk.

:func:`compile_function` writes the function's C code with CasADi's code generator,
compiles it into a shared library named by a hash of that code (and the compiler and
flags), and loads it with ``casadi.external``. A second run of the same function finds
the library and does not recompile. The cache is ``$NIMC_CACHE_DIR`` or
``~/.cache/nimc_toolbox/jit``; without a C compiler (``$CC``, ``gcc``, ``cc``) the
function returns None and the caller interprets the function with CasADi's VM.

Nothing in the cache is trusted blindly (:func:`verified_library`): the folder must be
the user's own and not writable by others (it is created with mode 0700), each library
is written with mode 0700 beside a ``.sha256`` file recording its content hash at build
time, and before a library is loaded its owner, permissions and hash are checked. A
library that fails (truncated, replaced, planted by someone else) is removed and built
again; a cache that cannot be used at all (read-only, a file, someone else's folder)
gives a :class:`~nimc_toolbox.exceptions.CompileCacheWarning` and the caller runs
another engine, whatever ``jit`` says.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import os
import shutil
import stat
import subprocess
import tempfile
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import casadi as ca

from ..exceptions import CompileCacheWarning

__all__ = [
    "FLAGS",
    "c_compiler",
    "cache_directory",
    "cached_library",
    "compile_function",
    "verified_library",
]

FLAGS = ("-O2", "-fPIC", "-shared")
"""Compiler flags of the JIT (``-O2``: measured in ``benchmarks/bench_compiled.py``)."""


def c_compiler() -> str | None:
    """The C compiler the JIT uses: ``$CC``, else ``gcc``, else ``cc``; None if none."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name:
            path = shutil.which(name)
            if path:
                return path
    return None


def cache_directory() -> Path:
    """Where compiled libraries are kept (``$NIMC_CACHE_DIR`` or ``~/.cache/nimc_toolbox/jit``)."""
    root = os.environ.get("NIMC_CACHE_DIR")
    return Path(root) if root else Path.home() / ".cache" / "nimc_toolbox" / "jit"


def generated_source(f: ca.Function) -> str:
    """The self-contained C source CasADi generates for ``f``."""
    cg = ca.CodeGenerator(f"{f.name()}.c", {"with_header": False})
    cg.add(f)
    return cg.dump()


def compile_function(f: ca.Function) -> ca.Function | None:
    """``f`` compiled to machine code, from the cache when it was compiled before.

    Parameters
    ----------
    f : casadi.Function
        Any function CasADi can generate C for (SX, or MX without external solvers).

    Returns
    -------
    casadi.Function or None
        The compiled function (same inputs and outputs), or None when there is no C
        compiler or CasADi cannot generate code for ``f`` (e.g. it calls CVODES).
    """
    cc = c_compiler()
    if cc is None:
        return None
    hit = _SOURCES.get(id(f))
    if hit is None or hit[0] is not f:
        try:
            source = generated_source(f)
        except RuntimeError:
            return None
        key = hashlib.sha256("\0".join([source, cc, *FLAGS]).encode()).hexdigest()[:20]
        if len(_SOURCES) >= 32:
            _SOURCES.pop(next(iter(_SOURCES)))
        hit = _SOURCES[id(f)] = (f, f"{f.name()}_{key}.so", source)  # f kept: its id stays
    _, name, source = hit
    path = cache_directory() / name
    stamp = _stamp(path)
    loaded = _LOADED.get(str(path))
    if stamp is not None and loaded is not None and loaded[0] == stamp:
        return loaded[1]  # verified and loaded before, and no file changed since
    try:
        lib, _ = cached_library(name, {f"{f.name()}.c": source}, cc, [FLAGS])
    except OSError as exc:
        _warn(f"the JIT cache {str(cache_directory())!r} cannot be used ({exc})")
        return None
    if lib is None:
        return None
    stamp = _stamp(lib)
    private = _private_copy(lib) if stamp is not None else None
    try:
        compiled = ca.external(f.name(), str(lib if private is None else private))
    except RuntimeError as exc:
        _warn(f"the JIT library {str(lib)!r} did not load ({str(exc)[:200]})")
        return None
    if private is not None:
        if len(_LOADED) >= 16:
            _LOADED.pop(next(iter(_LOADED)))
        _LOADED[str(lib)] = (stamp, compiled)
    return compiled


_PRIVATE: list[str] = []


def _private_copy(lib: Path) -> Path | None:
    """A copy of the verified ``lib`` in this process's own folder, loaded instead of it.

    A library kept loaded must not be rewritten under it (a truncated mapping faults when
    it is touched, even by the unload), and the cache's file may be: so the process loads
    a copy no one else writes, under a name of its own (the loader would hand back an
    old mapping for a name it has seen). The copy's hash is checked against the record.
    None where it cannot be made (the library is then loaded from the cache for this run
    only, as before).
    """
    try:
        if not _PRIVATE:
            folder = tempfile.mkdtemp(prefix="nimc-jit-")
            atexit.register(shutil.rmtree, folder, ignore_errors=True)
            _PRIVATE.append(folder)
        target = Path(_PRIVATE[0]) / f"{len(os.listdir(_PRIVATE[0]))}_{lib.name}"
        shutil.copyfile(lib, target)
        expected = lib.with_name(lib.name + ".sha256").read_text(encoding="ascii").strip()
        if _sha256(target) != expected:
            target.unlink()
            return None
        return target
    except OSError:
        return None


def _stamp(lib: Path) -> tuple | None:
    """What identifies the files behind a loaded library: folder, library, hash record."""
    try:
        return tuple(
            (st.st_dev, st.st_ino, st.st_mode, st.st_uid, st.st_size, st.st_mtime_ns)
            for st in (
                os.lstat(lib.parent),
                os.lstat(lib),
                os.lstat(lib.with_name(lib.name + ".sha256")),
            )
        )
    except OSError:
        return None


_SOURCES: dict[int, tuple[ca.Function, str, str]] = {}
"""The generated C of functions compiled in this process, with the library's name: a
loop chunk shared by many runs (a tuner's PID-FLC candidates) is generated and hashed
once."""

_LOADED: dict[str, tuple[tuple, ca.Function]] = {}
"""Libraries loaded in this process, by path, with the stat of their folder, file and
hash record when they were verified (:func:`verified_library`) and loaded: a run whose
library's files are unchanged (same inode, size, mode, owner, modification time) takes
the loaded one without hashing the file again and reloading it (about 28 ms a run of a
tuner's candidates); any change, e.g. a truncated or replaced file, verifies and loads
it anew. What is loaded is a private copy (:func:`_private_copy`), so a rewrite of the
cache's file cannot fault the mapping this process keeps."""


def _warn(text: str) -> None:
    warnings.warn(
        f"{text}; running the function with CasADi's virtual machine instead",
        CompileCacheWarning,
        stacklevel=3,
    )


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _private(path: Path, what: str) -> None:
    """Refuse (OSError) a file or folder that is not ours or that others may write."""
    st = os.lstat(path)
    if stat.S_ISLNK(st.st_mode):
        raise OSError(f"{what} {str(path)!r} is a symbolic link")
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        raise OSError(f"{what} {str(path)!r} belongs to another user")
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise OSError(f"{what} {str(path)!r} may be written by other users")


def _cache_folder() -> Path:
    folder = cache_directory()
    if not folder.exists():
        folder.mkdir(parents=True, mode=0o700)
    if not folder.is_dir():
        raise NotADirectoryError(f"{str(folder)!r} is not a folder")
    _private(folder, "the cache folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PermissionError(f"the cache folder {str(folder)!r} is not writable")
    return folder


def verified_library(lib: Path) -> bool:
    """Whether the cached library ``lib`` is the one this user built: owner, mode, hash.

    The hash is the one recorded beside it (``lib`` + ``.sha256``) when it was built. A
    library without it, or whose content differs (truncated, replaced), is not loaded.
    """
    record = lib.with_name(lib.name + ".sha256")
    try:
        _private(lib, "the cached library")
        _private(record, "the hash record")
        expected = record.read_text(encoding="ascii").strip()
        return len(expected) == 64 and _sha256(lib) == expected
    except (OSError, ValueError):
        return False


def cached_library(
    lib_name: str, files: Mapping[str, str], cc: str, flag_sets: Sequence[Sequence[str]]
) -> tuple[Path | None, str]:
    """The shared library ``lib_name`` in the cache, compiled from ``files`` if it is not there.

    The files are written to a temporary folder inside the cache and the ``.c`` ones
    compiled together with each set of flags in turn until one succeeds; the library is
    moved into place atomically (a concurrent run sees all of it or nothing).

    Parameters
    ----------
    lib_name : str
        File name of the library; it should carry a hash of everything that made it.
    files : mapping of str to str
        File name -> text (headers too).
    cc : str
        The C compiler.
    flag_sets : sequence of sequences of str
        Flags to try, in order (``-lm`` is added).

    Returns
    -------
    (pathlib.Path or None, str)
        The library and "", or None and the compiler's last error output.

    Raises
    ------
    OSError
        If the cache folder cannot be used: missing and not creatable, read-only, not a
        folder, someone else's or writable by others.

    Notes
    -----
    A library already in the cache is returned only if :func:`verified_library`
    accepts it; otherwise it is removed and compiled again, with a
    :class:`~nimc_toolbox.exceptions.CompileCacheWarning` unless it has no hash record
    at all (a library of an earlier release: quietly rebuilt, never loaded).
    """
    folder = _cache_folder()
    lib = folder / lib_name
    record = lib.with_name(lib.name + ".sha256")
    if lib.exists() or lib.is_symlink():
        if verified_library(lib):
            return lib, ""
        if record.exists() or record.is_symlink():  # (no record: built by an older release)
            warnings.warn(
                f"the cached library {str(lib)!r} is not the one built here (its hash, owner or "
                "permissions differ); it is removed and compiled again",
                CompileCacheWarning,
                stacklevel=2,
            )
        for stale in (lib, record):
            with contextlib.suppress(FileNotFoundError):
                stale.unlink()
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        for name, text in files.items():
            (Path(tmp) / name).write_text(text)
        out = Path(tmp) / lib.name
        sources = [str(Path(tmp) / name) for name in files if name.endswith(".c")]
        errors = ""
        for flags in flag_sets:
            done = subprocess.run(
                [cc, *flags, "-o", str(out), *sources, "-lm"],
                capture_output=True,
                text=True,
                check=False,
            )
            if done.returncode == 0:
                os.chmod(out, 0o700)
                digest = Path(tmp) / "hash"
                digest.write_text(_sha256(out) + "\n", encoding="ascii")
                os.chmod(digest, 0o600)
                os.replace(digest, record)  # the record first: a library without one is refused
                os.replace(out, lib)
                return lib, ""
            errors = done.stderr
    return None, errors
