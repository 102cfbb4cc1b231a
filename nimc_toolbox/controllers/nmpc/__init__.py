"""Nonlinear model predictive control: the tracking problem, its design rules, the controller.

:class:`NMPC` tracks y_d = F(r) with a plant model's stepper as its predictor. Its
settings (:class:`NMPCSettings`, :class:`NMPCWeights`) follow the fairness rule of the
comparisons: horizon, grid and weights from the filter's settling time and the plant's
ranges. The optimal control problem and its solvers (IPOPT or a real-time SQP iteration)
are internals of this package.
"""

from ._controller import (
    NMPC,
    SATURATION_TOLERANCE,
    NMPCSettings,
    NMPCWeights,
    SolverFailure,
    SolverStatus,
    solver_statistics,
)
from ._design import DEFAULT_HORIZON, MOVE_WEIGHT, TERMINAL_WEIGHT

__all__ = [
    "DEFAULT_HORIZON",
    "MOVE_WEIGHT",
    "NMPC",
    "SATURATION_TOLERANCE",
    "TERMINAL_WEIGHT",
    "NMPCSettings",
    "NMPCWeights",
    "SolverFailure",
    "SolverStatus",
    "solver_statistics",
]
