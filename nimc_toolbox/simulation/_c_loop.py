"""The closed loop as one C loop: the exported controller and the plant's generated step.

A step with a :class:`~nimc_toolbox.controllers._step_function.StagedStep` (the adaptive
NIMC: its L x L covariances updated in place) cannot be fast in a ``mapaccum``, whose
functions copy every state they pass on. Here the whole horizon runs in C instead:

* the controller is :func:`~nimc_toolbox.simulation._c_source.c_files`'s source, the very
  code ``nimc export`` writes (without the initial state, which is set at run time);
* the plant's ``step_function(s, u, p)`` is CasADi's generated C;
* a driver (:data:`DRIVER`) runs the samples with the runner's timing and stops at the
  first one that went bad (a controller fault, a non-finite input or plant state, the
  output bound), recording u, y, the signals and the fault per sample.

The three files are compiled into one library with the system C compiler and cached
on disk by a hash of their text (:mod:`~nimc_toolbox.simulation._jit`), so a second run
of the same controller and plant does not recompile. Python calls the library through
``ctypes`` once per :data:`~nimc_toolbox.simulation._compiled.CHUNK` samples (a
progress bar can follow).
"""

from __future__ import annotations

import ctypes
import hashlib
import platform
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..controllers import StepFunction
from ..exceptions import CompileCacheWarning
from ._c_source import c_files
from ._compiled import CHUNK
from ._jit import c_compiler, cache_directory, cached_library
from ._rls_kernel import symmetric_from_upper

__all__ = ["DRIVER", "FLAGS", "CLoopRun", "build_library", "loop_sources", "run_c_loop"]

FLAGS = ("-O3", "-fPIC", "-shared")
"""Compiler flags of the C loop (``-O3`` vectorises the in-place RLS update; measured in
``benchmarks/bench_compiled.py``)."""

NATIVE = "-march=native"
"""Tried first (the vector instructions of this CPU: the RLS update is about 2x faster);
the library's name then carries a hash of this machine's CPU, so a cache folder shared
between machines never hands one CPU another's code. Dropped if the compiler refuses it."""

NAME = "nimc_loop_ctl"
"""Prefix of the controller's C names inside the loop library."""

DRIVER = r"""
#include <math.h>
#include "nimc_loop_ctl.h"

int nimc_loop_plant(const double** arg, double** res, long long int* iw, double* w, int mem);

#define NS @NS@
#define NQ @NQ@
#define NSIG @NSIG@
#define NSENSOR @NSENSOR@ /* 1: y carried to the controller is the sensor's Q(y + n) */
#define ND (NSENSOR ? 2 * NQ : NQ)
#define NP @NP@

void nimc_loop_set(nimc_loop_ctl_state* c, const double* x, const double* cov) {
  int i;
  nimc_loop_ctl_init(c);
  for (i = 0; i < NIMC_LOOP_CTL_N_STATES; ++i) c->x[i] = x[i];
  @SET_COV@
}

void nimc_loop_get(const nimc_loop_ctl_state* c, double* x, double* cov) {
  int i;
  for (i = 0; i < NIMC_LOOP_CTL_N_STATES; ++i) x[i] = c->x[i];
  @GET_COV@
}

long nimc_loop_ctl_size(void) { return (long)sizeof(nimc_loop_ctl_state); }

/* Samples 0 .. n - 1 of a chunk: u_k from (r_k, y_{k-1}), s_k = plant(s_{k-1}, u_k, p),
 * y_k = s_k[:q] + d_k. s and y (y_{k-1}) are carried in place between chunks. With a
 * sensor, D holds (d_k, n_k) per sample, P the quantiser steps after the plant's
 * parameters, and the carried y is the measurement Q(y_k + n_k) while Y records y_k.
 * Returns the number of samples done: n, or the sample (1-based) that went bad, after
 * recording it. */
long nimc_loop_run(long n, nimc_loop_ctl_state* c, double* s, double* y, const double* R,
                   const double* D, const double* P, const double* B, double* U, double* Y,
                   double* S, double* F) {
  double s_next[NS > 0 ? NS : 1], w[@PW@];
  long long int iw[@PIW@];
  const double* arg[@PARG@];
  double* res[@PRES@];
  long k;
  int i, code, bad;
  for (k = 0; k < n; ++k) {
    double* u = U + k * NQ;
    code = nimc_loop_ctl_step(c, R + k * NQ, y, u);
    for (i = 0; i < NSIG; ++i) S[k * NSIG + i] = c->signals[i];
    F[2 * k] = code == -3 ? 0.0 : (double)code; /* -3: u is not finite, seen in U */
    F[2 * k + 1] = 0.0;
    for (i = 0; i < NQ; ++i) Y[k * NQ + i] = y[i];
    if (code != 0) return k + 1;
    arg[0] = s;
    arg[1] = u;
    arg[2] = P;
    res[0] = s_next;
    if (nimc_loop_plant(arg, res, iw, w, 0)) {
      F[2 * k + 1] = 1.0;
      return k + 1;
    }
    bad = 0;
    for (i = 0; i < NS; ++i) {
      if (!(s_next[i] - s_next[i] == 0.0)) bad = 1;
      s[i] = s_next[i];
    }
    F[2 * k + 1] = (double)bad;
    for (i = 0; i < NQ; ++i) {
      y[i] = s[i] + D[k * ND + i];
      Y[k * NQ + i] = y[i];
    }
#if NSENSOR
    for (i = 0; i < NQ; ++i) {
      double raw = y[i] + D[k * ND + NQ + i], step = P[NP + i];
      y[i] = step > 0.0 ? floor(raw / step + 0.5) * step : raw;
    }
#endif
    if (bad) return k + 1;
    for (i = 0; i < NQ; ++i) {
      /* the stop band, on the plant's true output */
      if (!(Y[k * NQ + i] >= B[i] && Y[k * NQ + i] <= B[NQ + i])) return k + 1;
    }
  }
  return n;
}
"""


