"""Closed-loop simulation: the runner, its result, metrics, plots and the recorder."""

from .metrics import effort_metrics, step_metrics
from .recorder import Recorder
from .result import SimResult
from .runner import JIT_MIN_SAMPLES, MAX_SAMPLES, Engine, simulate

__all__ = [
    "JIT_MIN_SAMPLES",
    "MAX_SAMPLES",
    "Engine",
    "Recorder",
    "SimResult",
    "effort_metrics",
    "simulate",
    "step_metrics",
]
