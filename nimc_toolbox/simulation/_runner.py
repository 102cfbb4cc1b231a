"""Closed-loop runs: :func:`simulate`.

Timing: sample k is at t_k = k dt; at sample k the controller computes u_k from r_k and
y_0 ... y_{k-1}; the plant holds u_k over (t_{k-1}, t_k] and produces y_k. y_d is the
controller's own discretised filter applied to r (started at rest at y_0) when it
shapes its reference (:class:`~nimc_toolbox.controllers.ReferenceShaping`), else r.
MSE is the mean of (y_k - y_d,k)^2 over k = 1 ... N, per output channel.

A run that goes bad (the integrator fails, the inverse hits a singular point, the
controller returns a non-finite input, an output goes :data:`BOUND_SPANS` spans of the
operating range beyond it (or leaves an absolute ``bound`` given) or stops being finite)
ends there: the result keeps every sample up to the last good one, with
``diverged=True``, the time and the cause, and ``mse`` is infinite (``mse_until`` has
the value over the samples it has).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import Enum
from typing import Any

import numpy as np

from .._threads import one_blas_thread
from .._validation import check_bool, check_choice, check_positive
from ..controllers import (
    AdaptiveStrategy,
    Compilable,
    Controller,
    DomainReporting,
    EventKind,
    Instrumented,
    ReferenceShaping,
    StepFunction,
    SupervisedStrategy,
    adaptation_record,
)
from ..estimation import NoiseSpec, quantization_steps, quantize
from ..estimation import measurement_noise as noise_sequence
from ..exceptions import (
    IntegrationError,
    InvalidParameterError,
    NotCompilableError,
    NotInvertibleError,
    NumericalError,
    ShapeError,
)
from ..plants import Plant, make_stepper
from ..references import initial_state, reference_signal
from ._c_loop import loop_sources, run_c_loop
from ._checked import run_checked
from ._compiled import lifted_loop, run_compiled
from ._input_scale import input_scale
from ._inverse_match import warn_inverse_mismatch
from ._jit import c_compiler
from ._recorder import Recorder
from ._reference_period import warn_reference_period
from ._result import SimResult
from ._seed_engine import compiled_stepper, converged, python_seed_stepper
from ._sensor_scale import warn_sensor_scale
from ._translated import AUTO_TRANSLATES, run_translated

__all__ = ["BOUND_SPANS", "JIT_MIN_SAMPLES", "MAX_SAMPLES", "Engine", "simulate"]

BOUND_SPANS = 1000.0
"""The default stop rule: a run ends when an output goes this many spans of its
operating region (the plant's ``operating_range`` widened to contain the reference)
beyond the region. Generous on purpose: the verdict (:attr:`SimResult.verdict`) judges
a run that left its region; the stop only saves the time of a run that has gone."""

MAX_SAMPLES = 10_000_000
"""The longest run :func:`simulate` accepts (about 80 MB per recorded signal channel)."""

JIT_MIN_SAMPLES = 200_000
"""Shortest run the compiled loop JIT-compiles by default (``jit=None``): compiling a
loop takes about 0.7 s and saves about 2 µs per sample (``benchmarks/bench_compiled.py``)."""


class Engine(str, Enum):
    """How :func:`simulate` runs the loop (the ``engine`` argument)."""

    AUTO = "auto"
    CASADI = "casadi"
    PYTHON = "python"
    NUMPY = "numpy"


@one_blas_thread()
def simulate(
    plant: Plant,
    controller: Controller,
    reference: str | np.ndarray | Callable[[float], Any],
    dt: float,
    t_final: float,
    integrator: str = "rk_checked",
    *,
    x0: np.ndarray | None = None,
    output_disturbance: np.ndarray | Callable[[float], Any] | None = None,
    measurement_noise: NoiseSpec = None,
    quantization: float | np.ndarray | None = None,
    seed: int | None = None,
    bound: float | None = None,
    progress: bool = False,
    engine: str = "auto",
    jit: bool | None = None,
    **integrator_options: Any,
) -> SimResult:
    """Run a controller against a plant in closed loop.

    Parameters
    ----------
    plant : Plant
        The simulated plant (the "true" one; the controller may be designed for another).
    controller : Controller
        E.g. :class:`~nimc_toolbox.controllers.NIMC`.
    reference : str, array or callable
        A standard reference's name (:mod:`nimc_toolbox.references`), an array over the
        time grid of shape (N + 1,) or (N + 1, q), or a callable of t.
    dt : float
        Sampling period in the plant's time unit, handed to the controller through
        ``reset``.
    t_final : float
        Horizon in the plant's time unit; N = round(t_final / dt) samples (at most
        :data:`MAX_SAMPLES`).
    integrator : str, default "rk_checked"
        How the plant is advanced (see :func:`~nimc_toolbox.plants.make_stepper`); the
        default pairs with NIMC's default "robust" formulation. ``"rk_checked"``: RK4
        under the zero-order hold (which compiles), its substeps checked against
        CVODES on the run and raised until the one-step difference is below
        :data:`~nimc_toolbox.plants.RK_CHECK_TOLERANCE` of each state's range, else
        the run is made on CVODES (:mod:`~nimc_toolbox.simulation._checked`;
        ``meta["integrator_check"]``). ``"cvodes"`` (the default before 0.2) runs on
        the Python path.
    x0 : array_like of shape (n_states,), optional
        Initial plant state; default rest at the reference's start r(0) (every
        derivative zero, :func:`~nimc_toolbox.references.initial_state`), which is the
        middle of the plant's operating range for the named references.
    output_disturbance : array or callable, optional
        Added to the plant's output (shape (N + 1,) / (N + 1, q), or a callable of t):
        a physical disturbance, part of the output that MSE and the metrics judge.
    measurement_noise : float, array or callable, optional
        The sensor's noise n_k (:func:`~nimc_toolbox.estimation.measurement_noise`): a
        standard deviation (one, or one per output) of seeded white Gaussian noise, a
        sequence of shape (N + 1,) / (N + 1, q), or a callable of t. The controller
        sees the measurement Q(y_k + n_k); ``y``, MSE and the metrics are the plant's
        true output. The measurement is ``signals["y_measured"]`` (rows k = 1 ... N)
        and ``meta["y0_measured"]``.
    quantization : float or array of shape (q,), optional
        The sensor's quantiser step Δ per output (:func:`~nimc_toolbox.estimation.quantize`;
        0 or None: none).
    seed : int, optional
        Seed of the Gaussian noise (None: 0, so the same call measures the same noise).
        Every engine is handed the same sequence, so they agree to round-off.
    bound : float, optional
        Stop the run as diverged when an output leaves ``|y| <= bound`` (the first
        release's rule, whose default was 1e6). Default: when an output goes
        :data:`BOUND_SPANS` spans beyond its operating region (the plant's
        ``operating_range``, or the reference's span where the plant has none, widened
        to contain the reference); ``meta["bound"]`` records the band in force.
    progress : bool, default False
        Show a progress bar (tqdm).
    engine : {"auto", "casadi", "python", "numpy"}, default "auto"
        "casadi" runs the whole loop as CasADi ``mapaccum`` calls of one closed-loop step
        (:mod:`~nimc_toolbox.simulation._compiled`; the controller must be
        :class:`~nimc_toolbox.controllers.Compilable`); "python" steps the controller
        and the plant once per sample, the controller through its symbolic step
        translated to Python floats where it has one (the compiled engine's numbers
        bit for bit, ``meta["engine"] == "python-translated"``,
        :mod:`~nimc_toolbox.simulation._translated`), else through its ``step``;
        "numpy" always through its ``step`` (numpy; the Python path before 0.4);
        "auto" takes "casadi" when the controller has a symbolic step and the plant's
        step is straight-line code (``rk``, ``symplectic``), else "numpy". All give the
        same result to round-off;
        ``meta["engine"]`` says which ran. With "casadi" the controller is reset but not
        stepped (its ``signals()`` stay those of ``reset``). The adaptive fuzzy NIMC,
        whose step updates L x L covariances, runs instead as one C loop (the exported
        controller's C with its in-place RLS update and the plant's generated step,
        :mod:`~nimc_toolbox.simulation._c_loop`; ``meta["engine"]`` is
        "casadi-c-loop") wherever a C compiler exists and ``jit`` is not False; "auto"
        compiles it only that way.
    jit : bool, optional
        Compile the compiled loop with the system C compiler (cached on disk,
        :func:`~nimc_toolbox.simulation._jit.compile_function`). Default: only for runs
        of at least :data:`JIT_MIN_SAMPLES` samples, where compiling (about 0.7 s)
        pays for itself; the adaptive NIMC's C loop is used whenever ``jit`` is not
        False (about 0.5 s to compile once, cached).
    **integrator_options
        Passed to the plant's CasADi integrator.

    Returns
    -------
    SimResult
    """
    warn_inverse_mismatch(plant, controller)  # once per call, not per integrator attempt

    def attempt(
        ctrl: Controller, integ: str, opts: dict[str, Any]
    ) -> tuple[SimResult, np.ndarray | None]:
        return _run_once(
            plant,
            ctrl,
            reference,
            dt,
            t_final,
            integ,
            x0=x0,
            output_disturbance=output_disturbance,
            measurement_noise=measurement_noise,
            quantization=quantization,
            seed=seed,
            bound=bound,
            progress=progress,
            engine=engine,
            jit=jit,
            **opts,
        )

    if str(getattr(integrator, "value", integrator)) == "rk_checked":
        check_positive(dt, "dt")
        check_positive(t_final, "t_final")
        if not isinstance(plant, Plant):
            raise InvalidParameterError(f"plant must be a Plant, got {type(plant).__name__}")
        return run_checked(attempt, controller, plant, dt, x0, integrator_options)
    return attempt(controller, integrator, integrator_options)[0]


def _run_once(
    plant: Plant,
    controller: Controller,
    reference: str | np.ndarray | Callable[[float], Any],
    dt: float,
    t_final: float,
    integrator: str,
    *,
    x0: np.ndarray | None,
    output_disturbance: np.ndarray | Callable[[float], Any] | None,
    measurement_noise: NoiseSpec,
    quantization: float | np.ndarray | None,
    seed: int | None,
    bound: float | None,
    progress: bool,
    engine: str,
    jit: bool | None,
    **integrator_options: Any,
) -> tuple[SimResult, np.ndarray | None]:
    """One run of :func:`simulate` on one integrator (not ``"rk_checked"``).

    Returns
    -------
    SimResult
    numpy.ndarray of shape (n_done + 1, n_internal) or None
        The plant's internal states s_0 ... s_last as the compiled loop advanced them
        (None on the Python path and the C loop): the integrator check reads them
        instead of replaying the run.
    """
    dt = check_positive(dt, "dt")
    t_final = check_positive(t_final, "t_final")
    bound_given = bound is not None
    if bound_given:
        bound = check_positive(bound, "bound")
    if not isinstance(plant, Plant):
        raise InvalidParameterError(f"plant must be a Plant, got {type(plant).__name__}")
    if not isinstance(controller, Controller):
        raise InvalidParameterError(
            "controller must implement reset(dt, y0) and step(r, y) -> u, got "
            f"{type(controller).__name__}"
        )
    N = round(t_final / dt)
    if N < 1 or t_final < dt * (1.0 - 1e-9):  # else the one sample would end past t_final
        raise InvalidParameterError(f"t_final = {t_final} is shorter than one sample dt = {dt}")
    if N > MAX_SAMPLES:
        raise InvalidParameterError(
            f"t_final / dt = {N} samples exceeds the limit of {MAX_SAMPLES}; "
            "use a shorter t_final or a larger dt"
        )
    t = np.arange(N + 1) * dt
    q = plant.n_outputs
    r = reference_signal(reference, plant, t)
    if x0 is None:
        x0 = initial_state(plant, r[0])
    low, high = _stop_band(plant, r, bound)
    dist = (
        np.zeros((N + 1, q))
        if output_disturbance is None
        else reference_signal(output_disturbance, plant, t)
    )
    noise = noise_sequence(measurement_noise, t, q, seed)
    qsteps = quantization_steps(quantization, q)
    sensor = bool(np.any(noise != 0.0) or np.any(qsteps > 0))
    warn_sensor_scale(noise, qsteps, plant, controller)
    engine = check_choice(Engine, engine, "engine").value
    jit = None if jit is None else check_bool(jit, "jit")
    stepper = make_stepper(plant, dt, integrator, **integrator_options)
    y = np.zeros((N + 1, q))
    u = np.zeros((N + 1, q))
    y[0] = stepper.reset(x0) + dist[0]
    y0_meas = quantize(y[0] + noise[0], qsteps) if sensor else y[0].copy()
    controller.reset(dt, y0_meas.copy())
    warn_reference_period(reference, controller, plant.time_unit)
    # backward differences: the root-finder's step unrolled into SX for the compiled loop
    seed_sx = compiled_stepper(stepper, engine, x0)
    loop_stepper = stepper if seed_sx is None else seed_sx
    step_fn = _step_function(controller, engine, loop_stepper)
    if step_fn is not None and step_fn.data is not None and step_fn.data.shape[0] < N:
        step_fn = None  # its data ends before the run: the Python path raises where it does
    c_sources = None if step_fn is None else _c_loop_sources(step_fn, loop_stepper, jit, sensor)
    if engine == "auto" and step_fn is not None and step_fn.staged is not None and not c_sources:
        step_fn = None  # the adaptive NIMC: in mapaccum it is slower than Python
    used = "python"
    newton_check = None
    states = None
    if step_fn is not None:
        use_jit = jit if jit is not None else N >= JIT_MIN_SAMPLES
        try:
            last, cause, t_bad, signals, used, states = _loop_casadi(
                loop_stepper,
                step_fn,
                r,
                dist,
                y,
                u,
                (low, high),
                use_jit,
                progress,
                plant.name,
                c_sources=c_sources,
                sensor=(noise, qsteps) if sensor else None,
            )
            why_not = None if step_fn.check is None else step_fn.check(signals, last, cause)
            if why_not is not None:
                raise RuntimeError(why_not)
            if seed_sx is not None:
                ok, newton_check = converged(seed_sx, y, u, dist, last, cause, x0)
                if not ok:
                    why = (
                        "stopped on a non-finite state"
                        if newton_check["not_finite"]
                        else f"left {newton_check['unconverged_samples']} samples unconverged"
                    )
                    raise RuntimeError(f"its {seed_sx.iterations} Newton iterations {why}")
        except RuntimeError as exc:  # an integrator failed inside the compiled call
            # replay on the Python path, which finds the sample and the cause
            used = f"python (the compiled run failed: {str(exc).splitlines()[-1]})"
            y[1:] = 0.0
            u[:] = 0.0
            y[0] = stepper.reset(x0) + dist[0]
            controller.reset(dt, y0_meas.copy())
            step_fn = None
            states = None
            engine = "numpy"  # the replay finds the sample and the cause as before
    if step_fn is None:
        band = (low, high)
        rest = (controller, engine, r, dist, y, u, band, progress, plant.name, sensor, noise)
        rest += (qsteps, y0_meas, x0)
        replayed = used != "python"  # after a failed compiled run: the root-finder
        seed_py = None if replayed else python_seed_stepper(stepper, seed_sx, x0)
        if seed_py is not None:
            (last, cause, t_bad, signals), label = _python_path(seed_py, rest)
            ok, newton_check = converged(seed_py, y, u, dist, last, cause, x0)
            newton_check["replayed"] = not ok
            if ok:
                used = label
            else:  # the root-finder's run, which also finds any failure's sample and cause
                y[1:] = 0.0
                u[:] = 0.0
                y[0] = stepper.reset(x0) + dist[0]
                controller.reset(dt, y0_meas.copy())
        if seed_py is None or not ok:
            (last, cause, t_bad, signals), label = _python_path(stepper, rest)
            used = label if label != "python" else used
    keep = last + 1
    diverged = bool(cause)
    t, r, y, u = t[:keep], r[:keep], y[:keep], u[:keep]
    if isinstance(controller, ReferenceShaping):
        y_d = controller.desired_output(r, y[0])
    else:
        y_d = r.copy()
    v = _with_first(signals.get("v"), y[0], y_d)
    y_model = signals.get("y_model")
    d = y - y_d if y_model is None else np.vstack([np.zeros(q), y[1:] - y_model])
    a_sig = signals.get("a")
    a = np.ones(keep) if a_sig is None else np.concatenate([a_sig[:1], a_sig])
    signals.update(_events(signals.get("event_mask"), dt))
    if sensor:
        signals["y_measured"] = quantize(y[1:] + noise[1:keep], qsteps)
    with np.errstate(over="ignore"):  # a run that left by 1e155: its MSE is inf, no warning
        err = (y[1:] - y_d[1:]) ** 2
    mse_until = err.mean(axis=0) if keep > 1 else np.zeros(q)
    mse = np.full(q, math.inf) if diverged else mse_until
    domain = []
    if isinstance(controller, DomainReporting) and keep > 1:
        domain = [e.to_dict() for e in controller.domain_events(signals, t[1:keep])]
    law = getattr(controller, "law", None)
    adaptation = None
    if isinstance(law, (AdaptiveStrategy, SupervisedStrategy)):  # what it did (or why not)
        adaptation = adaptation_record(law, getattr(law, "inverse", None), {**signals, "d": d[1:]})
    meta = {
        "plant": plant.name,
        "parameters": plant.values,
        "controller": repr(controller),
        "integrator": str(integrator),
        "engine": used,
        "dt": dt,
        "t_final": t_final,
        "outputs": list(plant.outputs),
        "inputs": list(plant.inputs),
        "time_unit": getattr(plant, "time_unit", "s"),
        "operating_range": (
            [list(map(float, rg)) for rg in plant.operating_range]
            if plant.operating_range_given
            else None
        ),
        "bound": (
            {"kind": "absolute", "bound": float(bound)}
            if bound_given
            else {"kind": "spans", "spans": BOUND_SPANS, "low": low.tolist(), "high": high.tolist()}
        ),
        "domain_events": domain,
        "adaptation": adaptation,
        "input_scale": input_scale(plant),  # the verdict's runaway-input check
        # None for an unbounded end (JSON has no inf: the saved run reads back equal)
        "input_range": [
            [float(a) if math.isfinite(a) else None, float(b) if math.isfinite(b) else None]
            for a, b in plant.input_range
        ],
    }
    if newton_check is not None:
        meta["newton_check"] = {
            **newton_check,
            "ran_on": "python" if used.startswith("python") else "compiled",
        }
    if sensor:
        meta["y0_measured"] = y0_meas.tolist()
        meta["sensor"] = {
            "measurement_noise": _describe_noise(measurement_noise),
            "quantization": qsteps.tolist(),
            "seed": 0 if seed is None else int(seed),
        }
        if hasattr(controller, "noise_sd"):  # the NIMC: was it told? (SimResult.summary)
            nsd = controller.noise_sd
            meta["controller_noise_sd"] = None if nsd is None else np.ravel(nsd).tolist()
    result = SimResult(
        t=t,
        r=r,
        y_d=y_d,
        v=v,
        y=y,
        u=u,
        d=d,
        a=a,
        mse=mse,
        mse_until=mse_until,
        diverged=diverged,
        t_diverged=t_bad,
        cause=cause,
        signals=signals,
        meta=meta,
    )
    return result, (None if states is None or last == 0 else states)


def _describe_noise(spec: NoiseSpec) -> Any:
    """What ``meta["sensor"]`` says about the noise argument (a number, a list, or a kind)."""
    if spec is None or isinstance(spec, int | float):
        return spec
    if callable(spec):
        return f"callable {getattr(spec, '__name__', type(spec).__name__)}"
    arr = np.asarray(spec)
    return arr.tolist() if arr.ndim <= 1 and arr.size <= 16 else f"sequence of shape {arr.shape}"


def _c_loop_sources(
    step_fn: StepFunction, stepper: Any, jit: bool | None, sensor: bool = False
) -> dict | None:
    """The C loop's sources (:mod:`.c_loop`) for a staged step (the adaptive NIMC), or None.

    It needs a C compiler, a plant step that is straight-line SX, a controller step
    CasADi writes C for (not a classic structure on CVODES) and ``jit`` not False
    (``jit=False`` keeps CasADi's virtual machine).
    """
    if step_fn.staged is None or jit is False or c_compiler() is None:
        return None
    if not stepper.step_function.is_a("SXFunction"):
        return None
    try:
        return loop_sources(stepper.step_function, step_fn, stepper.dt, sensor=sensor)
    except NotCompilableError:
        return None


def _python_path(
    stepper: Any, rest: tuple
) -> tuple[tuple[int, str, float | None, dict[str, Any]], str]:
    """The run on the Python path: the translated step where asked for, else the loop."""
    controller, engine, r, dist, y, u, band, progress, name, sensor, noise, qsteps = rest[:12]
    y0_meas, x0 = rest[12:]
    if engine == "python" or (engine == "auto" and AUTO_TRANSLATES):
        ran = run_translated(
            stepper,
            controller,
            r,
            dist,
            y,
            u,
            band,
            sensor,
            noise,
            qsteps,
            y0_meas,
            x0,
            name if progress else None,
            _bound_cause,
        )
        if ran is not None:
            return ran, "python-translated"
    ran = _loop_python(
        stepper,
        controller,
        r,
        dist,
        y,
        u,
        band,
        progress,
        name,
        sensor=(noise, qsteps, y0_meas) if sensor else None,
    )
    return ran, "python"


def _step_function(controller: Controller, engine: str, stepper: Any) -> StepFunction | None:
    """The controller's symbolic step for the compiled loop, or None for the Python loop.

    "auto" compiles only plants whose step is straight-line SX (``rk``, ``symplectic``):
    a step that calls CVODES, IDAS or a root-finder runs inside CasADi too with
    ``engine="casadi"``, but an integrator failure then costs the compiled run and a
    Python replay that finds the failing sample. A staged step (the adaptive NIMC) is
    compiled by "auto" only into the C loop: in CasADi's ``mapaccum`` it is slower than
    the Python loop (its covariances are copied every sample).
    """
    if engine in ("python", "numpy"):
        return None
    if engine == "auto" and not stepper.step_function.is_a("SXFunction"):
        return None
    if engine == "auto" and not getattr(controller, "compile_by_default", True):
        return None  # e.g. the adaptive NIMC: compiled only on request (slower today)
    if not isinstance(controller, Compilable):
        if engine == "casadi":
            raise NotCompilableError(
                f"engine='casadi' needs a controller with casadi_step(); "
                f"{type(controller).__name__} has none (use engine='auto' or 'python')"
            )
        return None
    try:
        return controller.casadi_step()
    except NotCompilableError:
        if engine == "casadi":
            raise
        return None


def _loop_python(
    stepper: Any,
    controller: Controller,
    r: np.ndarray,
    dist: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    band: tuple[np.ndarray, np.ndarray],
    progress: bool,
    name: str,
    sensor: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[int, str, float | None, dict[str, np.ndarray]]:
    """The Python loop: fills y, u in place; returns (last, cause, t_bad, signals).

    ``sensor``: (noise, quantiser steps, measured y_0); the controller then sees
    Q(y_k + n_k) instead of y_k.
    """
    N, q = r.shape[0] - 1, r.shape[1]
    if sensor is not None:
        noise, qsteps, y_seen = sensor[0], sensor[1], sensor[2].copy()
    dt = stepper.dt
    low, high = band
    # everything that does not change per sample is looked up once: the band as Python
    # floats (one comparison per output instead of three numpy calls), the bound methods
    lows, highs = low.tolist(), high.tolist()
    channels = range(q)
    add_dist = bool(np.any(dist != 0.0))
    recorder = Recorder() if isinstance(controller, Instrumented) else None
    record = None if recorder is None else recorder.record
    signals_of = None if recorder is None else controller.signals
    control_step, plant_step = controller.step, stepper.step
    finite, ndarray, float64 = math.isfinite, np.ndarray, np.float64
    last, cause, t_bad = N, "", None
    steps: Any = range(1, N + 1)
    if progress:
        from tqdm.auto import tqdm  # optional display, imported only when asked for

        steps = tqdm(steps, desc=f"{name}", unit="step", leave=False)
    for k in steps:
        try:
            seen = y[k - 1] if sensor is None else y_seen
            uk = control_step(r[k], seen)
            if not (type(uk) is ndarray and uk.dtype == float64 and uk.shape == (q,)):
                uk = _as_input(uk, q, controller, name)
            if record is not None:
                record(signals_of())
            if not all(map(finite, uk.tolist())):
                last, t_bad = k - 1, k * dt
                cause = f"the controller returned a non-finite input u = {uk.tolist()}"
                break
            u[k] = uk
            yk = plant_step(uk)
            if add_dist:
                yk = yk + dist[k]
            y[k] = yk
            if sensor is not None:
                y_seen = quantize(yk + noise[k], qsteps)
        except (IntegrationError, NotInvertibleError, NumericalError) as exc:
            last, cause, t_bad = k - 1, f"{type(exc).__name__}: {exc}", k * dt
            break
        yl = yk.tolist()
        for j in channels:
            if not lows[j] <= yl[j] <= highs[j]:  # NaN fails too
                break
        else:
            continue
        last, t_bad = k, k * dt
        cause = _bound_cause(band, y[k])
        break
    signals = recorder.arrays(last) if recorder is not None else {}
    return last, cause, t_bad, signals


def _as_input(uk: Any, q: int, controller: Controller, name: str) -> np.ndarray:
    """A controller's output as a float array of shape (q,), or ShapeError (the slow path)."""
    uk = np.asarray(uk, dtype=float)
    if uk.shape != (q,) and uk.size == q:
        uk = uk.reshape(q)
    if uk.shape != (q,):
        raise ShapeError(
            f"controller {type(controller).__name__} returned an input of shape "
            f"{uk.shape}; the plant {name!r} has {q} inputs"
        )
    return uk


def _loop_casadi(
    stepper: Any,
    step_fn: StepFunction,
    r: np.ndarray,
    dist: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    band: tuple[np.ndarray, np.ndarray],
    jit: bool,
    progress: bool,
    name: str,
    c_sources: dict | None = None,
    sensor: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[int, str, float | None, dict[str, np.ndarray], str, np.ndarray | None]:
    """The compiled loop with the Python loop's verdicts; fills y, u in place.

    Returns (last, cause, t_bad, signals, engine, states) with ``states`` the plant's
    internal states s_0 ... s_last the loop advanced (None from the C loop).

    ``c_sources``: run the C loop of :mod:`.c_loop` on them instead of ``mapaccum``.
    ``sensor``: (noise, quantiser steps): the loop carries the measurement
    Q(y_k + n_k) to the controller; the noise goes in as data next to ``dist``.
    """
    N, q = r.shape[0] - 1, r.shape[1]
    dt = stepper.dt
    p = stepper.plant.p
    y_start = y[0]
    if sensor is not None:
        noise, qsteps = sensor
        y_start = quantize(y[0] + noise[0], qsteps)
        dist = np.hstack([dist, noise])
        p = np.concatenate([np.asarray(p, dtype=float).ravel(), qsteps])
    if step_fn.data is not None:  # row k - 1 of the step's data beside d_k at sample k
        rows = np.zeros((N + 1, step_fn.data.shape[1]))
        rows[1:] = step_fn.data[:N]
        dist = np.hstack([dist, rows])
    z0 = np.concatenate([stepper.internal_state, step_fn.x0, y_start])
    bar = None
    on_chunk = None
    if progress:
        from tqdm.auto import tqdm  # optional display, imported only when asked for

        bar = tqdm(total=N, desc=f"{name}", unit="step", leave=False)

        def on_chunk(done: int) -> None:
            bar.update(done - bar.n)

    try:
        run: Any = None
        if c_sources is not None:
            run = run_c_loop(
                c_sources,
                stepper.step_function,
                step_fn,
                z0,
                r,
                dist,
                p,
                bound=band,
                on_chunk=on_chunk,
            )
        if run is None:
            loop, numbers = lifted_loop(
                stepper.step_function, step_fn, q, sensor=sensor is not None
            )
            run = run_compiled(
                loop,
                z0,
                r,
                dist,
                np.concatenate([np.asarray(p, dtype=float).ravel(), numbers]),
                bound=band,
                jit=jit,
                on_chunk=on_chunk,
                expand=step_fn.expand,
                keep_states=stepper.internal_state.size,
            )
    finally:
        if bar is not None:
            bar.close()
    n = run.u.shape[0]
    # the Python loop's order of checks at sample k: the controller (fault, a
    # non-finite input), the plant (state not finite), then the bound on y_k
    pre = (run.fault[:, 0] != 0) | ~np.all(np.isfinite(run.u), axis=1) | (run.fault[:, 1] != 0)
    post = ~np.all((run.y >= band[0]) & (run.y <= band[1]), axis=1)
    bad = np.flatnonzero(pre | post)
    last, cause, t_bad = N, "", None
    if bad.size:
        i = int(bad[0])
        k = i + 1
        t_bad = k * dt
        if run.fault[i, 0] != 0:
            last, cause = k - 1, step_fn.fault_message(int(run.fault[i, 0]), run.signals[i])
        elif not np.all(np.isfinite(run.u[i])):
            last = k - 1
            cause = f"the controller returned a non-finite input u = {run.u[i].tolist()}"
        elif run.fault[i, 1] != 0:
            last = k - 1
            cause = (
                f"IntegrationError: {name} state is not finite at t = {t_bad:.6g} "
                f"{stepper.plant.time_unit} (sample {k})"
            )
        else:
            last = k
            cause = _bound_cause(band, run.y[i])
    m = min(last, n)
    u[1 : m + 1] = run.u[:m]
    y[1 : m + 1] = run.y[:m]
    # like the recorder: no recorded step, no signal arrays
    signals = step_fn.unpack(run.signals[:last]) if step_fn.signals and last > 0 else {}
    if step_fn.finish is not None:  # e.g. the adaptive NIMC's adapted inverse
        ns = stepper.internal_state.size
        step_fn.finish(run.state_after(last)[ns : ns + step_fn.n_states], signals)
    states = getattr(run, "states", None)
    if states is not None:
        states = np.vstack([z0[None, : states.shape[1]], states[: min(last, n)]])
    return last, cause, t_bad, signals, run.engine, states


def _stop_band(plant: Plant, r: np.ndarray, bound: float | None) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) per output outside which a run stops (see ``simulate``'s ``bound``)."""
    q = r.shape[1]
    if bound is not None:
        return np.full(q, -bound), np.full(q, bound)
    fin = np.where(np.isfinite(r), r, np.nan)
    rlo, rhi = np.nanmin(fin, axis=0), np.nanmax(fin, axis=0)
    if plant.operating_range_given:
        lo, hi = np.array(plant.operating_range, dtype=float).T
        lo, hi = np.minimum(lo, rlo), np.maximum(hi, rhi)
    else:
        lo, hi = rlo.copy(), rhi.copy()
        flat = ~(hi > lo)
        size = np.where(np.abs(lo) > 0, np.abs(lo), 1.0)
        lo[flat] -= 0.5 * size[flat]
        hi[flat] += 0.5 * size[flat]
    span = hi - lo
    return lo - BOUND_SPANS * span, hi + BOUND_SPANS * span


def _bound_cause(band: tuple[np.ndarray, np.ndarray], yk: np.ndarray) -> str:
    low, high = band
    if np.all(low == -high) and np.all(low == low[0]):
        return f"output left the bound |y| <= {high[0]:g}: y = {yk.tolist()}"
    bounds = ", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in zip(low, high, strict=True))
    return (
        f"output went {BOUND_SPANS:g} spans beyond its operating region (stop band "
        f"{bounds}): y = {yk.tolist()}"
    )


def _with_first(s: np.ndarray | None, first: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """A signal over k = 1..N as a full (N + 1, q) array with row 0 = ``first``."""
    if s is None:
        return fallback
    return np.vstack([first[None, :], s])


def _events(mask: np.ndarray | None, dt: float) -> dict[str, np.ndarray]:
    """``event_time``, ``event_kind`` (codes 1, 2, 3) from per-sample event bit masks."""
    if mask is None:
        return {"event_time": np.array([], dtype=float), "event_kind": np.array([], dtype=int)}
    times, kinds = [], []
    for k in np.flatnonzero(mask):
        for kind in EventKind:
            if int(mask[k]) & kind.bit:
                times.append((k + 1) * dt)
                kinds.append(kind.code)
    return {"event_time": np.array(times, dtype=float), "event_kind": np.array(kinds, dtype=int)}
