"""Folders written whole: the ownership manifest, foreign files, an interrupted publish."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from nimc_toolbox._folders import (
    MARKER,
    check_folder_destination,
    foreign_files,
    owned_files,
    recover_folder,
    write_folder,
)
from nimc_toolbox.exceptions import FolderRecoveryWarning, InvalidParameterError


def _report(text: str):
    def write(stage: Path) -> str:
        (stage / "report.md").write_text(text)
        (stage / "results.json").write_text('{"runs": []}')
        (stage / "figures").mkdir()
        (stage / "figures" / "a.png").write_text(text)
        return text

    return write


def test_manifest_lists_what_was_written(tmp_path):
    out = tmp_path / "D"
    write_folder(out, _report("one"))
    manifest = json.loads((out / MARKER).read_text())
    assert manifest["files"] == ["figures/a.png", "report.md", "results.json"]
    assert owned_files(out) == set(manifest["files"])
    assert foreign_files(out) == []
    write_folder(out, _report("two"))  # ours only: replaced without asking
    assert (out / "report.md").read_text() == "two"


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX permission bits")
def test_a_replaced_folder_keeps_its_permissions_and_a_new_one_gets_the_umasks(tmp_path):
    import os
    import stat

    mask = os.umask(0o022)
    try:
        fresh = tmp_path / "new"
        write_folder(fresh, _report("one"))  # mkdtemp's stage is 0700: not what mkdir gives
        assert stat.S_IMODE(fresh.stat().st_mode) == 0o755
        shared = tmp_path / "shared"
        shared.mkdir()
        shared.chmod(0o2775)  # a group's folder, new files in its group
        (shared / "keep.txt").write_text("mine")
        write_folder(shared, _report("two"), overwrite=True)
        assert stat.S_IMODE(shared.stat().st_mode) == 0o2775
        assert (shared / "keep.txt").read_text() == "mine"
    finally:
        os.umask(mask)


def test_user_files_refused_then_kept_with_overwrite(tmp_path):
    out = tmp_path / "D"
    write_folder(out, _report("one"))
    (out / "my_notes.txt").write_text("mine")
    (out / "figures" / "my_fig.txt").write_text("my figure")
    with pytest.raises(InvalidParameterError, match="did not write"):
        check_folder_destination(out)
    with pytest.raises(InvalidParameterError, match=r"my_fig\.txt"):
        write_folder(out, _report("two"))
    assert (out / "report.md").read_text() == "one"
    write_folder(out, _report("two"), overwrite=True)
    assert (out / "report.md").read_text() == "two"
    assert (out / "my_notes.txt").read_text() == "mine"
    assert (out / "figures" / "my_fig.txt").read_text() == "my figure"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".D.")]  # no leftovers


def test_legacy_report_with_a_thesis_is_not_taken_whole(tmp_path):
    """Failed before: report.md + results.json {"runs": []} made the whole folder ours."""
    out = tmp_path / "D"
    out.mkdir()
    (out / "report.md").write_text("old")
    (out / "results.json").write_text('{"runs": []}')
    (out / "thesis.tex").write_text("\\chapter{mine}")
    with pytest.raises(InvalidParameterError, match=r"thesis\.tex"):
        check_folder_destination(out)
    write_folder(out, _report("new"), overwrite=True)
    assert (out / "thesis.tex").read_text() == "\\chapter{mine}"
    assert (out / "report.md").read_text() == "new"


def test_a_user_file_named_like_ours_is_never_replaced(tmp_path):
    out = tmp_path / "D"
    out.mkdir()
    (out / "report.md").write_text("my own report")
    with pytest.raises(InvalidParameterError, match=r"report\.md"):
        check_folder_destination(out, overwrite=True, names=("report.md",))
    with pytest.raises(InvalidParameterError, match=r"report\.md"):
        write_folder(out, _report("new"), overwrite=True)
    assert (out / "report.md").read_text() == "my own report"


def _killed_publish(tmp_path: Path, out: Path, *, at: int) -> None:
    """Run write_folder in a child killed (SIGKILL) at its ``at``-th os.replace."""
    code = textwrap.dedent(
        f"""
        import os, signal, sys, types
        from pathlib import Path
        pkg = types.ModuleType("nimc_toolbox")  # the module alone: no package import
        pkg.__path__ = [{str(Path(__file__).resolve().parents[1] / "nimc_toolbox")!r}]
        sys.modules["nimc_toolbox"] = pkg
        import nimc_toolbox._folders as f
        real, calls = os.replace, []
        def replace(a, b):
            calls.append(1)
            if len(calls) == {at}:
                os.kill(os.getpid(), signal.SIGKILL)
            real(a, b)
        f.os.replace = replace
        def write(stage):
            (stage / "report.md").write_text("new")
        f.write_folder(Path({str(out)!r}), write, overwrite=True)
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, check=False)
    assert proc.returncode == -9


@pytest.mark.parametrize("at", [1, 2])
def test_sigkill_during_publish_is_recovered(tmp_path, at):
    """Failed before: killed between the renames, D was gone and stayed gone."""
    out = tmp_path / "D"
    write_folder(out, _report("old"))
    (out / "mine.txt").write_text("mine")
    _killed_publish(tmp_path, out, at=at)
    if at == 2:  # between the two renames: no D at all
        assert not out.exists()
    with pytest.warns(FolderRecoveryWarning, match="interrupted"):
        done = recover_folder(out)
    assert done
    expected = "new" if at == 2 else "old"
    assert (out / "report.md").read_text() == expected
    assert (out / "mine.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]
    assert recover_folder(out) == []


def test_recovery_runs_on_the_next_check(tmp_path):
    out = tmp_path / "D"
    write_folder(out, _report("old"))
    _killed_publish(tmp_path, out, at=2)
    with pytest.warns(FolderRecoveryWarning):
        check_folder_destination(out)
    assert (out / "report.md").read_text() == "new"


def test_a_file_added_during_the_run_is_kept_and_the_report_published(tmp_path):
    out = tmp_path / "D"
    write_folder(out, _report("one"))

    def slow_writer(stage: Path) -> str:
        (out / "added_meanwhile.txt").write_text("mine")  # the user, during the run
        return _report("two")(stage)

    write_folder(out, slow_writer)
    assert (out / "report.md").read_text() == "two"
    assert (out / "added_meanwhile.txt").read_text() == "mine"


def test_a_users_report_md_is_refused_before_the_run_even_with_overwrite(tmp_path):
    from nimc_toolbox.experiments import reproduce

    (tmp_path / "report.md").write_text("my own")

    with pytest.raises(InvalidParameterError, match=r"report\.md"):
        reproduce(tmp_path, overwrite=True, progress=False, settings=("dissertation",))
    assert (tmp_path / "report.md").read_text() == "my own"
