"""One heavy group at a time across the lanes of ``nimc reproduce``: a file lock.

The robot's two groups (one per setting) each hold a 3125-rule fit at their peak (the
6250 x 3125 regressor, its SVD factors and the 3125 x 3125 covariance: about 500 MB
above the process' 160 MB of imports), and the adaptive runs after it copies of that
covariance. Dealt to two lanes, they overlapped: the summed resident memory of the two
processes peaked at 1.1-1.3 GB. :func:`exclusive` makes a lane wait for the other's
heavy group to end (its memory freed) before starting its own; the lanes already run
their heavy groups at opposite ends (:func:`~._lanes.plan_lanes`), so the wait is
rare and short. Results are not affected (each group runs as it would alone).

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

__all__ = ["HEAVY_SECONDS", "exclusive"]

HEAVY_SECONDS = 100.0
"""A group that costs more (in :data:`~._lanes.GROUP_SECONDS`' units) is heavy: its
lane takes :func:`exclusive` around it. The robot's groups cost 100-300, every other
group 14-71."""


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
