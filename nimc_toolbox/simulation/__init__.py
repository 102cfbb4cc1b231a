"""Closed-loop simulation: the runner, its result, metrics, plots and the recorder."""

from .metrics import effort_metrics, step_metrics
from .recorder import Recorder
from .result import SimResult
from .runner import MAX_SAMPLES, simulate

__all__ = ["MAX_SAMPLES", "Recorder", "SimResult", "effort_metrics", "simulate", "step_metrics"]
