"""Report images whose file names hold spaces ("nominal + sensor.png") still render."""

import pytest

from nimc_toolbox.experiments._reporting import image_link, markdown_to_html


def test_an_image_with_spaces_in_its_name_is_an_image_in_commonmark(tmp_path):
    markdown_it = pytest.importorskip("markdown_it")  # CommonMark, the reference
    md = "\n\n".join(
        [image_link("nominal + sensor", "nominal + sensor.png"), image_link("a", "a.png")]
    )
    rendered = markdown_it.MarkdownIt("commonmark").render(md)
    assert rendered.count("<img") == 2 and 'src="nominal%20+%20sensor.png"' in rendered
    # the plain form CommonMark refuses (what compare's report.md wrote before)
    assert "<img" not in markdown_it.MarkdownIt("commonmark").render(
        "![nominal + sensor](nominal + sensor.png)"
    )
    (tmp_path / "nominal + sensor.png").write_bytes(b"png one")
    (tmp_path / "a.png").write_bytes(b"png two")
    page = markdown_to_html(md, tmp_path, "t")  # the report.html embeds both
    assert page.count("<img") == 2 and "cG5nIG9uZQ==" in page and "cG5nIHR3bw==" in page
