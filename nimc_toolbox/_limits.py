"""What a reader accepts before it allocates: sizes, counts, nesting.

Every reader of the package (``.fis``, ``.fll``, the ``.npz`` formats, the JSON files
of reports, sweeps and saved inverses) checks the sizes a file *declares* against
:data:`LIMITS` before it builds anything from them, so a small hostile file cannot
ask for gigabytes. A refusal is a :class:`~nimc_toolbox.exceptions.FileFormatError`
(or, inside the ``.fis`` / ``.fll`` parsers, an
:class:`~nimc_toolbox.exceptions.InvalidParameterError` with the line) that names the
file and the limit.

This module imports only the standard library and the package's exceptions.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .exceptions import FileFormatError

__all__ = ["LIMITS", "ReaderLimits", "load_json", "over_limit", "read_text_file"]


@dataclass(frozen=True)
class ReaderLimits:
    """The largest sizes the readers accept (each far above what the package writes).

    Attributes
    ----------
    text_bytes : int
        A text file (``.fis``, ``.fll``, JSON): 64 MiB.
    inputs : int
        Input variables of a fuzzy system: 64.
    terms : int
        Membership functions of one variable: 1000.
    rules : int
        Rules of a fuzzy system, or combinations of terms of an FBF grid: 2**16.
    resolution : int
        Points of a Mamdani output grid: 100,000.
    array_bytes : int
        One array of an ``.npz`` archive, decompressed: 1 GiB.
    archive_bytes : int
        All arrays of an ``.npz`` archive, decompressed: 2 GiB.
    members : int
        Entries of an ``.npz`` archive: 10,000.
    header_bytes : int
        The JSON header (metadata) of an ``.npz`` archive: 16 MiB.
    """

    text_bytes: int = 64 * 2**20
    inputs: int = 64
    terms: int = 1000
    rules: int = 2**16
    resolution: int = 100_000
    array_bytes: int = 2**30
    archive_bytes: int = 2 * 2**30
    members: int = 10_000
    header_bytes: int = 16 * 2**20


LIMITS = ReaderLimits()
"""The limits every reader applies."""


def over_limit(where: str, what: str, value: int, limit: str) -> str:
    """The message of a refusal: ``where``, what was declared and the limit by name."""
    return (
        f"{where}: {what} {value:,} is over the reader's limit {limit}="
        f"{getattr(LIMITS, limit):,} (nimc_toolbox refuses it before allocating anything)"
    )


def read_text_file(path: str | os.PathLike[str], what: str) -> str:
    """The UTF-8 text of ``path``, size checked first; typed errors naming the file.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    FileFormatError
        A folder, a file over :attr:`ReaderLimits.text_bytes`, or one that is not UTF-8.
    """
    p = Path(path)
    if p.is_dir():
        raise FileFormatError(f"{str(p)!r} is a folder, not {what}")
    try:
        size = p.stat().st_size
    except FileNotFoundError:
        raise FileNotFoundError(f"{str(p)!r}: no such file") from None
    if size > LIMITS.text_bytes:
        raise FileFormatError(over_limit(repr(str(p)), f"{what} of bytes", size, "text_bytes"))
    try:
        with open(p, "rb") as fh:
            raw = fh.read(LIMITS.text_bytes + 1)
    except OSError as exc:
        raise FileFormatError(f"{str(p)!r} cannot be read ({exc})") from None
    if len(raw) > LIMITS.text_bytes:  # grew while we looked, or a device
        raise FileFormatError(over_limit(repr(str(p)), f"{what} of bytes", len(raw), "text_bytes"))
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileFormatError(
            f"{str(p)!r} is not UTF-8 text (byte {exc.start}: {raw[exc.start : exc.start + 4]!r}); "
            f"{what} is UTF-8"
        ) from None


def load_json(text: str, where: str, **kwargs: Any) -> Any:
    """``json.loads`` whose failures (syntax, nesting, memory) are FileFormatErrors."""
    if len(text) > LIMITS.text_bytes:
        raise FileFormatError(over_limit(where, "JSON text of characters", len(text), "text_bytes"))
    try:
        return json.loads(text, **kwargs)
    except RecursionError:
        raise FileFormatError(
            f"{where}: the JSON is nested deeper than Python's JSON reader allows "
            "(about 1000 levels); no file of nimc_toolbox is"
        ) from None
    except MemoryError:
        raise FileFormatError(f"{where}: the JSON does not fit in memory") from None
    except ValueError as exc:
        raise FileFormatError(f"{where} is not valid JSON ({exc})") from None
