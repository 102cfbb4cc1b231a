"""Draw a docs page's figures by running its own Python snippets.

Runs the page's ```` ```python ```` blocks in order in one namespace (as a reader does)
and saves every figure a block opens as ``docs/<page>_<block>_<n>.png``, so the figure
on the page is what its code draws. From the repository root::

    PYTHONPATH=$PWD python docs/page_figures.py docs/own_plant.md

Sphinx does not read this file (only .md and .rst are sources).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def main(page: str) -> list[Path]:
    """Run the page's snippets; write and return the figures they open."""
    path = Path(page)
    blocks = re.findall(r"^```python\n(.*?)^```", path.read_text(), re.MULTILINE | re.DOTALL)
    namespace: dict = {}
    written = []
    for i, code in enumerate(blocks):
        exec(compile(code, f"{page} snippet {i}", "exec"), namespace)
        for n, number in enumerate(plt.get_fignums()):
            out = path.with_name(f"{path.stem}_{i}_{n}.png")
            plt.figure(number).savefig(out, dpi=80)
            written.append(out)
        plt.close("all")
    return written


if __name__ == "__main__":
    for out in main(sys.argv[1]):
        print(out)
