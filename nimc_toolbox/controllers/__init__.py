"""Controllers: the InverseModel and Controller protocols, NIMC, and the inverse models."""

from .adaptation import Adaptation, Event, ResetMode, StabilityMonitor
from .features import INNER_BANDWIDTH, realized_features, robust_features, seed_features
from .fuzzy_inverse import FuzzyInverse, inverse_structure, seed_robot_structure
from .identification import IdentificationRecipe, IdentificationResult, identify
from .inverse_models import ExactInverse
from .nimc import NIMC, Formulation, Structure
from .pid import PID
from .pidflc import PIDFLC
from .protocols import Controller, InverseModel

__all__ = [
    "INNER_BANDWIDTH",
    "NIMC",
    "PID",
    "PIDFLC",
    "Adaptation",
    "Controller",
    "Event",
    "ExactInverse",
    "Formulation",
    "FuzzyInverse",
    "IdentificationRecipe",
    "IdentificationResult",
    "InverseModel",
    "ResetMode",
    "StabilityMonitor",
    "Structure",
    "identify",
    "inverse_structure",
    "realized_features",
    "robust_features",
    "seed_features",
    "seed_robot_structure",
]
