"""Controllers: the InverseModel and Controller protocols, NIMC, and the inverse models."""

from .features import INNER_BANDWIDTH, robust_features, seed_features
from .inverse_models import ExactInverse
from .nimc import NIMC, Formulation, Structure
from .protocols import Controller, InverseModel

__all__ = [
    "INNER_BANDWIDTH",
    "NIMC",
    "Controller",
    "ExactInverse",
    "Formulation",
    "InverseModel",
    "Structure",
    "robust_features",
    "seed_features",
]