@dataclass(frozen=True)
class CLoopRun:
    """What :func:`run_c_loop` returns.

    The fields of :class:`~nimc_toolbox.simulation._compiled.CompiledRun` the runner reads.

    Attributes
    ----------
    u, y : numpy.ndarray of shape (n_done, q)
    signals : numpy.ndarray of shape (n_done, n_signals)
    fault : numpy.ndarray of shape (n_done, 2)
        Controller fault code and plant-state flag per sample.
    engine : str
        "casadi-c-loop".
    z_final : numpy.ndarray
        (s, x_c, y) where the loop stopped: after the last sample, or, where the
        controller faulted at it, the controller state it left (the monitor and RLS of
        that sample taken, as the Python controller's when its step raises).
    """

    u: np.ndarray
    y: np.ndarray
    signals: np.ndarray
    fault: np.ndarray
    engine: str
    z_final: np.ndarray

    def state_after(self, k: int) -> np.ndarray:
        """The loop state where the run stopped (the C loop keeps no other; ``k`` unused)."""
        return self.z_final.copy()


def _plant_source(plant_step: ca.Function) -> tuple[str, ca.Function]:
    args = plant_step.mx_in()
    f = ca.Function("nimc_loop_plant", args, plant_step.call(args))
    if plant_step.is_a("SXFunction"):
        f = f.expand()
    cg = ca.CodeGenerator(
        "nimc_loop_plant.c", {"with_header": False, "casadi_int": "long long int"}
    )
    cg.add(f)
    return cg.dump(), f


