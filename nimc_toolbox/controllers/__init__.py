"""Controller blocks: protocols, NIMC, the inverse models, adaptation laws, PID, PID-FLC, NMPC."""

import warnings as _warnings

from .adaptation import EVENT_CODES, Adaptation, Event, EventKind, ResetMode, StabilityMonitor
from .features import (
    INNER_BANDWIDTH,
    INNER_TO_FILTER,
    dissertation_features,
    inner_bandwidth_rule,
    realized_features,
    robust_features,
    seed_features,
)
from .fuzzy_inverse import FuzzyInverse, inverse_structure, seed_robot_structure
from .inverse_models import ExactInverse
from .iosys import controller_iosys
from .learning import LearningPairs
from .nimc import NIMC, Formulation, Structure
from .nmpc import NMPC, NMPCSettings, NMPCWeights, SolverFailure, SolverStatus, solver_statistics
from .pid import PID
from .pidflc import PIDFLC, macvicar_whelan
from .protocols import (
    AdaptationContext,
    AdaptationLaw,
    AdaptiveInverse,
    Compilable,
    Controller,
    CovarianceReset,
    Instrumented,
    InverseModel,
    ReferenceShaping,
)
from .rls_law import ContinuousRLS
from .step_function import RLSBlock, SignalSlot, StagedStep, StepFunction
from .strategy import AdaptiveStrategy

__all__ = [
    "EVENT_CODES",
    "INNER_BANDWIDTH",
    "INNER_TO_FILTER",
    "NIMC",
    "NMPC",
    "PID",
    "PIDFLC",
    "Adaptation",
    "AdaptationContext",
    "AdaptationLaw",
    "AdaptiveInverse",
    "AdaptiveStrategy",
    "Compilable",
    "ContinuousRLS",
    "Controller",
    "CovarianceReset",
    "Event",
    "EventKind",
    "ExactInverse",
    "Formulation",
    "FuzzyInverse",
    "Instrumented",
    "InverseModel",
    "LearningPairs",
    "NMPCSettings",
    "NMPCWeights",
    "RLSBlock",
    "ReferenceShaping",
    "ResetMode",
    "SignalSlot",
    "SolverFailure",
    "SolverStatus",
    "StabilityMonitor",
    "StagedStep",
    "StepFunction",
    "Structure",
    "controller_iosys",
    "dissertation_features",
    "inner_bandwidth_rule",
    "inverse_structure",
    "macvicar_whelan",
    "realized_features",
    "robust_features",
    "seed_features",
    "seed_robot_structure",
    "solver_statistics",
]

_MOVED_TO_DESIGN = ("identify", "IdentificationRecipe", "IdentificationResult")


def __getattr__(name: str) -> object:
    """Deprecated aliases: identification moved to :mod:`nimc_toolbox.design`."""
    if name in _MOVED_TO_DESIGN:
        _warnings.warn(
            f"nimc_toolbox.controllers.{name} moved to nimc_toolbox.design.{name}",
            DeprecationWarning,
            stacklevel=2,
        )
        from .. import design  # deprecated alias: the one allowed upward import

        return getattr(design, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
