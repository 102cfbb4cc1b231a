"""Marked blocks of a Markdown file: ``<!-- nimc:NAME -->`` ... ``<!-- /nimc:NAME -->``.

Generated text (the README's reproduction figures, the docs' tables) lives between a
pair of marker comments, on their own lines for a block or inside a line for a figure
in a sentence; everything outside the markers is left as written.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

from ...exceptions import InvalidParameterError

__all__ = ["fill_marked", "marked_blocks"]


def _pattern(name: str) -> re.Pattern[str]:
    return re.compile(
        rf"(<!-- nimc:{re.escape(name)} -->)(.*?)(<!-- /nimc:{re.escape(name)} -->)", re.DOTALL
    )


def marked_blocks(text: str) -> dict[str, str]:
    """The content between each pair of markers found in ``text``.

    Parameters
    ----------
    text : str

    Returns
    -------
    dict of str to str
        Marker name -> its content (as written, without the markers).
    """
    found = re.findall(r"<!-- nimc:([\w.-]+) -->", text)
    out = {}
    for name in found:
        m = _pattern(name).search(text)
        if m:
            out[name] = m[2]
    return out


def fill_marked(text: str, blocks: Mapping[str, str]) -> str:
    """``text`` with every marked block replaced by ``blocks[name]``.

    Parameters
    ----------
    text : str
    blocks : mapping of str to str
        Marker name -> the text to put between its markers.

    Returns
    -------
    str

    Raises
    ------
    InvalidParameterError
        If ``text`` has a marker that ``blocks`` does not render.
    """
    for name in marked_blocks(text):
        if name not in blocks:
            raise InvalidParameterError(
                f"the text has the marker {name!r}; blocks renders {sorted(blocks)}"
            )
        body = blocks[name]
        text = _pattern(name).sub(lambda m, b=body: m[1] + b + m[3], text)
    return text