def loop_sources(
    plant_step: ca.Function, step: StepFunction, dt: float, *, sensor: bool = False
) -> dict[str, str]:
    """The library's files: the controller's source and header, the plant's, the driver.

    Parameters
    ----------
    plant_step : casadi.Function
        ``(s, u, p) -> s_next``.
    step : StepFunction
        The controller's step (with or without a staged form).
    dt : float
    sensor : bool, default False
        Measure through a sensor (``run_c_loop`` then takes the noise beside the
        disturbance and the quantiser steps after the parameters).

    Returns
    -------
    dict of str to str
        File name -> text.

    Raises
    ------
    NotCompilableError
        If CasADi writes no C for the controller's step (e.g. a classic structure whose
        internal model calls CVODES).
    """
    files = c_files(step, NAME, dt, "controller of a nimc_toolbox C loop", with_x0=False)
    plant_code, plant = _plant_source(plant_step)
    q = int(step.function.size1_in(1))
    ncov = 0 if step.staged is None else step.staged.n_cov
    if ncov:
        set_cov = f"for (i = 0; i < {ncov}; ++i) c->cov[i] = cov[i];"
        get_cov = f"for (i = 0; i < {ncov}; ++i) cov[i] = c->cov[i];"
    else:
        set_cov = get_cov = "(void)cov;"
    driver = DRIVER
    for key, value in {
        "NS": plant.size1_in(0),
        "NQ": q,
        "NSIG": step.n_signals,
        "NSENSOR": int(bool(sensor)),
        "NP": plant.size1_in(2),
        "PW": max(1, int(plant.sz_w())),
        "PIW": max(1, int(plant.sz_iw())),
        "PARG": max(3, int(plant.sz_arg())),
        "PRES": max(1, int(plant.sz_res())),
        "SET_COV": set_cov,
        "GET_COV": get_cov,
    }.items():
        driver = driver.replace(f"@{key}@", str(value))
    return {
        f"{NAME}.h": files.header,
        f"{NAME}.c": files.source,
        "nimc_loop_plant.c": plant_code,
        "nimc_loop_driver.c": driver,
    }


def build_library(sources: dict[str, str]) -> Path | None:
    """Compile the sources into a shared library (cached by their hash).

    None without a compiler or where the cache folder cannot be written (the caller runs
    another engine).

    Parameters
    ----------
    sources : dict of str to str
        :func:`loop_sources`' files.

    Returns
    -------
    pathlib.Path or None
        The library in :func:`~nimc_toolbox.simulation._jit.cache_directory`.

    Raises
    ------
    RuntimeError
        If the compiler rejects the sources (a bug: the message holds its output).
    """
    cc = c_compiler()
    if cc is None:
        return None
    text = "\0".join(f"{k}\0{v}" for k, v in sorted(sources.items()))
    key = hashlib.sha256("\0".join([text, cc, *FLAGS, NATIVE, _cpu()]).encode()).hexdigest()
    try:
        lib, errors = cached_library(
            f"c_loop_{key[:20]}.so", sources, cc, [(*FLAGS, NATIVE), FLAGS]
        )
    except OSError as exc:  # the cache cannot be used: no C loop, nothing lost
        warnings.warn(
            f"the C loop's cache {str(cache_directory())!r} cannot be used ({exc}); "
            "running the loop on another engine instead",
            CompileCacheWarning,
            stacklevel=2,
        )
        return None
    if lib is None:
        raise RuntimeError(f"the C loop did not compile:\n{errors[-2000:]}")
    return lib


def _cpu() -> str:
    """The CPU of this machine for the cache key: architecture, model, instruction sets."""
    parts = [platform.machine(), platform.processor()]
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith(("model name", "flags", "Features", "CPU part")):
                    parts.append(line.strip())
                if line.strip() == "":
                    break  # the first CPU is enough
    except OSError:
        pass
    return "\n".join(parts)


_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


def _ptr(a: np.ndarray) -> Any:
    return a.ctypes.data_as(_DOUBLE_P)


