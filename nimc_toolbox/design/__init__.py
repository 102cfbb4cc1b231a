"""Workflows that run simulations to build controllers: identification and fair tuning."""

from ._identification import (
    IdentificationRecipe,
    IdentificationResult,
    NoisyInput,
    identify,
    random_steps,
)
from ._state_identification import StateIdentificationResult, identify_state
from ._tuning import (
    BOUNDS,
    CHATTER_LIMIT,
    DECADES,
    TuningResult,
    baseline,
    evaluate_baseline,
    gain_scales,
    input_gain_sign,
    scaled_bounds,
    tune_baseline,
)

__all__ = [
    "BOUNDS",
    "CHATTER_LIMIT",
    "DECADES",
    "IdentificationRecipe",
    "IdentificationResult",
    "NoisyInput",
    "StateIdentificationResult",
    "TuningResult",
    "baseline",
    "evaluate_baseline",
    "gain_scales",
    "identify",
    "identify_state",
    "input_gain_sign",
    "random_steps",
    "scaled_bounds",
    "tune_baseline",
]
