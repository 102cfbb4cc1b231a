"""The reports' HTML: a small Markdown-to-HTML conversion with the figures embedded."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

__all__ = ["image_link", "markdown_to_html"]

_STYLE = (
    "body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:"
    "collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 6px;font-size:90%}"
    "img{max-width:100%}"
)


def image_link(alt: str, target: str) -> str:
    """A Markdown image line whose target may hold spaces (``<...>``, as CommonMark asks).

    ``![nominal + sensor](nominal + sensor.png)`` is no image in CommonMark (a link
    destination cannot hold spaces unless written in angle brackets).
    """
    return f"![{alt}](<{target}>)" if re.search(r"[\s()<>]", target) else f"![{alt}]({target})"


def _inline(text: str) -> str:
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))


def markdown_to_html(md: str, base: Path, title: str) -> str:
    """Convert the reports' Markdown (headings, tables, images, lists, paragraphs) to HTML.

    Parameters
    ----------
    md : str
        The report's Markdown.
    base : pathlib.Path
        The folder the images' relative paths start from (they are embedded as base64).
    title : str
        The page title.

    Returns
    -------
    str
        A self-contained HTML page.
    """
    body: list[str] = []
    rows: list[str] = []

    def flush() -> None:
        if rows:
            cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]
            head = "".join(f"<th>{_inline(c)}</th>" for c in cells[0])
            data = "".join(
                "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in cells[2:]
            )
            body.append(f"<table><tr>{head}</tr>{data}</table>")
            rows.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            rows.append(line)
            continue
        flush()
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line[level:].strip())}</h{level}>")
        elif m := re.match(r"!\[(.*)\]\((?:<(.*)>|(.*))\)", line):
            data = base64.b64encode((base / (m[2] or m[3])).read_bytes()).decode()
            body.append(
                f'<p><img alt="{html.escape(m[1])}" src="data:image/png;base64,{data}"></p>'
            )
        elif line.startswith("- "):
            body.append(f"<ul><li>{_inline(line[2:])}</li></ul>")
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    flush()
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{_STYLE}</style></head><body>{''.join(body)}</body></html>"
    )
