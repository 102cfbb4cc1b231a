"""``export_c``: a controller's step as a self-contained C source and header.

The controller is copied, reset at ``dt`` and ``y0`` and asked for its
:meth:`~nimc_toolbox.controllers._protocols.Compilable.casadi_step`; the C text is
:func:`~nimc_toolbox.simulation._c_source.c_files`'s. The user's controller is never
touched. Every controller with a symbolic step can be exported: the exact (affine) and
fuzzy NIMC, the fuzzy one also with the adaptive strategy (§3.8 and RLS in the C),
:class:`~nimc_toolbox.controllers.PID` and
:class:`~nimc_toolbox.controllers.PIDFLC`; the others raise
:class:`~nimc_toolbox.exceptions.NotCompilableError` with the reason.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._files import check_destination, write_text_atomic
from .._validation import as_real_array, check_bool, check_positive
from ..controllers import Compilable, Controller, SignalSlot
from ..exceptions import InvalidParameterError, NotCompilableError
from ..simulation import c_files, check_c_name

__all__ = ["RESET_PROBE", "ExportedC", "check_export_folder", "export_c", "reset_map"]


@dataclass(frozen=True)
class ExportedC:
    """What :func:`export_c` wrote.

    Attributes
    ----------
    source, header : pathlib.Path
        ``<name>.c`` and ``<name>.h``.
    name : str
        Prefix of the C names (``<name>_init``, ``<name>_step``, ...).
    dt : float
        Sampling period the controller was built for (s).
    n_outputs : int
        q: entries of r, y and u.
    n_states : int
        Size of the controller state (an adaptive export keeps ``n_cov`` of its entries,
        the covariances, in ``state.cov`` and the others in ``state.x``:
        ``<NAME>_N_STATES`` is ``n_states - n_cov``).
    x0 : numpy.ndarray of shape (n_states,)
        The state ``<name>_init`` sets.
    signals : tuple of SignalSlot
        Layout of ``state.signals``.
    faults : tuple of str
        Message of each fault code, code 1 first.
    blocks : tuple of str
        C names of the block functions in the source.
    n_cov : int, default 0
        Entries of ``state.cov`` (the RLS covariances of an adaptive export, column by
        column, only their upper triangles kept up to date); 0 if not adaptive.
    has_reset : bool, default False
        Whether the source has ``<name>_reset(state, y0)`` (the controller's reset is
        affine in y0: :func:`reset_map`).
    """

    source: Path
    header: Path
    name: str
    dt: float
    n_outputs: int
    n_states: int
    x0: np.ndarray
    signals: tuple[SignalSlot, ...]
    faults: tuple[str, ...]
    blocks: tuple[str, ...]
    n_cov: int = 0
    has_reset: bool = False


def _n_outputs(controller: Any) -> int | None:
    for attr in ("q", "n_outputs"):
        value = getattr(controller, attr, None)
        if isinstance(value, int | np.integer) and value >= 1:
            return int(value)
    return None


def _destination(path: str | os.PathLike[str], name: str | None, default: str) -> tuple:
    target = Path(path)
    if target.suffix == ".c":
        stem = target.stem if name is None else name
        return target.parent, check_c_name(stem), target.name
    folder = target
    stem = check_c_name(default if name is None else name)
    return folder, stem, f"{stem}.c"


def check_export_folder(folder: Path, names: list[str], *, overwrite: bool) -> None:
    """Check, before any work, that ``names`` can be written into ``folder`` (made if missing).

    Parameters
    ----------
    folder : pathlib.Path
        The export folder; it may be missing if it can be made.
    names : list of str
        The files to be written there (``<name>.c``, ``<name>.h``).
    overwrite : bool
        Allow replacing existing files.

    Raises
    ------
    InvalidParameterError
        ``folder`` is a file, its nearest existing ancestor is not a writable folder, or
        a file of ``names`` exists and ``overwrite`` is False.
    """
    if folder.exists() or folder.is_symlink():
        if not folder.is_dir():
            raise InvalidParameterError(f"path: {str(folder)!r} is not a folder")
        for name in names:
            check_destination(folder / name, overwrite=overwrite)
        return
    ancestor = folder.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InvalidParameterError(
            f"path: {str(folder)!r} cannot be made: {str(ancestor)!r} is not a folder"
        )
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InvalidParameterError(
            f"path: {str(folder)!r} cannot be made: {str(ancestor)!r} is not writable"
        )


def export_c(
    controller: Controller,
    path: str | os.PathLike[str],
    dt: float,
    y0: Any = None,
    *,
    name: str | None = None,
    overwrite: bool = False,
    time_unit: str = "s",
) -> ExportedC:
    """Write a controller's step as a self-contained C source and header.

    The controller is deep-copied and reset at ``dt`` and ``y0``; ``<name>_init`` sets
    the state that reset left. Per sample, ``<name>_step(&state, r_k, y_{k-1}, u)``
    computes ``u_k`` exactly as the controller's ``step`` does (to round-off) and
    returns its fault code (0: none). ``<name>_reset(&state, y0)`` puts it at rest at
    other outputs, as ``reset(dt, y0)`` would (every controller of the toolbox: its
    reset is affine in y0, which :func:`reset_map` measures; :attr:`ExportedC.has_reset`).
    The math is CasADi's generated code, one C function per block of the step; the
    files need only libm (``-lm``). See :mod:`nimc_toolbox.simulation._c_source` for the
    API in the header.

    Parameters
    ----------
    controller : Controller
        A controller with ``casadi_step()`` (:class:`~nimc_toolbox.controllers.NIMC`,
        adaptive only with a fuzzy inverse, :class:`~nimc_toolbox.controllers.PID`,
        :class:`~nimc_toolbox.controllers.PIDFLC`); it is not modified.
    path : str or path-like
        A folder (created if missing; the files are ``<name>.c`` and ``<name>.h`` in
        it), or the ``.c`` file to write (the header goes next to it, and the file's
        stem is the default name).
    dt : float
        Sampling period in ``time_unit``, > 0.
    y0 : array_like of shape (q,), optional
        The outputs the controller starts at rest at; default zeros.
    name : str, optional
        Prefix of the C names, a C identifier; default the ``.c`` file's stem, else the
        controller's class name in lower case (``nimc``, ``pid``, ``pidflc``).
    overwrite : bool, default False
        Replace files that exist already.
    time_unit : str, default "s"
        The plant's time unit (``Plant.time_unit``), which ``dt`` is in: the header says
        it, with the period in seconds for ms, min, h and d (a firmware timer that took
        ``dt = 0.01`` as seconds on a plant in hours would sample 3600 times too fast).

    Returns
    -------
    ExportedC

    Raises
    ------
    NotCompilableError
        If the controller has no symbolic step (e.g. an adaptive exact NIMC, a root-finding
        exact inverse, a rule base with a user's membership function) or its step calls
        something CasADi writes no C for (a CVODES internal model), with the reason.
    InvalidParameterError
        For a bad ``dt``, ``y0``, ``name`` or destination (an existing file without
        ``overwrite``).
    """
    dt = check_positive(dt, "dt")
    overwrite = check_bool(overwrite, "overwrite")
    if not isinstance(controller, Controller):
        raise InvalidParameterError(
            "controller must implement reset(dt, y0) and step(r, y) -> u, got "
            f"{type(controller).__name__}"
        )
    if not isinstance(controller, Compilable):
        raise NotCompilableError(
            f"export_c needs a controller with casadi_step(); {type(controller).__name__} has none"
        )
    folder, stem, source_name = _destination(path, name, type(controller).__name__.lower())
    q = _n_outputs(controller)
    if y0 is None:
        if q is None:
            raise InvalidParameterError(
                f"y0 is needed: {type(controller).__name__} does not say how many outputs "
                "it controls"
            )
        y0 = np.zeros(q)
    y0 = as_real_array(y0, "y0").reshape(-1)
    if q is not None and y0.shape != (q,):
        raise InvalidParameterError(f"y0 must have shape ({q},), got {y0.shape}")
    check_export_folder(folder, [source_name, f"{stem}.h"], overwrite=overwrite)
    work = copy.deepcopy(controller)
    work.reset(dt, y0.copy())
    try:
        step = work.casadi_step()
        if step.data is not None:
            raise NotCompilableError("its step reads a recorded sequence (data)")
        if step.check is not None:  # e.g. the unrolled Newton inverse of a non-affine plant
            raise NotCompilableError(
                "its compiled step is checked against the Python path after every run "
                "(an exact inverse that solves f = 0 by Newton's method); C has no such check"
            )
        reset = reset_map(controller, dt, y0.size)
        unit = str(time_unit)
        files = c_files(step, stem, dt, repr(controller), reset=reset, time_unit=unit)
    except NotCompilableError as exc:
        raise NotCompilableError(f"{controller!r} cannot be exported to C: {exc}") from exc
    if folder.exists() and not folder.is_dir():
        raise InvalidParameterError(f"path: {str(folder)!r} is not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    source = check_destination(folder / source_name, overwrite=overwrite)
    header = check_destination(folder / f"{stem}.h", overwrite=overwrite)
    write_text_atomic(header, files.header, overwrite=overwrite)
    write_text_atomic(source, files.source, overwrite=overwrite)
    return ExportedC(
        source=source,
        header=header,
        name=stem,
        dt=dt,
        n_outputs=int(step.function.size1_in(1)),
        n_states=step.n_states,
        x0=np.asarray(step.x0, dtype=float).copy(),
        signals=step.signals,
        faults=step.faults,
        blocks=files.blocks,
        n_cov=0 if step.staged is None else step.staged.n_cov,
        has_reset=reset is not None,
    )


RESET_PROBE = (0.3711, -0.5923, 0.8117, -0.2459)
"""Outputs (repeated to q entries) at which :func:`reset_map` checks the affine map
against the controller's own ``reset``."""


def reset_map(controller: Controller, dt: float, q: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The controller's state after ``reset(dt, y0)`` as ``x0(y0) = base + J y0``, if it is so.

    Every controller of the toolbox puts its state at rest affinely in ``y0`` (a filter
    at its steady state, past outputs equal to y0, zero integrators; the adapted
    parameters do not depend on y0). The map is measured, not assumed: ``reset`` at
    ``y0 = 0`` and at each unit vector gives ``base`` and ``J``, and a third ``reset``
    at :data:`RESET_PROBE` must agree with it to 1e-9 of the state's size; otherwise
    there is no affine map and None is returned (the export then has no
    ``<name>_reset``).

    Parameters
    ----------
    controller : Controller
        Not modified (each reset is on a copy).
    dt : float
    q : int
        Entries of y0.

    Returns
    -------
    (base, J) : (numpy.ndarray of shape (n_states,), numpy.ndarray of shape (n_states, q))
        Or None.
    """

    def state(y: np.ndarray) -> np.ndarray:
        work = copy.deepcopy(controller)
        work.reset(dt, y.copy())
        return np.asarray(work.casadi_step().x0, dtype=float)

    try:
        base = state(np.zeros(q))
        J = np.column_stack([state(np.eye(q)[i]) - base for i in range(q)])
        probe = np.resize(np.asarray(RESET_PROBE), q)
        want = state(probe)
    except (ArithmeticError, ValueError, NotCompilableError, InvalidParameterError):
        return None  # e.g. a reset that refuses y0 = 0 (outside a plant's range)
    got = base + J @ probe
    scale = 1.0 + np.abs(want).max(initial=0.0)
    if not np.all(np.isfinite(got)) or np.abs(got - want).max(initial=0.0) > 1e-9 * scale:
        return None
    return base, J
