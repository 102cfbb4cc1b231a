"""The compiled closed loop: plant and controller as one CasADi step, run by ``mapaccum``.

:func:`closed_loop_function` composes a plant stepper's ``step_function(s, u, p)`` and a
controller's :class:`~nimc_toolbox.controllers.StepFunction` into one sample of the loop
with the runner's timing (the sampling convention, docs/theory/structure.md):

    (x_c, u_k) = controller(x_c, r_k, y_{k-1})      s_k = plant(s_{k-1}, u_k, p)
    y_k = s_k[:q] + d_k                               (the plant's output)

With a sensor (``sensor=True``) the loop carries the measurement
Q(y_k + n_k) (:func:`~nimc_toolbox.estimation.quantize`) to the controller instead:
the noise n_k comes in as data beside d_k and the quantiser steps after p.

:func:`run_compiled` advances it over the horizon in chunks of :data:`CHUNK` samples
(one ``mapaccum`` call each, the last chunk padded), and stops at the first chunk where
the run went bad, so a diverging run costs little and a progress bar can follow it.
The chunk function is expanded to SX when every block allows it (RK, collocation and
symplectic plants; CVODES/IDAS stay MX and call the integrator), and JIT-compiled with
the system C compiler when asked (:func:`~nimc_toolbox.simulation._jit.compile_function`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..controllers import StepFunction, lift_constants
from ._jit import compile_function

__all__ = ["CHUNK", "CompiledRun", "closed_loop_function", "lifted_loop", "run_compiled"]

CHUNK = 1000
"""Samples per ``mapaccum`` call of the compiled loop."""

CHUNK_STATES = 1 << 22
"""At most this many loop-state entries per chunk (32 MB): a loop with a large state
(an adaptive NIMC carries its L x L covariances) runs shorter chunks."""


def closed_loop_function(
    plant_step: ca.Function, controller: StepFunction, q: int, *, sensor: bool = False
) -> ca.Function:
    """One sample of the closed loop (see the module docstring).

    Parameters
    ----------
    plant_step : casadi.Function
        ``(s, u, p) -> s_next`` of the plant's stepper.
    controller : StepFunction
        The controller's step.
    q : int
        Number of outputs (and inputs).
    sensor : bool, default False
        Measure through a sensor: ``d`` is then (d_k, n_k), of length 2q, and ``p`` is
        the plant's parameters followed by the q quantiser steps (0: none).

    Returns
    -------
    casadi.Function
        ``loop_step(z, r, d, p) -> (z_next, u, y, signals, fault)`` with z = (s, x_c,
        y_{k-1}) (y_{k-1} as the controller sees it); y the plant's output; fault =
        (controller fault code, 1 if the plant state is not finite).
    """
    return _cached_loop(plant_step, controller.function, _shape(controller, q, sensor), 0)


def lifted_loop(
    plant_step: ca.Function, controller: StepFunction, q: int, *, sensor: bool = False
) -> tuple[ca.Function, np.ndarray]:
    """:func:`closed_loop_function` with the controller's numbers as inputs.

    The controller's :attr:`~nimc_toolbox.controllers.StepFunction.parametric` form is
    used where it has one; otherwise its step goes through
    :func:`~nimc_toolbox.controllers.lift_constants`: the loop (and below it the
    ``mapaccum`` chunk and the JIT library) is then one per structure of the controller,
    whatever its numbers, and the numbers travel in ``p``.

    Parameters
    ----------
    plant_step, controller, q, sensor
        As :func:`closed_loop_function`.

    Returns
    -------
    loop : casadi.Function
        As :func:`closed_loop_function`'s, except that ``p`` is followed by ``c``.
    c : numpy.ndarray of shape (n_constants,)
        The controller's numbers, to append to ``p`` (empty when the step could not be
        lifted: the loop is then :func:`closed_loop_function`'s own).
    """
    par = controller.parametric  # the step built with its numbers as an input
    if par is not None:
        shape = _shape(controller, q, sensor)
        return _cached_loop(plant_step, par.function, shape, par.numbers.size), par.numbers
    lifted = lift_constants(controller.function) if controller.expand else None
    if lifted is None:
        return closed_loop_function(plant_step, controller, q, sensor=sensor), np.zeros(0)
    nc = lifted.constants.size
    loop = _cached_loop(plant_step, lifted.function, _shape(controller, q, sensor), nc)
    return loop, lifted.constants


def _shape(controller: StepFunction, q: int, sensor: bool) -> tuple[int, int, bool, int]:
    """(states, q, sensor, data columns) of a loop of ``controller``."""
    m = 0 if controller.data is None else int(controller.data.shape[1])
    return controller.n_states, q, sensor, m


def _cached_loop(
    plant_step: ca.Function, step: ca.Function, shape: tuple[int, int, bool, int], n_const: int
) -> ca.Function:
    key = (id(plant_step), id(step), shape, n_const)
    hit = _LOOPS.get(key)
    if hit is not None and hit[0] is plant_step and hit[1] is step:
        return hit[2]
    loop = _loop_function(plant_step, step, *shape, n_const)
    if len(_LOOPS) >= 32:
        _LOOPS.pop(next(iter(_LOOPS)))
    _LOOPS[key] = (plant_step, step, loop)  # kept: their ids stay theirs
    return loop


_LOOPS: dict[tuple, tuple] = {}
"""Closed-loop step functions by (plant step, controller step, q, sensor): a plant and
a controller whose steps are shared (gains in the state, e.g. the PID-FLC) build the
loop, and below its chunk, once."""

_CHUNKS: dict[tuple, tuple] = {}
"""``mapaccum`` chunk functions by (loop, size, expand)."""


def _loop_function(
    plant_step: ca.Function,
    step: ca.Function,
    nc: int,
    q: int,
    sensor: bool,
    n_data: int,
    n_const: int,
) -> ca.Function:
    """:func:`closed_loop_function` built anew.

    ``n_data``: the step reads that many entries of data, the last of d (its
    :attr:`~nimc_toolbox.controllers.StepFunction.data` row); ``n_const``: it takes
    that many lifted numbers, the last entries of p.
    """
    ns = plant_step.size1_in(0)
    nparam = plant_step.size1_in(2)
    z = ca.MX.sym("z", ns + nc + q)
    nd, npl = (2 * q, nparam + q) if sensor else (q, nparam)
    r, d = ca.MX.sym("r", q), ca.MX.sym("d", nd + n_data)
    p = ca.MX.sym("p", npl + n_const)
    s, xc, y_prev = z[:ns], z[ns : ns + nc], z[ns + nc :]
    extra = ([d[nd:]] if n_data else []) + ([p[npl:]] if n_const else [])
    xc_next, u, sig, fault = step(xc, r, y_prev, *extra)
    s_next = plant_step(s, u, p[:nparam])
    y = s_next[:q] + d[:q]
    seen = y
    if sensor:
        steps = p[nparam:npl]
        on = steps > 0  # 0 or 1 per output: the blend below is exact for finite values
        safe = steps + (1 - on)
        raw = y + d[q:nd]
        seen = on * (ca.floor(raw / safe + 0.5) * safe) + (1 - on) * raw
    # a NaN or infinite state; not x - x == 0, which CasADi simplifies to true
    bad = ca.sum1(ca.logic_not(ca.fabs(s_next) < ca.inf)) > 0
    return ca.Function(
        "loop_step",
        [z, r, d, p],
        [ca.vertcat(s_next, xc_next, seen), u, y, sig, ca.vertcat(fault, bad)],
        ["z", "r", "d", "p"],
        ["z_next", "u", "y", "signals", "fault"],
    )


@dataclass(frozen=True)
class CompiledRun:
    """What :func:`run_compiled` returns.

    Attributes
    ----------
    u, y : numpy.ndarray of shape (n_done, q)
        Inputs and measured outputs of samples 1 ... n_done.
    signals : numpy.ndarray of shape (n_done, n_signals)
    fault : numpy.ndarray of shape (n_done, 2)
        Controller fault code and plant-state flag per sample.
    engine : str
        "casadi" (CasADi's virtual machine) or "casadi-jit" (compiled C).
    z_start : numpy.ndarray of shape (nz,)
        The loop state before the last chunk that ran.
    z : numpy.ndarray of shape (chunk, nz)
        The loop state after each sample of that chunk (padding included).
    states : numpy.ndarray of shape (n_done, keep_states), optional
        The first ``keep_states`` entries of the loop state after samples 1 ... n_done
        (the plant's internal state s_k when ``keep_states`` is its size; None when
        not asked for).
    """

    u: np.ndarray
    y: np.ndarray
    signals: np.ndarray
    fault: np.ndarray
    engine: str
    z_start: np.ndarray
    z: np.ndarray
    states: np.ndarray | None = None

    def state_after(self, k: int) -> np.ndarray:
        """The loop state after sample ``k`` (in the last chunk, or just before it).

        Parameters
        ----------
        k : int
            A sample number, ``n_done - len(last chunk) <= k <= n_done``.

        Returns
        -------
        numpy.ndarray of shape (nz,)
        """
        done = self.u.shape[0]
        i = k - (done - _taken(done, self.z.shape[0])) - 1
        return self.z_start.copy() if i < 0 else self.z[i].copy()


def run_compiled(
    loop: ca.Function,
    z0: np.ndarray,
    r: np.ndarray,
    dist: np.ndarray,
    p: np.ndarray,
    *,
    bound: tuple[np.ndarray, np.ndarray] | float,
    jit: bool,
    on_chunk: Callable[[int], None] | None = None,
    expand: bool = True,
    keep_states: int = 0,
) -> CompiledRun:
    """Run the loop over samples 1 ... N, stopping after the chunk where it went bad.

    Parameters
    ----------
    loop : casadi.Function
        :func:`closed_loop_function`'s result.
    z0 : numpy.ndarray
        Initial loop state (s_0, x_c0, y_0).
    r, dist : numpy.ndarray of shape (N + 1, q)
        Reference and output disturbance on the time grid (row 0 unused); with a
        sensor ``dist`` is (N + 1, 2q): the disturbance, then the measurement noise.
    p : numpy.ndarray
        The plant's parameter vector (with a sensor, followed by the quantiser steps).
    bound : (numpy.ndarray, numpy.ndarray) of shape (q,) each, or float
        The stop band (low, high): a sample whose output leaves it ends the run (a
        number b: |y| <= b).
    jit : bool
        Compile the chunk function with the C compiler (cached on disk).
    on_chunk : callable, optional
        Called with the number of samples done after every chunk (a progress bar).
    expand : bool, default True
        Try to expand the step to SX (False: keep its MX matrix operations).
    keep_states : int, default 0
        Keep the first that many entries of the loop state after every sample
        (:attr:`CompiledRun.states`; the plant's states for the integrator check).

    Returns
    -------
    CompiledRun
        Every computed sample up to the end of the chunk that went bad (the caller
        finds the first bad sample), or of the horizon.
    """
    N = r.shape[0] - 1
    if np.ndim(bound) == 0:  # the first release's |y| <= bound
        bound = (np.full(r.shape[1], -float(bound)), np.full(r.shape[1], float(bound)))
    size = max(1, min(CHUNK, N, CHUNK_STATES // loop.size1_out(0)))
    chunk = _chunk(loop, size, expand)
    engine = "casadi"
    if jit:
        compiled = compile_function(chunk)
        if compiled is not None:
            chunk, engine = compiled, "casadi-jit"
    # whole padded horizon preallocated; each chunk's inputs and outputs are numpy
    # views handed to CasADi's buffer interface (no DM conversions)
    q, nz = r.shape[1], loop.size1_out(0)
    nsig = loop.size1_out(3)
    n_chunks = -(-N // size)
    total = n_chunks * size
    idx = np.minimum(np.arange(1, total + 1), N)  # pad by repeating the last sample
    R = np.ascontiguousarray(r[idx])
    Dd = np.ascontiguousarray(dist[idx])
    P = np.ascontiguousarray(np.tile(np.asarray(p, dtype=float).ravel(), (size, 1)))
    Z = np.empty((size, nz))  # the states of the running chunk only
    U, Y = np.empty((total, q)), np.empty((total, q))
    S, Fl = np.empty((total, nsig)), np.empty((total, 2))
    kept = np.empty((total, keep_states)) if keep_states else None
    z = np.ascontiguousarray(np.asarray(z0, dtype=float).ravel())
    buf, trigger = chunk.buffer()
    buf.set_arg(3, memoryview(P))
    done = 0
    buf.set_res(0, memoryview(Z))
    z_start = z
    for c in range(n_chunks):
        rows = slice(c * size, (c + 1) * size)
        z_start = z
        buf.set_arg(0, memoryview(z))
        buf.set_arg(1, memoryview(R[rows]))
        buf.set_arg(2, memoryview(Dd[rows]))
        for i, out in enumerate((U, Y, S, Fl), start=1):
            buf.set_res(i, memoryview(out[rows]))
        trigger()
        take = min(size, N - done)
        done += take
        z = Z[take - 1].copy()
        if kept is not None:
            kept[rows] = Z[:, :keep_states]
        if on_chunk is not None:
            on_chunk(done)
        f, u, y = Fl[rows][:take], U[rows][:take], Y[rows][:take]
        if not (
            np.all(f == 0) and np.all(np.isfinite(u)) and np.all((y >= bound[0]) & (y <= bound[1]))
        ):
            break
    states = None if kept is None else kept[:done]
    return CompiledRun(U[:done], Y[:done], S[:done], Fl[:done], engine, z_start, Z, states)


def _chunk(loop: ca.Function, size: int, expand: bool) -> ca.Function:
    """``size`` samples of ``loop`` as one ``mapaccum`` call (built once per loop)."""
    key = (id(loop), size, expand)
    hit = _CHUNKS.get(key)
    if hit is not None and hit[0] is loop:
        return hit[1]
    step = loop
    if expand:
        try:
            step = loop.expand()  # one SX step: the VM runs it as straight-line code
        except RuntimeError:  # a block that is not SX-expandable (an integrator call)
            pass
    chunk = step.mapaccum("loop_chunk", size, {"base": 2})  # cheapest to build (measured)
    if len(_CHUNKS) >= 32:
        _CHUNKS.pop(next(iter(_CHUNKS)))
    _CHUNKS[key] = (loop, chunk)
    return chunk


def _taken(done: int, size: int) -> int:
    """Samples of the last chunk among ``done`` samples run in chunks of ``size``."""
    return done - (done - 1) // size * size if done else 0
