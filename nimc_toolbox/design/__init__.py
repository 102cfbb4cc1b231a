"""Workflows that build controllers: identification and fair tuning.

Identification from a model (:func:`identify`) or from logged data
(:func:`identify_from_data`, with order selection and experiment design).
"""

from ._data import IdentificationData
from ._derivatives import SmoothedDerivatives, smooth_derivatives
from ._excitation import Excitation, excitation
from ._from_data import DataIdentificationResult, identify_from_data, matched_inputs
from ._identification import (
    IdentificationRecipe,
    IdentificationResult,
    NoisyInput,
    identify,
    random_steps,
)
from ._order import OrderSelection, select_order
from ._span import MIN_SPAN_SHARE, SpanCoverage, span_coverage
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
from ._widen import MAX_WIDENING, ReferenceWidening, widen_reference

__all__ = [
    "BOUNDS",
    "CHATTER_LIMIT",
    "DECADES",
    "MAX_WIDENING",
    "MIN_SPAN_SHARE",
    "DataIdentificationResult",
    "Excitation",
    "IdentificationData",
    "IdentificationRecipe",
    "IdentificationResult",
    "NoisyInput",
    "OrderSelection",
    "ReferenceWidening",
    "SmoothedDerivatives",
    "SpanCoverage",
    "StateIdentificationResult",
    "TuningResult",
    "baseline",
    "evaluate_baseline",
    "excitation",
    "gain_scales",
    "identify",
    "identify_from_data",
    "identify_state",
    "input_gain_sign",
    "matched_inputs",
    "random_steps",
    "scaled_bounds",
    "select_order",
    "smooth_derivatives",
    "span_coverage",
    "tune_baseline",
    "widen_reference",
]
