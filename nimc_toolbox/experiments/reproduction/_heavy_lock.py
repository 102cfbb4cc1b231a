"""One heavy fit at a time across the lanes of ``nimc reproduce``: a file lock.

The robot's two groups (one per setting) each hold a 3125-rule fit at their peak (the
6250 x 3125 regressor, its SVD factors and the 3125 x 3125 covariance: about 500 MB
above the process' 160 MB of imports). The lanes run their heavy groups at opposite
ends (:func:`~._lanes.plan_lanes`), but a lane slowed by the machine's load can reach
its fit while the other still fits. A heavy group's identification runs holding the
lanes' lock (:func:`exclusive`, taken by :func:`fit_lock` around
:func:`~._builders.identify_for`), so the two fits never overlap; the runs after them
may (a lock around the whole group made the second lane wait 74 s, measured: the two
robot groups cost more than half of the reproduction's CPU). Results are not affected.

The lock is ``fcntl.flock`` on a file the caller makes; without ``fcntl`` (Windows) it
is a no-op (the memory is then as before).
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

__all__ = ["HEAVY_SECONDS", "exclusive", "fit_lock", "heavy_fit"]

HEAVY_SECONDS = 20.0
"""A group that costs more (in :data:`~._lanes.GROUP_SECONDS`' units) is heavy: its
identification takes the lanes' lock. The robot's groups cost 27-71 (after the robot's
Gram-route fit and one-sweep RLS; 48-100 before), every other group 4-16."""


@contextlib.contextmanager
def exclusive(path: str | os.PathLike[str] | None) -> Iterator[float | None]:
    """Hold the lock of file ``path`` while the block runs (waits while another holds it).

    Parameters
    ----------
    path : path-like or None
        An existing file shared by the lanes; None: no lock.

    Yields
    ------
    float or None
        The seconds waited for the lock; None when no lock is held (``path=None`` or
        no ``fcntl``).
    """
    if path is None or fcntl is None:
        yield None
        return
    fd = os.open(os.fspath(path), os.O_RDWR)
    try:
        t0 = time.perf_counter()
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            yield time.perf_counter() - t0
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


_FIT_LOCK: list[str | None] = [None]
"""The lock file the identifications of this process take (:func:`heavy_fit`)."""
_WAITED: list[float] = [0.0]


@contextlib.contextmanager
def heavy_fit(path: str | os.PathLike[str] | None) -> Iterator[list[float]]:
    """Within the block, :func:`fit_lock` takes the lock of file ``path`` (None: none).

    Parameters
    ----------
    path : path-like or None

    Yields
    ------
    list of float
        One entry: the seconds the block's fits waited for the lock, when it ends.
    """
    previous = _FIT_LOCK[0], _WAITED[0]
    _FIT_LOCK[0], _WAITED[0] = (None if path is None else os.fspath(path)), 0.0
    waited = [0.0]
    try:
        yield waited
    finally:
        waited[0] = _WAITED[0]
        _FIT_LOCK[0], _WAITED[0] = previous


@contextlib.contextmanager
def fit_lock() -> Iterator[None]:
    """Hold the lock :func:`heavy_fit` set for this process, if any, while a fit runs."""
    with exclusive(_FIT_LOCK[0]) as waited:
        if waited is not None:
            _WAITED[0] += waited
        yield
