"""JIT compilation of CasADi functions with the system C compiler, cached on disk.

:func:`compile_function` writes the function's C code with CasADi's code generator,
compiles it into a shared library named by a hash of that code (and the compiler and
flags), and loads it with ``casadi.external``. A second run of the same function finds
the library and does not recompile. The cache is ``$NIMC_CACHE_DIR`` or
``~/.cache/nimc_toolbox/jit``; without a C compiler (``$CC``, ``gcc``, ``cc``) the
function returns None and the caller interprets the function with CasADi's VM.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import casadi as ca

__all__ = ["FLAGS", "c_compiler", "cache_directory", "cached_library", "compile_function"]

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
    try:
        source = generated_source(f)
    except RuntimeError:
        return None
    key = hashlib.sha256("\0".join([source, cc, *FLAGS]).encode()).hexdigest()[:20]
    lib, _ = cached_library(f"{f.name()}_{key}.so", {f"{f.name()}.c": source}, cc, [FLAGS])
    return None if lib is None else ca.external(f.name(), str(lib))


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
        If the cache folder cannot be written.
    """
    folder = cache_directory()
    lib = folder / lib_name
    if lib.exists():
        return lib, ""
    folder.mkdir(parents=True, exist_ok=True)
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
                os.replace(out, lib)
                return lib, ""
            errors = done.stderr
    return None, errors
