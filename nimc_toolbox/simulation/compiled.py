"""The compiled closed loop: plant and controller as one CasADi step, run by ``mapaccum``.

:func:`closed_loop_function` composes a plant stepper's ``step_function(s, u, p)`` and a
controller's :class:`~nimc_toolbox.controllers.StepFunction` into one sample of the loop
with the runner's timing (DESIGN.md, "Sampling and timing"):

    (x_c, u_k) = controller(x_c, r_k, y_{k-1})      s_k = plant(s_{k-1}, u_k, p)
    y_k = s_k[:q] + d_k                               (the measured output)

:func:`run_compiled` advances it over the horizon in chunks of :data:`CHUNK` samples
(one ``mapaccum`` call each, the last chunk padded), and stops at the first chunk where
the run went bad, so a diverging run costs little and a progress bar can follow it.
The chunk function is expanded to SX when every block allows it (RK, collocation and
symplectic plants; CVODES/IDAS stay MX and call the integrator), and JIT-compiled with
the system C compiler when asked (:func:`~nimc_toolbox.simulation.jit.compile_function`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..controllers.step_function import StepFunction
from .jit import compile_function

__all__ = ["CHUNK", "CompiledRun", "closed_loop_function", "run_compiled"]

CHUNK = 1000
"""Samples per ``mapaccum`` call of the compiled loop."""


def closed_loop_function(plant_step: ca.Function, controller: StepFunction, q: int) -> ca.Function:
    """One sample of the closed loop (see the module docstring).

    Parameters
    ----------
    plant_step : casadi.Function
        ``(s, u, p) -> s_next`` of the plant's stepper.
    controller : StepFunction
        The controller's step.
    q : int
        Number of outputs (and inputs).

    Returns
    -------
    casadi.Function
        ``loop_step(z, r, d, p) -> (z_next, u, y, signals, fault)`` with z = (s, x_c,
        y_{k-1}); fault = (controller fault code, 1 if the plant state is not finite).
    """
    ns = plant_step.size1_in(0)
    nc = controller.n_states
    nparam = plant_step.size1_in(2)
    z = ca.MX.sym("z", ns + nc + q)
    r, d, p = ca.MX.sym("r", q), ca.MX.sym("d", q), ca.MX.sym("p", nparam)
    s, xc, y_prev = z[:ns], z[ns : ns + nc], z[ns + nc :]
    xc_next, u, sig, fault = controller.function(xc, r, y_prev)
    s_next = plant_step(s, u, p)
    y = s_next[:q] + d
    bad = ca.logic_not(ca.sum1(s_next - s_next) == 0)  # inf - inf and NaN are not 0
    return ca.Function(
        "loop_step",
        [z, r, d, p],
        [ca.vertcat(s_next, xc_next, y), u, y, sig, ca.vertcat(fault, bad)],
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
    """

    u: np.ndarray
    y: np.ndarray
    signals: np.ndarray
    fault: np.ndarray
    engine: str


def run_compiled(
    loop: ca.Function,
    z0: np.ndarray,
    r: np.ndarray,
    dist: np.ndarray,
    p: np.ndarray,
    *,
    bound: float,
    jit: bool,
    on_chunk: Callable[[int], None] | None = None,
) -> CompiledRun:
    """Run the loop over samples 1 ... N, stopping after the chunk where it went bad.

    Parameters
    ----------
    loop : casadi.Function
        :func:`closed_loop_function`'s result.
    z0 : numpy.ndarray
        Initial loop state (s_0, x_c0, y_0).
    r, dist : numpy.ndarray of shape (N + 1, q)
        Reference and output disturbance on the time grid (row 0 unused).
    p : numpy.ndarray
        The plant's parameter vector.
    bound : float
        A sample whose output leaves ``|y| <= bound`` ends the run.
    jit : bool
        Compile the chunk function with the C compiler (cached on disk).
    on_chunk : callable, optional
        Called with the number of samples done after every chunk (a progress bar).

    Returns
    -------
    CompiledRun
        Every computed sample up to the end of the chunk that went bad (the caller
        finds the first bad sample), or of the horizon.
    """
    N = r.shape[0] - 1
    size = min(CHUNK, N)
    try:
        loop = loop.expand()  # one SX step: the VM runs it as straight-line code
    except RuntimeError:  # a block that is not SX-expandable (an integrator call)
        pass
    chunk = loop.mapaccum("loop_chunk", size, {"base": 2})  # cheapest to build (measured)
    engine = "casadi"
    if jit:
        compiled = compile_function(chunk)
        if compiled is not None:
            chunk, engine = compiled, "casadi-jit"
    U, Y, S, Fl = [], [], [], []
    z = ca.DM(z0)
    pd = ca.DM(p)
    done = 0
    while done < N:
        idx = np.arange(done + 1, done + size + 1)
        idx = np.minimum(idx, N)  # pad the last chunk by repeating its last sample
        Z, u, y, s, f = chunk(z, r[idx].T, dist[idx].T, pd)
        take = min(size, N - done)
        u, y = np.asarray(u).T[:take], np.asarray(y).T[:take]
        s, f = np.asarray(s).T[:take], np.asarray(f).T[:take]
        U.append(u)
        Y.append(y)
        S.append(s)
        Fl.append(f)
        done += take
        z = Z[:, take - 1]
        if on_chunk is not None:
            on_chunk(done)
        ok = np.all(f == 0) and np.all(np.isfinite(u)) and np.all(np.abs(y) <= bound)
        if not ok:
            break
    nsig = loop.size1_out(3)
    cat = lambda parts, w: np.vstack(parts) if parts else np.zeros((0, w))  # noqa: E731
    q = r.shape[1]
    return CompiledRun(cat(U, q), cat(Y, q), cat(S, nsig), cat(Fl, 2), engine)
