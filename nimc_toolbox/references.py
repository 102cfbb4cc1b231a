"""Reference signals, at any operating level or standard ones sized by the plant.

Signals at any operating level are made by :func:`square`, :func:`sine` and
:func:`steps`; a standard one is asked for by name and sized by the plant's operating
range.

The named references ``"square"`` (alternates every half ``period`` between the top
and the bottom of the operating range, starting from its middle), ``"step"`` (jumps
once at t = 0+ from the middle to the top) and ``"sine"`` (around the middle) use each
output's ``Plant.operating_range``: the dissertation's plants set theirs (the inverted
pendulum ±0.2 rad, the robot's theta ±0.5 rad and r in [0.7, 1.3] m, the others ±0.5);
any other plant without one gets ±0.5. The square wave and the sine have period 10 (in
the plant's time unit), or the one a :class:`StandardReference` gives
(``compare``, ``sweep`` and the CLI scale it to the filter's settling time,
:func:`~nimc_toolbox.filters.run_scales`).
A run with a named reference starts at rest at the middle of the range
(:func:`initial_state`); with any other reference at rest at r(0).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._validation import as_real_array, check_positive
from .exceptions import InvalidParameterError, ShapeError
from .filters import DiscreteFilter, FilterSpec, RunScales, run_scales, transfer_functions
from .plants import Plant

__all__ = [
    "REFERENCES",
    "Reference",
    "RunDefaults",
    "StandardReference",
    "initial_state",
    "parse_reference",
    "reference_signal",
    "run_defaults",
    "scaled_reference",
    "sine",
    "square",
    "standard_reference",
    "steps",
]

PERIOD = 10.0
REFERENCES = ("square", "step", "sine")
"""The named standard references (:func:`standard_reference`)."""


def _levels(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """(half span, middle) of each output's operating range."""
    lo, hi = np.array(plant.operating_range, dtype=float).T
    return 0.5 * (hi - lo), 0.5 * (hi + lo)


def standard_reference(
    name: str, plant: Plant, t: np.ndarray, period: float = PERIOD
) -> np.ndarray:
    """A named standard reference on the time grid ``t``.

    Parameters
    ----------
    name : {"square", "step", "sine"}
        Which reference (see the module docstring).
    plant : Plant
        The plant whose operating range sets the levels.
    t : numpy.ndarray of shape (n_samples,)
        Time grid (s).
    period : float, default 10
        Period of the square wave and the sine (unused by the step).

    Returns
    -------
    numpy.ndarray of shape (n_samples, n_outputs)

    Raises
    ------
    InvalidParameterError
        For an unknown ``name``.
    """
    period = check_positive(period, "period")
    amp, off = _levels(plant)
    t = np.asarray(t, dtype=float)[:, None]
    if name == "square":
        shape = np.where(np.sin(2 * np.pi * t / period) >= 0.0, 1.0, -1.0)
        shape[t[:, 0] <= 0.0] = 0.0
    elif name == "step":
        shape = (t > 0.0).astype(float)
    elif name == "sine":
        shape = np.sin(2 * np.pi * t / period)
    else:
        raise InvalidParameterError(f"unknown reference {name!r}; choose from {list(REFERENCES)}")
    return off + amp * shape


@dataclass(frozen=True)
class StandardReference:
    """A named standard reference with a period of its own (in the plant's time unit).

    Parameters
    ----------
    name : {"square", "step", "sine"}
        As :func:`standard_reference` takes it.
    period : float, default 10
        Period of the square wave and the sine.
    """

    name: str
    period: float = PERIOD

    def __post_init__(self) -> None:
        if self.name not in REFERENCES:
            raise InvalidParameterError(
                f"unknown reference {self.name!r}; choose from {list(REFERENCES)}"
            )
        object.__setattr__(self, "period", check_positive(self.period, "period"))


