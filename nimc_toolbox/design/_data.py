"""Logged input-output data for identification: one frozen record, checked on the way in.

:class:`IdentificationData` holds what a user logged on a rig (or took from a
:class:`~nimc_toolbox.simulation.SimResult`): sample times, applied inputs and measured
outputs, with names and units. Sample k follows the toolbox's convention: ``u[k]`` is
the input held over (t_{k-1}, t_k] and ``y[k]`` the output measured at t_k, so ``u[0]``
is unused. Its checks (:meth:`IdentificationData.check`) say what is wrong with a log
before any fit: uneven sampling or gaps, NaN, an input that never moves, an input that
sits on a bound most of the time, or outputs that barely change.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import (
    DataQualityError,
    FileFormatError,
    InvalidParameterError,
    MissingDependencyError,
    ShapeError,
)
from ..simulation import SimResult

__all__ = [
    "MAX_LOG_ROWS",
    "MIN_CROSSINGS",
    "SAMPLING_TOLERANCE",
    "SATURATION_SHARE",
    "IdentificationData",
]

SAMPLING_TOLERANCE = 1e-3
"""Largest deviation of a sample interval from the median one, as a fraction of it."""

MAX_LOG_ROWS = 5_000_000
"""Rows read from a log file at most (a larger file is refused before it is read whole)."""

MIN_CROSSINGS = 8
"""Fewest crossings of its mean an input needs in :meth:`IdentificationData.check`."""

SATURATION_SHARE = 0.5
"""Share of samples at an input's bound above which :meth:`IdentificationData.check` refuses."""


