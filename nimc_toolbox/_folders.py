"""Folders written whole (report folders): an ownership manifest, atomic publishing, recovery.

A folder the package writes whole (``nimc reproduce --out``, ``Comparison.write``) holds
a manifest, :data:`MARKER`, that lists every file the package wrote there. Only those
files are ever replaced or removed:

* :func:`check_folder_destination` (before the long computation) refuses a folder that
  holds anything the manifest does not list, unless ``overwrite=True``; those files are
  then kept, untouched;
* :func:`write_folder` writes the new folder beside the target and publishes it with two
  renames (old aside, new in place; Ctrl-C held back between them), then moves the
  files the manifest did not list from the old folder into the new one and removes the
  rest of the old folder;
* :func:`recover_folder` (called by both) finishes or undoes a publish that was killed
  (SIGKILL, power loss) between the renames or before the clean-up, and says what it did
  with a :class:`~nimc_toolbox.exceptions.FolderRecoveryWarning`.

Folders of the first releases (no manifest, or a manifest without a file list) are
recognised by their fixed layout (``report.md``, ``report.html``, ``results.json``,
PNG figures); anything else in them is the user's.

This module imports only the standard library and the package's exceptions.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import signal
import stat
import tempfile
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

from .exceptions import FolderRecoveryWarning, InvalidParameterError

__all__ = [
    "MARKER",
    "check_folder_destination",
    "discard_stage",
    "foreign_files",
    "new_stage",
    "owned_files",
    "publish_directory",
    "recover_folder",
    "write_folder",
]

MARKER = ".nimc_report"
"""The manifest in every folder :func:`write_folder` wrote: JSON with the files it lists."""

_FORMAT = "nimc_toolbox"
_STAGE_PID = ".nimc_stage"  # in a stage folder while it is being written: the writer's pid
_LEGACY_TOP = frozenset({"report.md", "report.html", "results.json"})
_MAX_MANIFEST_BYTES = 16 * 2**20
T = TypeVar("T")


def _as_path(path: Any) -> Path:
    if isinstance(path, str | os.PathLike) and not isinstance(path, bytes):
        text = os.fspath(path)
        if isinstance(text, str) and text:
            return Path(text)
    raise InvalidParameterError(
        f"out must be a non-empty str or os.PathLike, got {path!r} ({type(path).__name__})"
    )


def _check_overwrite(overwrite: Any) -> bool:
    if not isinstance(overwrite, bool):
        raise InvalidParameterError(
            f"overwrite must be True or False, got {overwrite!r} ({type(overwrite).__name__})"
        )
    return overwrite


def _files(folder: Path) -> list[str]:
    """Every file (or symlink, or empty folder) under ``folder``, as relative POSIX paths."""
    out: list[str] = []
    for root, dirs, names in os.walk(folder, followlinks=False):
        rel = Path(root).relative_to(folder)
        for d in list(dirs):
            if (Path(root) / d).is_symlink():
                out.append((rel / d).as_posix())
                dirs.remove(d)
        if not dirs and not names and rel != Path("."):
            out.append(rel.as_posix() + "/")
        out.extend((rel / n).as_posix() for n in names)
    return sorted(out)


def _legacy(rel: str) -> bool:
    parts = rel.split("/")
    if len(parts) == 1:
        return rel in _LEGACY_TOP or rel.endswith(".png")
    return len(parts) == 2 and parts[0] == "figures" and parts[1].endswith(".png")


def _read_manifest(folder: Path) -> dict | None:
    p = folder / MARKER
    try:
        if not p.is_file() or p.stat().st_size > _MAX_MANIFEST_BYTES:
            return None
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    return data if isinstance(data, dict) and data.get("format") == _FORMAT else None


def owned_files(folder: str | os.PathLike[str]) -> set[str] | None:
    """The files of ``folder`` the package wrote (its manifest), or None if it is not ours.

    A folder of an earlier release without a file list counts as ours when it has the
    report layout; its files are then those of that layout.
    """
    p = Path(folder)
    manifest = _read_manifest(p)
    if manifest is not None:
        files = manifest.get("files")
        if isinstance(files, list) and all(isinstance(f, str) for f in files):
            return set(files)
        return {f for f in _files(p) if _legacy(f)}
    try:
        old = json.loads((p / "results.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if (p / "report.md").is_file() and isinstance(old, dict) and "runs" in old:
        return {f for f in _files(p) if _legacy(f)}
    return None


def foreign_files(folder: str | os.PathLike[str]) -> list[str]:
    """The entries of ``folder`` its manifest does not list (all of them if it has none)."""
    p = Path(folder)
    if not p.is_dir():
        return []
    owned = owned_files(p) or set()
    owned_dirs = {
        "/".join(f.split("/")[:i]) + "/" for f in owned for i in range(1, f.count("/") + 1)
    }
    return [f for f in _files(p) if f != MARKER and f not in owned and f not in owned_dirs]


def _describe(names: list[str]) -> str:
    shown = ", ".join(repr(n) for n in names[:5])
    return shown + (f" and {len(names) - 5} more" if len(names) > 5 else "")


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, owned by someone else
        return True
    return True


def _stage_pid(stage: Path) -> int | None:
    try:
        return int((stage / _STAGE_PID).read_text().strip())
    except (OSError, ValueError):
        return None


def _siblings(target: Path, kind: str) -> list[Path]:
    prefix = f".{target.name}.{kind}-"
    try:
        entries = list(target.parent.iterdir())
    except OSError:
        return []
    return sorted(
        (e for e in entries if e.name.startswith(prefix) and e.is_dir() and not e.is_symlink()),
        key=lambda e: e.stat().st_mtime,
    )


def _move_foreign(old: Path, target: Path) -> list[str]:
    """Move the entries of ``old`` its manifest does not list into ``target``; the clashes."""
    left = []
    for rel in foreign_files(old):
        rel_path = rel.rstrip("/")
        src, dst = old / rel_path, target / rel_path
        if dst.exists() or dst.is_symlink():
            left.append(rel)
            continue
        try:
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.rename(src, dst)
        except OSError:
            left.append(rel)
    return left


def _finish_old(old: Path, target: Path) -> None:
    left = _move_foreign(old, target)
    if left:
        warnings.warn(
            f"{str(target)!r}: your files {_describe(left)} have the names of files of the new "
            f"report; they are kept in {str(old)!r}",
            FolderRecoveryWarning,
            stacklevel=3,
        )
        return
    shutil.rmtree(old, ignore_errors=True)


def recover_folder(target: str | os.PathLike[str]) -> list[str]:
    """Finish or undo a publish of ``target`` that was killed half-way; what was done.

    * ``target`` missing beside a complete new folder (killed between the two renames):
      the new folder is put in place;
    * ``target`` missing beside only the old folder: the old one is put back;
    * an old folder left beside ``target`` (killed before the clean-up): the files its
      manifest does not list are moved into ``target`` and the rest is removed;
    * a stage folder whose writer is no longer running: removed.

    Each action is announced with a :class:`~nimc_toolbox.exceptions.FolderRecoveryWarning`.

    Returns
    -------
    list of str
        One sentence per action (empty if nothing was interrupted).
    """
    p = _as_path(target)
    done: list[str] = []
    olds = _siblings(p, "old")
    stages = [s for s in _siblings(p, "new") if not _pid_alive(_stage_pid(s) or -1)]
    complete = [s for s in stages if _read_manifest(s) is not None]
    if olds and not p.exists():
        if complete:
            os.replace(complete[-1], p)
            done.append(f"put the complete new report {complete[-1].name!r} in place")
            stages.remove(complete[-1])
        else:
            os.replace(olds[-1], p)
            done.append(f"put the previous report {olds[-1].name!r} back")
            olds = olds[:-1]
    for old in olds:
        if p.is_dir():
            _finish_old(old, p)
            done.append(f"moved your files out of the interrupted publish's {old.name!r}")
    for stage in stages:
        shutil.rmtree(stage, ignore_errors=True)
        done.append(f"removed the unfinished folder {stage.name!r}")
    for sentence in done:
        warnings.warn(
            f"{str(p)!r}: an earlier run was interrupted; {sentence}",
            FolderRecoveryWarning,
            stacklevel=2,
        )
    return done


def check_folder_destination(
    path: str | os.PathLike[str], *, overwrite: bool = False, names: Iterable[str] = ()
) -> Path:
    """Check, before a long computation, that a folder can be written whole at ``path``.

    An interrupted earlier publish is recovered first (:func:`recover_folder`). The
    folder may then be missing, empty, or one the package wrote (its manifest's files
    are replaced). Anything else in it is refused, unless ``overwrite``: it is then kept,
    untouched, beside the new files.

    Parameters
    ----------
    path : str or path-like
    overwrite : bool, default False
        Write into a folder that holds files the package did not write (keeping them).
    names : iterable of str
        Top-level names the writer will create: a file of the user's with one of them is
        refused even with ``overwrite``.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    InvalidParameterError
        Naming ``path`` and why it cannot be written.
    """
    p = _as_path(path)
    overwrite = _check_overwrite(overwrite)
    parent = p.parent
    if not parent.is_dir():
        raise InvalidParameterError(f"path {str(p)!r}: the folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InvalidParameterError(f"path {str(p)!r}: the folder {str(parent)!r} is not writable")
    recover_folder(p)
    if p.is_symlink() or (p.exists() and not p.is_dir()):
        raise InvalidParameterError(f"path {str(p)!r} is a file, but a folder is expected here")
    foreign = foreign_files(p)
    if foreign and not overwrite:
        raise InvalidParameterError(
            f"path {str(p)!r} holds files nimc_toolbox did not write ({_describe(foreign)}); "
            "choose another folder, or pass overwrite=True (--overwrite) to write the report "
            "beside them (they are kept, untouched)"
        )
    clash = sorted({f.split("/")[0].rstrip("/") for f in foreign} & set(names))
    if clash:
        raise InvalidParameterError(
            f"path {str(p)!r}: its {_describe(clash)} were not written by the package, and "
            "the report would replace them; move them or choose another folder"
        )
    return p


def new_stage(target: Path) -> Path:
    """A new empty folder beside ``target`` to write into before :func:`publish_directory`."""
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.new-", dir=target.parent))
    (stage / _STAGE_PID).write_text(f"{os.getpid()}\n")
    return stage


def publish_directory(stage: Path, target: Path, *, overwrite: bool = False) -> Path:
    """Move the finished folder ``stage`` (from :func:`new_stage`) onto ``target``.

    ``target`` is checked again (:func:`check_folder_destination`), except that files
    of the user's that appeared during the computation are kept, whatever
    ``overwrite`` says (the check before the computation is the one that refuses them):
    only a file of the user's that the new folder would replace is refused. See
    :func:`write_folder`.

    Returns
    -------
    pathlib.Path
        ``target``.
    """
    _check_overwrite(overwrite)
    target = check_folder_destination(target, overwrite=True)
    clash = sorted(set(foreign_files(target)) & set(_files(stage)))
    if clash:
        raise InvalidParameterError(
            f"path {str(target)!r}: your files {_describe(clash)} have the names of files of "
            "the new report; move them and run again"
        )
    _publish(stage, target)
    return target


def discard_stage(stage: Path) -> None:
    """Remove a stage folder that will not be published (after an error or Ctrl-C)."""
    shutil.rmtree(stage, ignore_errors=True)


def _publish(stage: Path, target: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        (stage / _STAGE_PID).unlink()
    files = [f for f in _files(stage) if f != MARKER]
    manifest = {"format": _FORMAT, "kind": "folder", "version": 2, "files": files}
    with open(stage / MARKER, "w", encoding="utf-8") as fh:
        fh.write(json.dumps(manifest, indent=1) + "\n")
        fh.flush()
        with contextlib.suppress(OSError):
            os.fsync(fh.fileno())
    _settle_mode(stage, target)
    if not target.exists():
        os.replace(stage, target)
        return
    old = target.with_name(f".{target.name}.old-{secrets.token_hex(6)}")
    blocked = hasattr(signal, "pthread_sigmask")
    if blocked:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        os.replace(target, old)
        os.replace(stage, target)
    finally:
        if blocked:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    _finish_old(old, target)


def _settle_mode(stage: Path, target: Path) -> None:
    """Give the stage the folder's permissions (and group): the user's, not mkdtemp's 0700.

    The target's own mode and group where it exists (a group-shared report folder stays
    shared); else what a plain ``mkdir`` would give under the process's umask.
    """
    try:
        st = os.stat(target)
    except FileNotFoundError:
        probe = stage / ".mode"  # what mkdir gives here (the umask, read without setting it)
        os.mkdir(probe)
        try:
            os.chmod(stage, stat.S_IMODE(os.stat(probe).st_mode))
        finally:
            os.rmdir(probe)
        return
    os.chmod(stage, stat.S_IMODE(st.st_mode))
    if hasattr(os, "chown"):
        with contextlib.suppress(OSError):  # a group the user is not in: keep theirs
            os.chown(stage, -1, st.st_gid)


def write_folder(
    target: str | os.PathLike[str],
    write: Callable[[Path], T],
    *,
    overwrite: bool = False,
    names: Iterable[str] = (),
) -> T:
    """Write a folder whole: ``write(stage)`` fills a new folder, which then replaces ``target``.

    Parameters
    ----------
    target : str or path-like
        Checked with :func:`check_folder_destination` (``overwrite``, ``names``).
    write : callable
        Called with the stage folder (beside ``target``); what it returns is returned.
    overwrite, names
        As :func:`check_folder_destination`.

    Notes
    -----
    At every moment ``target`` is the previous complete folder or the new complete one
    (or, for an instant after a SIGKILL, missing: the next call puts it back). Files the
    old folder's manifest does not list end up in the new folder, untouched.
    """
    t = check_folder_destination(target, overwrite=overwrite, names=names)
    stage = new_stage(t)
    try:
        result = write(stage)
        publish_directory(stage, t, overwrite=True)
    except BaseException:
        discard_stage(stage)
        raise
    return result
