"""Controller blocks: protocols, NIMC, the inverse models, adaptation laws, PID, PID-FLC, NMPC."""

from ._adaptation import EVENT_CODES, Adaptation, Event, EventKind, ResetMode, StabilityMonitor
from ._adaptation_record import adaptation_reason, adaptation_record
from ._domain import DomainEvent, DomainReporting
from ._features import (
    INNER_BANDWIDTH,
    INNER_TO_FILTER,
    dissertation_features,
    inner_bandwidth_rule,
    interval_features,
    realized_features,
    realized_weights,
    robust_features,
)
from ._fuzzy_inverse import FuzzyInverse, inverse_structure, seed_robot_structure
from ._inverse_models import ExactInverse
from ._iosys import controller_iosys
from ._learning import LearningPairs
from ._lift import LiftedStep, lift_constants
from ._limits import ULimit, checked_u_limit, input_limits, u_limit_from_text
from ._nimc import NIMC, Formulation, Structure
from ._pair_filter import FilteredPairs, pair_filter_rule
from ._pid import PID
from ._pidflc import PIDFLC, macvicar_whelan
from ._protocols import (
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
from ._rls_law import ContinuousRLS
from ._state_fuzzy import StateFuzzyInverse
from ._state_inverse import StateInverse, StateInverseModel, state_command
from ._step_function import RLSBlock, SignalSlot, StagedStep, StepFunction
from ._step_numbers import ParametricStep
from ._strategy import AdaptiveStrategy
from ._supervisor import Intervention, SupervisedStrategy, Supervision
from .nmpc import NMPC, NMPCSettings, NMPCWeights, SolverFailure, SolverStatus, solver_statistics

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
    "DomainEvent",
    "DomainReporting",
    "Event",
    "EventKind",
    "ExactInverse",
    "FilteredPairs",
    "Formulation",
    "FuzzyInverse",
    "Instrumented",
    "Intervention",
    "InverseModel",
    "LearningPairs",
    "LiftedStep",
    "NMPCSettings",
    "NMPCWeights",
    "ParametricStep",
    "RLSBlock",
    "ReferenceShaping",
    "ResetMode",
    "SignalSlot",
    "SolverFailure",
    "SolverStatus",
    "StabilityMonitor",
    "StagedStep",
    "StateFuzzyInverse",
    "StateInverse",
    "StateInverseModel",
    "StepFunction",
    "Structure",
    "SupervisedStrategy",
    "Supervision",
    "ULimit",
    "adaptation_reason",
    "adaptation_record",
    "checked_u_limit",
    "controller_iosys",
    "dissertation_features",
    "inner_bandwidth_rule",
    "input_limits",
    "interval_features",
    "inverse_structure",
    "lift_constants",
    "macvicar_whelan",
    "pair_filter_rule",
    "realized_features",
    "realized_weights",
    "robust_features",
    "seed_robot_structure",
    "solver_statistics",
    "state_command",
    "u_limit_from_text",
]