def scaled_reference(reference: object, period: float) -> object:
    """A named reference with the given ``period``; anything else as it is.

    Parameters
    ----------
    reference : str, Reference, array or callable
        What a run was given.
    period : float
        The period a named square wave or sine should have
        (:func:`~nimc_toolbox.filters.run_scales`).

    Returns
    -------
    str, StandardReference or the input
        The name itself where its period would be the default's (or it has none, the
        step), so such runs are recorded exactly as before; a
        :class:`StandardReference` otherwise.
    """
    if isinstance(reference, str) and reference in ("square", "sine") and period != PERIOD:
        return StandardReference(reference, period)
    return reference


@dataclass(frozen=True)
class RunDefaults:
    """A run's dt, horizon and reference, each as given or in the filter's time scale.

    Attributes
    ----------
    dt, t_final : float
    reference : str, StandardReference, Reference, array or callable
        A named square wave or sine with the period of the filter's time scale.
    scales : RunScales
        :func:`~nimc_toolbox.filters.run_scales` of the filter.
    """

    dt: float
    t_final: float
    reference: object
    scales: RunScales


def run_defaults(
    filter: FilterSpec,
    n_channels: int,
    dt: float | None = None,
    t_final: float | None = None,
    reference: object = "square",
) -> RunDefaults:
    """What ``compare``, ``sweep``, ``tune_baseline`` and the CLI run with.

    Parameters
    ----------
    filter : FilterSpec
        The reference filter, whose settling time sets the defaults.
    n_channels : int
        Its channels (the plant's outputs).
    dt, t_final : float, optional
        Given values are kept; None takes :func:`~nimc_toolbox.filters.run_scales`'s.
    reference : str, Reference, array or callable, default "square"
        A named square wave or sine gets the scales' period (:func:`scaled_reference`).

    Returns
    -------
    RunDefaults

    Raises
    ------
    InvalidParameterError
        If a given ``dt`` is too coarse for the filter (checked here, before any run: a
        comparison's runs in worker processes would otherwise each fail on it).
    """
    scales = run_scales(filter, n_channels)
    if dt is not None and not isinstance(filter, DiscreteFilter):
        DiscreteFilter(transfer_functions(filter, n_channels), dt)  # its dt check
    return RunDefaults(
        scales.dt if dt is None else dt,
        scales.t_final if t_final is None else t_final,
        scaled_reference(reference, scales.period),
        scales,
    )


def initial_state(plant: Plant, y0: ArrayLike | None = None) -> np.ndarray:
    """The rest state with outputs ``y0`` (default the middle of the operating range).

    Parameters
    ----------
    plant : Plant
        The plant whose state is built.
    y0 : float or array_like of shape (n_outputs,), optional
        The outputs at rest (one number for all); default the middle of each output's
        operating range.

    Returns
    -------
    numpy.ndarray of shape (n_states,)
        (y0, 0, ..., 0): every derivative zero; for a state-space plant the equilibrium
        state with outputs y0 (:meth:`~nimc_toolbox.plants.Plant.rest_state`).
    """
    if y0 is None:
        _, y0 = _levels(plant)
    y0 = np.broadcast_to(np.asarray(y0, dtype=float), (plant.n_outputs,))
    return plant.rest_state(y0)


def _levels_array(value: ArrayLike, name: str) -> np.ndarray:
    if value is None:
        raise InvalidParameterError(f"{name} must be a number or one number per output, got None")
    arr = np.atleast_1d(as_real_array(value, name))
    if arr.ndim != 1 or arr.size == 0:
        raise ShapeError(f"{name} must be a number or one number per output, got shape {arr.shape}")
    return arr


