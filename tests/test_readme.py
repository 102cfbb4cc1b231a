"""The README's Python snippets, and those of the pages they moved to, run as printed.

Each page's snippets run in order in one namespace, as a reader runs them (the README's
comparison uses the tank of the example before it).
"""

import re
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

ROOT = Path(__file__).parents[1]
PAGES = ["README.md", "docs/building_blocks.md", "docs/compiled.md"]
"""The README and the docs pages that hold what the README used to (every snippet runs)."""


def snippets(page: str) -> list[str]:
    text = (ROOT / page).read_text()
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.MULTILINE | re.DOTALL)


@pytest.mark.parametrize("page", PAGES)
def test_page_snippets_run_in_order(page, tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    code = snippets(page)
    assert code, f"{page} has no Python snippet"
    namespace: dict = {}
    for i, block in enumerate(code):
        exec(compile(block, f"{page} snippet {i}", "exec"), namespace)
    plt.close("all")


def test_readme_is_for_a_newcomer():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) < 250
    first = re.search(r"```bash\n(.*?)```", text, flags=re.DOTALL).group(1)
    assert (
        first
        == 'pip install -e . && nimc reproduce\npip install -e ".[test]" && python -m pytest -q\n'
    )
    for page in re.findall(r"`(docs/[\w/]+\.md)`", text):
        assert (ROOT / page).is_file(), f"the README links {page}, which does not exist"


def test_every_image_a_page_shows_exists():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for page in pages:
        for image in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", page.read_text()):
            assert (page.parent / image).is_file(), f"{page.name} shows {image}, which is missing"
