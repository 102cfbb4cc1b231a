"""Standard reference signals, by name, sized for each of the seed's plants.

``"square"`` (the default of the chapter-4 style runs) alternates between two levels
every half ``period``; ``"step"`` jumps once at t = 0+; ``"sine"`` is smooth. The
amplitudes keep every plant in its sensible region: the inverted pendulum well inside
±pi/2 (0.2 rad), the robot's prismatic link above zero (r around 1 m).

=================  ====================  ===========================================
plant              channel               levels (square / step) and sine amplitude
=================  ====================  ===========================================
inverted_pendulum  theta (rad)           ±0.2 (square), 0.2 (step), 0.2 sin
pendulum           theta (rad)           ±0.5, 0.5, 0.5 sin
van_der_pol        y                     ±0.5, 0.5, 0.5 sin
cylindrical_robot  theta (rad), r (m)    theta ±0.5 / r 1.0 ± 0.3; 0.5 / 1.3; sines
other plants       every output          ±0.5, 0.5, 0.5 sin
=================  ====================  ===========================================

The square wave and the sine have period 10 s; the robot's r channel starts at its
offset 1.0 (pass ``x0`` with r = 1 to :func:`~nimc_toolbox.simulate`; the named
references come with that initial state, see :func:`initial_state`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .exceptions import InvalidParameterError, ShapeError
from .plants import Plant

__all__ = ["REFERENCES", "initial_state", "reference_signal", "standard_reference"]

PERIOD = 10.0
REFERENCES = ("square", "step", "sine")

_LEVELS = {  # per plant: (amplitude per channel, offset per channel)
    "inverted_pendulum": ([0.2], [0.0]),
    "cylindrical_robot": ([0.5, 0.3], [0.0, 1.0]),
}


def _levels(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    amp, off = _LEVELS.get(plant.name, ([0.5] * plant.n_outputs, [0.0] * plant.n_outputs))
    return np.array(amp, dtype=float), np.array(off, dtype=float)


def standard_reference(name: str, plant: Plant, t: np.ndarray) -> np.ndarray:
    """A named standard reference on the time grid ``t``.

    Parameters
    ----------
    name : {"square", "step", "sine"}
    plant : Plant
    t : numpy.ndarray of shape (n_samples,)

    Returns
    -------
    numpy.ndarray of shape (n_samples, n_outputs)
    """
    amp, off = _levels(plant)
    t = np.asarray(t, dtype=float)[:, None]
    if name == "square":
        shape = np.where(np.sin(2 * np.pi * t / PERIOD) >= 0.0, 1.0, -1.0)
        shape[t[:, 0] <= 0.0] = 0.0
    elif name == "step":
        shape = (t > 0.0).astype(float)
    elif name == "sine":
        shape = np.sin(2 * np.pi * t / PERIOD)
    else:
        raise InvalidParameterError(f"unknown reference {name!r}; choose from {list(REFERENCES)}")
    return off + amp * shape


def initial_state(plant: Plant) -> np.ndarray:
    """The rest state the named references start from (outputs at their offsets)."""
    _, off = _levels(plant)
    return np.concatenate([off, np.zeros(plant.n_states - plant.n_outputs)])


def reference_signal(
    reference: str | np.ndarray | Callable[[float], object], plant: Plant, t: np.ndarray
) -> np.ndarray:
    """Resolve a reference given as a name, an array over ``t`` or a callable of t.

    Returns
    -------
    numpy.ndarray of shape (len(t), n_outputs)
    """
    q = plant.n_outputs
    if isinstance(reference, str):
        return standard_reference(reference, plant, t)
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
    if not np.all(np.isfinite(values)):
        raise InvalidParameterError("reference must be finite on the whole time grid")
    return values
