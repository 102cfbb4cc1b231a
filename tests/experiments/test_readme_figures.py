"""The README's and the docs' reproduction figures are the snapshot's, rendered.

``tests/data/reproduction_results.json`` is the snapshot of the full ``nimc reproduce``
the README quotes (``test_reproduction_rows.py`` reruns one row per plant against it).
Every marked block of the README and of ``docs/reproducing.md`` must be what
:func:`readme_blocks` renders from it: an edit by hand, or a snapshot refreshed without
refreshing the text, fails here.
"""

import json
from pathlib import Path

import pytest

from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.experiments.reproduction import _readme_blocks
from nimc_toolbox.experiments.reproduction._magnitude_search import docs_blocks, load_search
from nimc_toolbox.experiments.reproduction._markers import fill_marked, marked_blocks
from nimc_toolbox.experiments.reproduction._readme_blocks import MARKERS, readme_blocks

ROOT = Path(__file__).parents[2]
SNAPSHOT = json.loads((ROOT / "tests" / "data" / "reproduction_results.json").read_text())


PAGES = ("README.md", "docs/reproducing.md", "docs/differences.md")
"""The pages with marked blocks (``_readme_blocks.PAGES``)."""


def test_the_generator_fills_every_page_with_blocks():
    assert PAGES == _readme_blocks.PAGES


@pytest.mark.parametrize("page", PAGES)
def test_every_marked_block_is_the_snapshot_rendered(page):
    text = (ROOT / page).read_text()
    found = marked_blocks(text)
    assert found, f"{page} has no marked blocks"
    rendered = readme_blocks(SNAPSHOT)
    for name, body in found.items():
        assert body == rendered[name], f"{page}: block {name!r} drifted from the snapshot"
    assert fill_marked(text, rendered) == text


def test_the_pages_carry_every_block():
    found = [set(marked_blocks((ROOT / page).read_text())) for page in PAGES]
    assert set().union(*found) == set(MARKERS)
    assert "repro-caption" in found[0]  # the README's figure caption


def test_the_magnitudes_page_is_the_shipped_search_rendered():
    search = load_search()
    assert search is not None, "magnitude_search.json is shipped with the package"
    text = (ROOT / "docs" / "magnitudes.md").read_text()
    assert marked_blocks(text)["magnitude-search"] == docs_blocks(search)["magnitude-search"]


def test_a_changed_number_or_an_unknown_marker_is_caught():
    edited = json.loads(json.dumps(SNAPSHOT))
    run = next(r for r in edited["runs"] if r["controller"] == "adaptive" and not r["diverged"])
    run["mse"] = [m * 2 for m in run["mse"]]
    assert readme_blocks(edited)["repro-table"] != readme_blocks(SNAPSHOT)["repro-table"]
    with pytest.raises(InvalidParameterError, match="repro-nothing"):
        fill_marked("a <!-- nimc:repro-nothing -->x<!-- /nimc:repro-nothing --> b", {})
    filled = fill_marked("a <!-- nimc:k -->old<!-- /nimc:k --> b", {"k": "new"})
    assert filled == "a <!-- nimc:k -->new<!-- /nimc:k --> b"
