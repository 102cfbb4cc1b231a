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
from pathlib import Path

import casadi as ca

__all__ = ["FLAGS", "c_compiler", "cache_directory", "compile_function"]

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
    folder = cache_directory()
    lib = folder / f"{f.name()}_{key}.so"
    if not lib.exists():
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            src = Path(tmp) / f"{f.name()}.c"
            src.write_text(source)
            out = Path(tmp) / lib.name
            done = subprocess.run(
                [cc, *FLAGS, "-o", str(out), str(src), "-lm"],
                capture_output=True,
                text=True,
                check=False,
            )
            if done.returncode != 0:
                return None
            os.replace(out, lib)  # atomic: a concurrent run sees all of it or nothing
    return ca.external(f.name(), str(lib))