@dataclass(frozen=True)
class Reference:
    """A reference signal r(t) at any operating level, one column per output.

    Made by :func:`square`, :func:`sine` or :func:`steps`; evaluated on a time grid by
    :meth:`sample` (or called with one time). Values given as one number hold for every
    output; arrays give one per output.

    Parameters
    ----------
    kind : {"square", "sine", "steps"}
        The signal's form.
    a, b : numpy.ndarray of shape (1,) or (q,)
        The square wave's low and high levels, or the sine's offset and amplitude; for
        steps both are the first level.
    period : float, default 0.0
        Period (s) of the square wave or the sine; unused by steps.
    times : numpy.ndarray of shape (n_steps,), optional
        Increasing switching times (s) of steps.
    levels : numpy.ndarray of shape (n_steps, q), optional
        The level of steps from each switching time on.
    """

    kind: str
    a: np.ndarray
    b: np.ndarray
    period: float = 0.0
    times: np.ndarray | None = None
    levels: np.ndarray | None = None

    def sample(self, t: ArrayLike, n_outputs: int = 1) -> np.ndarray:
        """Evaluate r on the time grid ``t``.

        Parameters
        ----------
        t : array_like of shape (n_samples,)
            Times (s).
        n_outputs : int, default 1
            Number of plant outputs; a one-channel reference is repeated for each.

        Returns
        -------
        numpy.ndarray of shape (n_samples, n_outputs)

        Raises
        ------
        ShapeError
            If the reference has several channels but not ``n_outputs`` of them.
        """
        t = np.asarray(t, dtype=float).reshape(-1, 1)
        if self.kind == "square":
            high = np.sin(2 * np.pi * t / self.period) >= 0.0
            high[t[:, 0] <= 0.0] = False
            out = np.where(high, self.b, self.a)
        elif self.kind == "sine":
            out = self.a + self.b * np.sin(2 * np.pi * t / self.period)
        else:
            idx = np.searchsorted(self.times, t[:, 0], side="left") - 1
            out = self.levels[np.clip(idx, 0, len(self.levels) - 1)]
        out = np.asarray(out, dtype=float)
        width = out.shape[1] if out.ndim == 2 else 1
        if width == 1 and n_outputs > 1:
            out = np.repeat(out.reshape(-1, 1), n_outputs, axis=1)
        elif width != n_outputs:
            raise ShapeError(
                f"the {self.kind} reference has {width} channels for {n_outputs} plant outputs"
            )
        return out.reshape(len(t), n_outputs)

    def __call__(self, t: float) -> np.ndarray:
        """Evaluate r(t) at one time.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        numpy.ndarray of shape (n_channels,)
            One value per channel the reference was given (see :attr:`width`).
        """
        row = self.sample([t], self.width)
        return row[0]

    @property
    def width(self) -> int:
        """Number of channels the reference was given (1 means: the same for all)."""
        if self.levels is not None:
            return self.levels.shape[1]
        return max(self.a.size, self.b.size)

    @property
    def start(self) -> np.ndarray:
        """r(0), where a run starts from (its equilibrium)."""
        return self.__call__(0.0)


def square(low: ArrayLike, high: ArrayLike, period: float) -> Reference:
    """A square wave: r = ``low`` for t <= 0, ``high`` on the first half period, then ``low``.

    Parameters
    ----------
    low, high : float or array of shape (q,)
        The two levels (per output, or one for all).
    period : float
        Period (s), > 0.

    Returns
    -------
    Reference
    """
    lo, hi = _levels_array(low, "low"), _levels_array(high, "high")
    return Reference("square", lo, hi, check_positive(period, "period"))


def sine(offset: ArrayLike, amplitude: ArrayLike, period: float) -> Reference:
    """A sine wave r = offset + amplitude sin(2 pi t / period), per output or one for all.

    Parameters
    ----------
    offset, amplitude : float or array of shape (q,)
        The middle level and the amplitude (per output, or one for all).
    period : float
        Period (s), > 0.

    Returns
    -------
    Reference

    Raises
    ------
    ShapeError
        If ``offset`` or ``amplitude`` is not a number or a 1-D array.
    InvalidParameterError
        If a level is not finite or ``period`` is not a positive number.
    NonFiniteError
        If ``period`` is NaN or infinite.
    """
    return Reference(
        "sine",
        _levels_array(offset, "offset"),
        _levels_array(amplitude, "amplitude"),
        check_positive(period, "period"),
    )


