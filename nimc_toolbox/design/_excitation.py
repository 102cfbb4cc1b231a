"""Experiment design: an excitation a user can play on a rig to log identification data.

:func:`excitation` writes an amplitude-modulated pseudo-random binary sequence (APRBS):
levels drawn uniformly over the input range, each held for a random time between a
twentieth and a half of ``settling_time`` (so the log holds both fast moves and settled
levels, which the FBF's rule grid needs on every derivative), optionally slewed by a
rate limit. For a plant that is unstable in open loop it writes the same kind of
sequence for the *reference* of a stabilising controller, plus a dither to add to that
controller's output (the toolbox's own identification from a model does the same:
closed loop, noise on the input).

Its length comes from the coverage the FBF needs: six samples per rule of the model of
order ``order`` with ``n_mf`` terms per feature (the rule of
:func:`~nimc_toolbox.design.default_samples`), and at least twenty holds.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import InvalidParameterError

__all__ = ["Excitation", "excitation"]


@dataclass(frozen=True, eq=False)
class Excitation:
    """An excitation signal on an even time grid.

    Attributes
    ----------
    t : numpy.ndarray of shape (n_samples,)
    signal : numpy.ndarray of shape (n_samples, n_channels)
        The input to apply (``kind == "input"``) or the reference of the stabilising
        controller (``kind == "reference"``).
    dither : numpy.ndarray of shape (n_samples, n_channels) or None
        For a reference: what to add to the controller's output.
    kind : {"input", "reference"}
    names : tuple of str
    """

    t: np.ndarray
    signal: np.ndarray
    dither: np.ndarray | None
    kind: str
    names: tuple[str, ...]

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write ``t``, the channels (and ``<name>_dither``) as CSV; a new file only.

        Parameters
        ----------
        path : str or path-like

        Returns
        -------
        pathlib.Path

        Raises
        ------
        InvalidParameterError
            If the file exists.
        """
        path = Path(path)
        if path.exists():
            raise InvalidParameterError(f"{path} exists; choose a new file")
        header = ["t", *self.names]
        if self.dither is not None:
            header += [f"{n}_dither" for n in self.names]
        with path.open("x", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for k in range(self.t.size):
                row = [self.t[k], *self.signal[k]]
                if self.dither is not None:
                    row += list(self.dither[k])
                w.writerow([repr(float(v)) for v in row])
        return path


def _ranges(value: object, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    arr = arr.reshape(1, 2) if arr.shape == (2,) else arr
    if arr.ndim != 2 or arr.shape[1] != 2 or not np.isfinite(arr).all():
        raise InvalidParameterError(f"{name} must be finite (low, high) pairs, got {value!r}")
    if not (arr[:, 0] < arr[:, 1]).all():
        raise InvalidParameterError(f"{name} needs low < high in every pair, got {value!r}")
    return arr


def excitation(
    ranges: object,
    *,
    dt: float,
    settling_time: float,
    order: int = 2,
    n_mf: int = 5,
    n_samples: int | None = None,
    rate_limit: float | None = None,
    kind: str = "input",
    dither: float = 0.1,
    input_range: object = None,
    names: tuple[str, ...] | None = None,
    seed: int = 0,
) -> Excitation:
    """An APRBS excitation within ``ranges`` (module docstring).

    Parameters
    ----------
    ranges : (float, float) or sequence of them
        The input range (``kind="input"``) or the output's operating range
        (``kind="reference"``), one pair per channel.
    dt : float
        Sample time of the rig (the plant's own unit).
    settling_time : float
        The plant's (or the closed loop's) settling time, same unit: holds last
        between a twentieth and a half of it (the log is mostly transients, which the
        rules on the derivatives need).
    order : int, default 2
        The plant order the model will have (for the length).
    n_mf : int, default 5
        Terms per feature of that model (for the length).
    n_samples : int, optional
        Overrides the length.
    rate_limit : float, optional
        Largest change per unit time of the signal.
    kind : {"input", "reference"}, default "input"
        Open-loop input, or reference of a stabilising controller plus a dither.
    dither : float, default 0.1
        For ``kind="reference"``: standard deviation of the dither added to the
        controller's output, as a share of ``input_range``'s span (0: no dither).
    input_range : (float, float) or sequence of them, optional
        For ``kind="reference"`` with a dither: the plant's input range, one finite pair
        per channel (the dither is in input units; the reference in output units).
    names : tuple of str, optional
    seed : int, default 0

    Returns
    -------
    Excitation

    Raises
    ------
    InvalidParameterError
        For a bad range, sample time, settling time, kind, rate limit or dither, or a
        ``kind="reference"`` dither without ``input_range``.
    """
    R = _ranges(ranges, "ranges")
    m = R.shape[0]
    for value, name in ((dt, "dt"), (settling_time, "settling_time")):
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise InvalidParameterError(f"{name} must be a positive number, got {value!r}")
    if settling_time < 2 * dt:
        raise InvalidParameterError(
            f"settling_time {settling_time:g} is under two samples of dt {dt:g}"
        )
    if kind not in ("input", "reference"):
        raise InvalidParameterError(f"kind must be 'input' or 'reference', got {kind!r}")
    if not (isinstance(dither, int | float) and math.isfinite(dither) and dither >= 0):
        raise InvalidParameterError(f"dither must be a number >= 0, got {dither!r}")
    if kind == "reference" and dither > 0:
        if input_range is None:
            raise InvalidParameterError(
                "excitation(kind='reference') adds its dither to the controller's output, "
                "in input units: give input_range=(low, high) (the dither is a share of its "
                "span), or dither=0 for none"
            )
        U = _ranges(input_range, "input_range")
        if U.shape[0] != R.shape[0]:
            raise InvalidParameterError(
                f"input_range has {U.shape[0]} channels, ranges {R.shape[0]}"
            )
    if rate_limit is not None and not rate_limit > 0:
        raise InvalidParameterError(f"rate_limit must be > 0, got {rate_limit!r}")
    rules = n_mf ** (m * (order + 1))
    mean_hold = 0.275 * settling_time / dt
    N = n_samples or int(max(6 * rules, 20 * mean_hold, 2000))
    rng = np.random.default_rng(seed)
    sig = np.empty((N, m))
    k = 0
    while k < N:
        hold = max(1, round(rng.uniform(0.05, 0.5) * settling_time / dt))
        sig[k : k + hold] = R[:, 0] + (R[:, 1] - R[:, 0]) * rng.uniform(size=m)
        k += hold
    if rate_limit is not None:
        step = rate_limit * dt
        for i in range(1, N):
            sig[i] = sig[i - 1] + np.clip(sig[i] - sig[i - 1], -step, step)
    d = None
    if kind == "reference" and dither > 0:
        d = dither * (U[:, 1] - U[:, 0]) * rng.standard_normal((N, m))
    labels = names or tuple(("u" if kind == "input" else "r") + str(j) for j in range(m))
    if len(labels) != m:
        raise InvalidParameterError(f"{len(labels)} names for {m} channels")
    return Excitation(np.arange(N) * dt, sig, d, kind, tuple(labels))
