"""A run's fingerprint: equal digests mean bit-equal trajectories.

The report says "exactly" or "bit-identical" only of runs whose digests are equal; MSEs
equal after rounding are not enough (two runs can differ at the fourth digit and print
alike at three).
"""

from __future__ import annotations

import hashlib

import numpy as np

from ...simulation import SimResult

__all__ = ["trajectory_digest"]


def trajectory_digest(result: SimResult) -> str:
    """SHA-256 of the run's time grid, outputs, inputs and IMC gain, bytes as stored.

    Parameters
    ----------
    result : SimResult

    Returns
    -------
    str
        64 hexadecimal digits; equal for two runs exactly when ``t``, ``y``, ``u`` and
        ``a`` are equal bit for bit (and of the same shape).
    """
    h = hashlib.sha256()
    for name in ("t", "y", "u", "a"):
        arr = np.ascontiguousarray(getattr(result, name), dtype=float)
        h.update(name.encode())
        h.update(repr(arr.shape).encode())
        h.update(arr.tobytes())
    return h.hexdigest()