def run_c_loop(
    sources: dict[str, str],
    plant_step: ca.Function,
    step: StepFunction,
    z0: np.ndarray,
    r: np.ndarray,
    dist: np.ndarray,
    p: np.ndarray,
    *,
    bound: tuple[np.ndarray, np.ndarray] | float,
    on_chunk: Callable[[int], None] | None = None,
) -> CLoopRun | None:
    """Run the loop over samples 1 ... N in C, stopping at the first sample that went bad.

    Parameters
    ----------
    sources : dict of str to str
        :func:`loop_sources` of ``plant_step``, ``step`` and ``dt``.
    plant_step : casadi.Function
        ``(s, u, p) -> s_next`` of the plant's stepper.
    step : StepFunction
        The controller's step.
    z0 : numpy.ndarray
        (s_0, x_c0, y_0), as :func:`~nimc_toolbox.simulation._compiled.run_compiled` takes.
    r, dist : numpy.ndarray of shape (N + 1, q)
        Reference and output disturbance (row 0 unused); (N + 1, 2q) with a sensor
        (:func:`loop_sources` with ``sensor=True``): the disturbance, then the noise.
    p : numpy.ndarray
        The plant's parameter vector (then the quantiser steps, with a sensor).
    bound : (numpy.ndarray, numpy.ndarray) of shape (q,) each, or float
        The stop band (low, high): a sample whose output leaves it ends the run (a
        number b: |y| <= b).
    on_chunk : callable, optional
        Called with the number of samples done after every chunk.

    Returns
    -------
    CLoopRun or None
        None when there is no C compiler (the caller runs another engine).
    """
    lib_path = build_library(sources)
    if lib_path is None:
        return None
    try:
        lib = ctypes.CDLL(str(lib_path))
    except OSError as exc:
        warnings.warn(
            f"the C loop's library {str(lib_path)!r} did not load ({exc}); running the loop "
            "on another engine instead",
            CompileCacheWarning,
            stacklevel=2,
        )
        return None
    lib.nimc_loop_run.restype = ctypes.c_long
    lib.nimc_loop_run.argtypes = [ctypes.c_long, ctypes.c_void_p, *[_DOUBLE_P] * 5]
    lib.nimc_loop_run.argtypes += [_DOUBLE_P, *[_DOUBLE_P] * 4]
    lib.nimc_loop_ctl_size.restype = ctypes.c_long
    N, q = r.shape[0] - 1, r.shape[1]
    ns = int(plant_step.size1_in(0))
    nsig = step.n_signals
    z0 = np.asarray(z0, dtype=float).ravel()
    s = np.ascontiguousarray(z0[:ns])
    x_full = z0[ns : ns + step.n_states]
    y = np.ascontiguousarray(z0[ns + step.n_states :])
    staged = step.staged
    if staged is not None:
        x_small, cov = staged.split(x_full)
    else:
        x_small, cov = x_full.copy(), np.zeros(1)
    x_small = np.ascontiguousarray(x_small)
    cov = np.ascontiguousarray(cov if cov.size else np.zeros(1))
    words = -(-int(lib.nimc_loop_ctl_size()) // 8)
    state = (ctypes.c_double * words)()  # 8-byte aligned storage for the struct
    lib.nimc_loop_set(state, _ptr(x_small), _ptr(cov))
    R = np.ascontiguousarray(r[1:], dtype=float)
    Dd = np.ascontiguousarray(dist[1:], dtype=float)
    P = np.ascontiguousarray(np.asarray(p, dtype=float).ravel() if np.size(p) else np.zeros(1))
    U, Y = np.zeros((N, q)), np.zeros((N, q))
    S, Fl = np.zeros((N, max(1, nsig))), np.zeros((N, 2))
    if np.ndim(bound) == 0:  # the first release's |y| <= bound
        bound = (np.full(q, -float(bound)), np.full(q, float(bound)))
    B = np.ascontiguousarray(np.concatenate([np.ravel(bound[0]), np.ravel(bound[1])]), dtype=float)
    done = 0
    while done < N:
        n = min(CHUNK, N - done)
        got = lib.nimc_loop_run(
            n,
            state,
            _ptr(s),
            _ptr(y),
            _ptr(R[done:]),
            _ptr(Dd[done:]),
            _ptr(P),
            _ptr(B),
            _ptr(U[done:]),
            _ptr(Y[done:]),
            _ptr(S[done:]),
            _ptr(Fl[done:]),
        )
        done += int(got)
        if on_chunk is not None:
            on_chunk(done)
        if got < n:
            break
    lib.nimc_loop_get(state, _ptr(x_small), _ptr(cov))
    if staged is not None:
        x_full = staged.join(x_small, symmetric_from_upper(cov, staged.blocks))
    else:
        x_full = x_small
    return CLoopRun(
        U[:done],
        Y[:done],
        S[:done, :nsig],
        Fl[:done],
        "casadi-c-loop",
        np.concatenate([s, x_full, y]),
    )
