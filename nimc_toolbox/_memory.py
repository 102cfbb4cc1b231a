"""Give the heap's free memory back to the operating system (glibc), between big fits.

glibc serves allocations below its mmap threshold from the heap, and raises that
threshold (up to 32 MB) after a larger block is freed; a fit's intermediates (the
robot's 6250 x 625 partial basis, 31 MB, its finiteness masks) then stay in the heap
after they are freed, counted in the process' resident memory. Measured after the
robot's 3125-rule identification: 490 MB resident, of which the fit holds 78 MB
(its covariance) and ``malloc_trim(0)`` returned 180 MB. Elsewhere (no glibc) this
is a no-op.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

__all__ = ["release_free_memory"]


@functools.cache
def _malloc_trim():
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name).malloc_trim if name else None
    except (OSError, AttributeError):
        return None


def release_free_memory() -> bool:
    """``malloc_trim(0)`` where the C library has it; results are never affected.

    Returns
    -------
    bool
        True if memory was released (glibc's answer), False otherwise or without glibc.
    """
    trim = _malloc_trim()
    return bool(trim(0)) if trim is not None else False
