"""The report's chapter-4 figures drawn ahead (while a lane of ``nimc reproduce`` runs).

``render_static_figures`` draws the figures that need no run into PNG bytes;
``static_figures`` writes those bytes as they are and draws only the others. The bytes
must be what drawing them into the report's folder gives (the report's figures do not
depend on which process drew them, or when).
"""

import pytest

from nimc_toolbox.experiments.reproduction import _report_figures as figs

IDENT = {"dissertation/pendulum": {"centres": [-1.0, -0.5, 0.0, 0.5, 1.0], "sigma": 0.3}}


def test_drawn_ahead_equals_drawn_in_place(tmp_path):
    ahead = figs.render_static_figures()
    assert sorted(ahead) == sorted(figs.STATIC_UNRUN)
    in_place = figs.static_figures(tmp_path, IDENT)
    assert sorted(in_place.values()) == sorted(figs.STATIC_FIGURES)
    for name, png in ahead.items():
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        assert (tmp_path / name).read_bytes() == png


def test_rendered_bytes_are_written_not_drawn(tmp_path, monkeypatch):
    def refuse(target):
        raise AssertionError("drawn again")

    monkeypatch.setattr(figs, "_fig_4_3", refuse)
    monkeypatch.setattr(figs, "_fig_4_6", refuse)
    given = {name: b"\x89PNG fake " + name.encode() for name in figs.STATIC_UNRUN}
    out = figs.static_figures(tmp_path, IDENT, given)
    assert list(out) == [figs.STATIC_FIGURES[n] for n in figs.STATIC_FIGURES]  # report order
    for name, png in given.items():
        assert (tmp_path / name).read_bytes() == png
    assert (tmp_path / "fig_4_4_membership.png").stat().st_size > 1000  # drawn: not given


def test_no_identification_no_membership_figure(tmp_path):
    out = figs.static_figures(tmp_path, {}, figs.render_static_figures())
    assert "fig_4_4_membership.png" not in out.values()
    assert not (tmp_path / "fig_4_4_membership.png").exists()
    with pytest.raises(StopIteration):
        figs._fig_4_4(tmp_path / "x.png", {})