def _column(values: ArrayLike, name: str, n: int | None = None) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ShapeError(f"{name} must have shape (n_samples,) or (n_samples, k), got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ShapeError(f"{name} has {arr.shape[0]} samples, t has {n}")
    return arr


@dataclass(frozen=True, eq=False)
class IdentificationData:
    """A log of applied inputs and measured outputs on an even time grid.

    Parameters
    ----------
    t : array_like of shape (n_samples,)
        Sample times, increasing, evenly spaced (to :data:`SAMPLING_TOLERANCE`).
    u : array_like of shape (n_samples,) or (n_samples, n_inputs)
        Applied inputs: ``u[k]`` was held over (t_{k-1}, t_k].
    y : array_like of shape (n_samples,) or (n_samples, n_outputs)
        Measured outputs at t_k (noise and all).
    input_names, output_names : sequence of str, optional
        Default ``u0, u1, ...`` and ``y0, y1, ...``.
    units : dict of str to str, optional
        Unit of each named signal and of ``"t"`` (for tables and axes).
    input_range : sequence of (float, float), optional
        The inputs' physical limits, used to measure saturation (default the logged
        min and max).
    source : str, default ""
        Where the data came from (a file name), quoted by every error.

    Raises
    ------
    ShapeError
        If the arrays do not agree in length or the names in number.
    DataQualityError
        For fewer than 20 samples, non-increasing or uneven times or a gap (with where),
        NaN or infinity (with the first sample and signal); ``problem`` says which.
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    input_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()
    units: dict[str, str] = field(default_factory=dict)
    input_range: tuple[tuple[float, float], ...] | None = None
    source: str = ""

    def __post_init__(self) -> None:
        where = f" in {self.source}" if self.source else ""
        t = np.asarray(self.t, dtype=float).ravel()
        u = _column(self.u, "u", t.size)
        y = _column(self.y, "y", t.size)
        if t.size < 20:
            raise DataQualityError(
                f"a log needs at least 20 samples{where}, got {t.size}", "too_short"
            )
        columns = (
            ("t", t[:, None], ("t",)),
            ("u", u, self.input_names),
            ("y", y, self.output_names),
        )
        for name, arr, names in columns:
            bad = np.argwhere(~np.isfinite(arr))
            if bad.size:
                k, j = (int(v) for v in bad[0])
                label = f"{name}[:, {j}]" if j >= len(names) else f"column {names[j]!r}"
                label = "t" if name == "t" else label
                raise DataQualityError(
                    f"{label}{where} is not finite at sample {k} (t = {float(t[k]):.6g}): "
                    "remove or fill the gap before identifying",
                    "non_finite",
                )
        steps = np.diff(t)
        if not (steps > 0).all():
            k = int(np.argmax(steps <= 0))
            raise DataQualityError(
                f"t{where} must increase: sample {k + 1} (t = {t[k + 1]:.6g}) does not come "
                f"after sample {k} (t = {t[k]:.6g})",
                "not_increasing",
            )
        dt = float(np.median(steps))
        dev = np.abs(steps - dt) / dt
        if dev.max() > SAMPLING_TOLERANCE:
            k = int(np.argmax(dev))
            kind = "a gap" if steps[k] > dt else "an uneven interval"
            raise DataQualityError(
                f"the log{where} is not evenly sampled: {kind} between samples {k} and "
                f"{k + 1} (t = {t[k]:.6g} to {t[k + 1]:.6g}, {steps[k]:.6g} against the "
                f"median {dt:.6g}); resample it onto an even grid",
                "gap" if steps[k] > dt else "uneven_sampling",
            )
        m, q = u.shape[1], y.shape[1]
        inames = tuple(self.input_names) or tuple(f"u{j}" for j in range(m))
        onames = tuple(self.output_names) or tuple(f"y{j}" for j in range(q))
        if len(inames) != m or len(onames) != q:
            raise ShapeError(
                f"{len(inames)} input and {len(onames)} output names for {m} inputs and {q} outputs"
            )
        ranges = self.input_range
        if ranges is not None:
            ranges = tuple(
                (float(lo), float(hi))
                for lo, hi in np.broadcast_to(np.asarray(ranges, dtype=float), (m, 2))
            )
        for name, value in (("t", t), ("u", u), ("y", y)):
            value = value.copy()
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "input_names", inames)
        object.__setattr__(self, "output_names", onames)
        object.__setattr__(self, "units", dict(self.units))
        object.__setattr__(self, "input_range", ranges)

    @property
    def dt(self) -> float:
        """The sample time (median interval)."""
        return float(np.median(np.diff(self.t)))

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    def time_unit(self) -> str:
        """The unit of ``t`` ("s" unless ``units`` says otherwise)."""
        return self.units.get("t", "s")

    def check(self, *, min_excitation: float = 1e-6) -> list[str]:
        """Refuse a log that cannot support a model; return the milder warnings.

        Parameters
        ----------
        min_excitation : float, default 1e-6
            Smallest relative spread (std over the largest magnitude) an input or
            output must have.

        Returns
        -------
        list of str
            Notes that do not stop identification (an input at a bound for more than a
            tenth of the samples).

        Raises
        ------
        DataQualityError
            For a constant input or output (``problem="no_excitation"``), an input that
            crosses its mean fewer than :data:`MIN_CROSSINGS` times (one step is not an
            excitation), or an input at a bound for more than :data:`SATURATION_SHARE` of
            the samples (``"saturation"``), each with the signal named.
        """
        where = f" in {self.source}" if self.source else ""
        notes: list[str] = []
        for arr, names, kind in (
            (self.u[1:], self.input_names, "input"),
            (self.y, self.output_names, "output"),
        ):
            for j, name in enumerate(names):
                col = arr[:, j]
                scale = max(float(np.abs(col).max()), 1e-300)
                if not float(col.std()) > min_excitation * scale:
                    raise DataQualityError(
                        f"the {kind} {name!r}{where} does not move (std {col.std():.3g} around "
                        f"{col.mean():.6g}): the log holds no information about the plant's "
                        "dynamics; excite the plant (see nimc_toolbox.design.excitation)",
                        "no_excitation",
                    )
        for j, name in enumerate(self.input_names):
            col = self.u[1:, j]
            above = col > col.mean()
            crossings = int(np.count_nonzero(above[1:] != above[:-1]))
            if crossings < MIN_CROSSINGS:
                raise DataQualityError(
                    f"the input {name!r}{where} crosses its mean only {crossings} times "
                    f"(at least {MIN_CROSSINGS} needed): the log shows a few responses, not "
                    "the range of the plant's dynamics; excite it with many levels "
                    "(nimc_toolbox.design.excitation)",
                    "no_excitation",
                )
            lo, hi = self.input_range[j] if self.input_range else (col.min(), col.max())
            tol = 1e-9 * max(abs(lo), abs(hi), 1.0)
            share = float(np.mean((col <= lo + tol) | (col >= hi - tol)))
            if self.input_range and share > SATURATION_SHARE:
                raise DataQualityError(
                    f"the input {name!r}{where} sits on its limits {self.input_range[j]} at "
                    f"{share:.0%} of the samples (more than {SATURATION_SHARE:.0%}): the log "
                    "shows the saturation, not the plant",
                    "saturation",
                )
            if self.input_range and share > 0.1:
                notes.append(f"input {name!r} is at its limits at {share:.0%} of the samples")
        return notes

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_simresult(
        cls, result: SimResult, *, use_measured: bool = True, source: str = "SimResult"
    ) -> IdentificationData:
        """The log a run would have written: its inputs and (measured) outputs.

        Parameters
        ----------
        result : SimResult
        use_measured : bool, default True
            Take the measurement (``result.signals["y_measured"]``) when the run had a
            sensor model, else the true outputs.
        source : str, default "SimResult"

        Returns
        -------
        IdentificationData
        """
        y = np.asarray(result.y, dtype=float)
        measured = result.signals.get("y_measured") if use_measured else None
        if measured is not None:  # rows k = 1 ... N; sample 0 is the true start
            y = np.vstack([y[:1], np.asarray(measured, dtype=float).reshape(len(y) - 1, -1)])
        meta = result.meta if isinstance(result.meta, dict) else {}
        kw: dict[str, Any] = {}
        if meta.get("inputs") is not None:
            kw["input_names"] = tuple(meta["inputs"])
        if meta.get("outputs") is not None:
            kw["output_names"] = tuple(meta["outputs"])
        return cls(result.t, result.u, y, source=source, **kw)

    @classmethod
    def from_csv(
        cls,
        path: str | os.PathLike[str],
        *,
        time: str = "t",
        inputs: Sequence[str] = ("u",),
        outputs: Sequence[str] = ("y",),
        input_range: Sequence[tuple[float, float]] | None = None,
    ) -> IdentificationData:
        """Read a log from a CSV file with a header row.

        Parameters
        ----------
        path : str or path-like
        time : str, default "t"
            The time column.
        inputs, outputs : sequence of str, default ("u",) and ("y",)
            The input and output columns.
        input_range : sequence of (float, float), optional

        Returns
        -------
        IdentificationData

        Raises
        ------
        FileNotFoundError
            If there is no such file.
        FileFormatError
            For a missing column, a cell that is not a number (with its line), more than
            :data:`MAX_LOG_ROWS` rows, or the checks of the constructor (naming the file).
        """
        path = Path(path)
        want = [time, *inputs, *outputs]
        rows: list[list[float]] = []
        try:
            with path.open(newline="", encoding="utf-8") as fh:
                reader = csv.reader(fh)
                header = next(reader, None)
                if header is None:
                    raise FileFormatError(f"{path}: the file is empty")
                header = [h.strip() for h in header]
                missing = [c for c in want if c not in header]
                if missing:
                    raise FileFormatError(f"{path}: no column {missing} (the header has {header})")
                idx = [header.index(c) for c in want]
                for line, row in enumerate(reader, start=2):
                    if len(rows) >= MAX_LOG_ROWS:
                        raise FileFormatError(
                            f"{path}: more than {MAX_LOG_ROWS} rows; split the log"
                        )
                    if not row or all(not c.strip() for c in row):
                        continue
                    try:
                        rows.append([float(row[i]) for i in idx])
                    except (ValueError, IndexError):
                        raise FileFormatError(
                            f"{path}, line {line}: expected numbers in columns {want}, got {row}"
                        ) from None
        except UnicodeDecodeError as exc:
            raise FileFormatError(f"{path}: not UTF-8 text ({exc.reason})") from None
        if not rows:
            raise FileFormatError(f"{path}: no data rows")
        arr = np.array(rows)
        m = len(inputs)
        return cls(
            arr[:, 0],
            arr[:, 1 : 1 + m],
            arr[:, 1 + m :],
            input_names=tuple(inputs),
            output_names=tuple(outputs),
            input_range=None if input_range is None else tuple(map(tuple, input_range)),
            source=str(path),
        )

    @classmethod
    def from_arrays(
        cls,
        u: ArrayLike,
        y: ArrayLike,
        *,
        dt: float | None = None,
        t: ArrayLike | None = None,
        **kwargs: Any,
    ) -> IdentificationData:
        """A log from input and output arrays, with either times ``t`` or a sample time ``dt``.

        Parameters
        ----------
        u : array_like of shape (n_samples,) or (n_samples, n_inputs)
        y : array_like of shape (n_samples,) or (n_samples, n_outputs)
        dt : float, optional
            Sample time (the log starts at t = 0).
        t : array_like of shape (n_samples,), optional
        **kwargs
            The other fields (names, units, ``input_range``, ``source``).

        Returns
        -------
        IdentificationData

        Raises
        ------
        InvalidParameterError
            Unless exactly one of ``t`` and ``dt`` (> 0) is given.
        """
        if (t is None) == (dt is None):
            raise InvalidParameterError(f"give exactly one of t and dt, got t={t!r}, dt={dt!r}")
        if t is None:
            if not (isinstance(dt, int | float) and np.isfinite(dt) and dt > 0):
                raise InvalidParameterError(f"dt must be a positive number, got {dt!r}")
            n_u, n_y = len(np.atleast_1d(u)), len(np.atleast_1d(y))
            if n_u != n_y:  # the times come from u: "t has" would name an argument not given
                raise ShapeError(f"u has {n_u} samples and y has {n_y}: give one row per sample")
            t = np.arange(np.asarray(u).shape[0]) * float(dt)
        return cls(t, u, y, **kwargs)

    @classmethod
    def from_parquet(
        cls,
        path: str | os.PathLike[str],
        *,
        time: str = "t",
        inputs: Sequence[str] = ("u",),
        outputs: Sequence[str] = ("y",),
        input_range: Sequence[tuple[float, float]] | None = None,
    ) -> IdentificationData:
        """Read a log from a Parquet file (needs the optional pandas and pyarrow).

        Parameters
        ----------
        path : str or path-like
        time : str, default "t"
            The time column.
        inputs, outputs : sequence of str, default ("u",) and ("y",)
            The input and output columns.
        input_range : sequence of (float, float), optional
            As for :meth:`from_csv`.

        Returns
        -------
        IdentificationData

        Raises
        ------
        MissingDependencyError
            Without pandas and pyarrow (``pip install "nimc_toolbox[sweep]"``).
        FileFormatError
            For a missing column, or a file pyarrow cannot read.
        """
        try:
            import pandas as pd
            import pyarrow  # noqa: F401
        except ImportError as exc:
            raise MissingDependencyError(
                f"reading {path} needs pandas and pyarrow ({exc.name} is missing): "
                'pip install "nimc_toolbox[sweep]", or save the log as CSV'
            ) from None
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no such file: {path}")
        want = [time, *inputs, *outputs]
        try:
            frame = pd.read_parquet(path)
        except Exception as exc:  # pyarrow raises its own types for a corrupt file
            raise FileFormatError(f"{path}: not a readable Parquet file ({exc})") from None
        missing = [c for c in want if c not in frame.columns]
        if missing:
            raise FileFormatError(f"{path}: no column {missing} (it has {list(frame.columns)})")
        if len(frame) > MAX_LOG_ROWS:
            raise FileFormatError(f"{path}: more than {MAX_LOG_ROWS} rows; split the log")
        arr = frame[want].to_numpy(dtype=float)
        m = len(inputs)
        return cls(
            arr[:, 0],
            arr[:, 1 : 1 + m],
            arr[:, 1 + m :],
            input_names=tuple(inputs),
            output_names=tuple(outputs),
            input_range=None if input_range is None else tuple(map(tuple, input_range)),
            source=str(path),
        )

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write the log as CSV (time, inputs, outputs; full precision).

        Parameters
        ----------
        path : str or path-like
            A new file (an existing one is refused).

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
        with path.open("x", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["t", *self.input_names, *self.output_names])
            for k in range(self.n_samples):
                w.writerow([repr(float(v)) for v in (self.t[k], *self.u[k], *self.y[k])])
        return path

    def split(self, fraction: float) -> tuple[IdentificationData, IdentificationData]:
        """The first ``1 - fraction`` of the log and the rest (for validation).

        Parameters
        ----------
        fraction : float
            Share of the samples held out at the end, in (0, 0.9].

        Returns
        -------
        (IdentificationData, IdentificationData)
        """
        if not 0 < fraction <= 0.9:
            raise InvalidParameterError(f"fraction must be in (0, 0.9], got {fraction}")
        cut = round(self.n_samples * (1 - fraction))
        kw: dict[str, Any] = {
            "input_names": self.input_names,
            "output_names": self.output_names,
            "units": self.units,
            "input_range": self.input_range,
            "source": self.source,
        }
        return (
            IdentificationData(self.t[:cut], self.u[:cut], self.y[:cut], **kw),
            IdentificationData(self.t[cut - 1 :], self.u[cut - 1 :], self.y[cut - 1 :], **kw),
        )

    def __repr__(self) -> str:
        span = self.t[-1] - self.t[0]
        unit = self.time_unit()
        src = f", source={self.source!r}" if self.source else ""
        return (
            f"IdentificationData({self.n_samples} samples, dt={self.dt:.6g} {unit}, "
            f"span {span:.6g} {unit}, inputs={list(self.input_names)}, "
            f"outputs={list(self.output_names)}{src})"
        )
