"""Workflows that run simulations to build controllers: identification and fair tuning."""

from .identification import (
    IdentificationRecipe,
    IdentificationResult,
    NoisyInput,
    identify,
    random_steps,
)
from .tuning import (
    BOUNDS,
    TuningResult,
    baseline,
    evaluate_baseline,
    input_gain_sign,
    tune_baseline,
)

__all__ = [
    "BOUNDS",
    "IdentificationRecipe",
    "IdentificationResult",
    "NoisyInput",
    "TuningResult",
    "baseline",
    "evaluate_baseline",
    "identify",
    "input_gain_sign",
    "random_steps",
    "tune_baseline",
]