def steps(times: Sequence[float], levels: ArrayLike) -> Reference:
    """Piecewise-constant levels: r = levels[i] on (times[i], times[i + 1]].

    Parameters
    ----------
    times : sequence of float, increasing
        Switching times (s); before ``times[0]`` (and at it) r = levels[0].
    levels : array of shape (len(times),) or (len(times), q)

    Returns
    -------
    Reference
    """
    tt = as_real_array(times, "times", finite=False).reshape(-1)
    lv = as_real_array(levels, "levels", finite=False)
    lv = lv.reshape(-1, 1) if lv.ndim == 1 else lv
    if tt.size == 0 or lv.ndim != 2 or lv.shape[0] != tt.size:
        raise ShapeError(
            f"steps needs one level row per time: {tt.size} times, levels of shape "
            f"{np.shape(levels)}"
        )
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(lv))):
        raise InvalidParameterError("steps: times and levels must be finite")
    if np.any(np.diff(tt) <= 0):
        raise InvalidParameterError(f"steps: times must increase, got {tt.tolist()}")
    return Reference("steps", lv[0], lv[0], times=tt, levels=lv)


def parse_reference(text: str) -> Reference | str:
    """Read a reference given on the command line.

    Parameters
    ----------
    text : str
        ``square:LOW:HIGH:PERIOD``, ``sine:OFFSET:AMPLITUDE:PERIOD``,
        ``steps:T0=L0,T1=L1,...`` or a standard name (``"square"``, ``"step"``,
        ``"sine"``).

    Returns
    -------
    Reference or str
        The reference, or the standard name unchanged.

    Raises
    ------
    InvalidParameterError
        If ``text`` is none of these forms, or its numbers do not make a valid reference.
    """
    name, _, rest = text.partition(":")
    try:
        if name in REFERENCES and not rest:
            return name
        if name in ("square", "sine"):
            a, b, period = (float(x) for x in rest.split(":"))
            return square(a, b, period) if name == "square" else sine(a, b, period)
        if name == "steps":
            pairs = [p.split("=") for p in rest.split(",")]
            return steps([float(t) for t, _ in pairs], [float(v) for _, v in pairs])
    except ValueError:
        pass
    raise InvalidParameterError(
        f"reference {text!r}: use square:LOW:HIGH:PERIOD, sine:OFFSET:AMPLITUDE:PERIOD, "
        f"steps:T0=L0,T1=L1,... or one of {list(REFERENCES)}"
    )


def reference_signal(
    reference: str | Reference | np.ndarray | Callable[[float], object],
    plant: Plant,
    t: np.ndarray,
) -> np.ndarray:
    """Resolve a reference given as a name, an array over ``t`` or a callable of t.

    Parameters
    ----------
    reference : str, Reference, numpy.ndarray or callable
        A standard name (:func:`standard_reference`), a :class:`StandardReference`, a
        :class:`Reference`, the values on ``t`` (shape (n_samples,) or (n_samples,
        n_outputs)) or a function of one time returning one value or one per output.
    plant : Plant
        The plant to be controlled.
    t : numpy.ndarray of shape (n_samples,)
        Time grid (s).

    Returns
    -------
    numpy.ndarray of shape (n_samples, n_outputs)

    Raises
    ------
    ShapeError
        If the values do not have one row per time and one column (or one per output).
    InvalidParameterError
        For an unknown name, or values that are not finite.
    """
    q = plant.n_outputs
    if isinstance(reference, str):
        return standard_reference(reference, plant, t)
    if isinstance(reference, StandardReference):
        return standard_reference(reference.name, plant, t, reference.period)
    if isinstance(reference, Reference):
        return reference.sample(t, q)
    if callable(reference):
        values = np.array([np.asarray(reference(float(tk)), dtype=float).reshape(-1) for tk in t])
    else:
        values = np.asarray(reference, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    if values.shape == (len(t), 1) and q > 1:
        values = np.repeat(values, q, axis=1)
    if values.shape != (len(t), q):
        raise ShapeError(
            f"reference must have shape ({len(t)},) or ({len(t)}, {q}) on the time grid, "
            f"got {values.shape}"
        )
    bad = ~np.isfinite(values)
    if bad.any():
        k, j = (int(i) for i in np.argwhere(bad)[0])
        raise InvalidParameterError(
            f"reference must be finite on the whole time grid: {int(bad.any(axis=1).sum())} "
            f"of {len(t)} samples are not, the first at sample {k} (t = {t[k]:.6g}), output "
            f"{plant.outputs[j]!r}, value {values[k, j]}"
        )
    return values
