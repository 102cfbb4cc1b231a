"""Closed-loop simulation: the runner, its result, metrics, plots and the recorder."""

from ._c_source import CFiles, c_files, check_c_name
from ._executor import WORKER_ENV, client_imap, client_map, dask_client, worker_count
from ._logged import simulate
from ._metrics import (
    CHATTERING,
    RANGE_TOLERANCE,
    direction_reversals,
    effort_metrics,
    range_excess,
    step_metrics,
)
from ._recorder import Recorder
from ._result import SimResult
from ._runner import BOUND_SPANS, JIT_MIN_SAMPLES, MAX_SAMPLES, Engine
from ._sensor_note import sensor_note, suggested_noise_sd
from ._state_plots import internal_states, plot_internal_states
from ._verdict import BOUNDED_VERDICTS, Verdict, VerdictKind, judge

__all__ = [
    "BOUNDED_VERDICTS",
    "BOUND_SPANS",
    "CHATTERING",
    "JIT_MIN_SAMPLES",
    "MAX_SAMPLES",
    "RANGE_TOLERANCE",
    "WORKER_ENV",
    "CFiles",
    "Engine",
    "Recorder",
    "SimResult",
    "Verdict",
    "VerdictKind",
    "c_files",
    "check_c_name",
    "client_imap",
    "client_map",
    "dask_client",
    "direction_reversals",
    "effort_metrics",
    "internal_states",
    "judge",
    "plot_internal_states",
    "range_excess",
    "sensor_note",
    "simulate",
    "step_metrics",
    "suggested_noise_sd",
    "worker_count",
]
