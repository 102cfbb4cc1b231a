"""Fuzzy sets, membership functions and the fuzzy basis function (FBF) expansion (chapter 2)."""

from ._basis import (
    fbf_basis,
    fbf_expansion_symbolic,
    fbf_predict,
    grid_centres,
    normalized_memberships,
)
from ._engine import EngineOutput, EngineRule, EngineVariable, FuzzyEngine, LinearTerm, RuleBlock
from ._fbf import MAX_FIT_BYTES, FBFRegressor, fit_shared
from ._labels import term_labels
from ._least_squares import (
    AUTO_CHOLESKY_PARAMS,
    LSQ_SOLVERS,
    LeastSquaresResult,
    batch_least_squares,
    batch_least_squares_shared,
    rls_update,
    windup_message,
)
from ._linguistic import LinguisticVariable, Rule, TermShape
from ._mamdani import Aggregation, Defuzzifier, MamdaniSystem
from ._membership import (
    Gaussian,
    GeneralizedBell,
    MembershipFunction,
    Sigmoid,
    Trapezoidal,
    Triangular,
    gaussian,
    generalized_bell,
    sigmoid,
    trapezoidal,
    triangular,
)
from ._operators import (
    Implication,
    TConorm,
    TNorm,
    complement,
    default_aggregation,
    fuzzy_and,
    fuzzy_or,
    implication,
    t_conorm,
    t_norm,
)
from ._plotting import (
    plot_fbf_membership,
    plot_fbf_surface,
    plot_mamdani_firing,
    plot_mamdani_surface,
    plot_membership_functions,
)
from ._ridge import PRIORS
from ._shapes import ShapeTerm
from ._sugeno import SugenoSystem
from .io import from_fis, from_fll, to_fis, to_fll

__all__ = [
    "AUTO_CHOLESKY_PARAMS",
    "LSQ_SOLVERS",
    "MAX_FIT_BYTES",
    "PRIORS",
    "Aggregation",
    "Defuzzifier",
    "EngineOutput",
    "EngineRule",
    "EngineVariable",
    "FBFRegressor",
    "FuzzyEngine",
    "Gaussian",
    "GeneralizedBell",
    "Implication",
    "LeastSquaresResult",
    "LinearTerm",
    "LinguisticVariable",
    "MamdaniSystem",
    "MembershipFunction",
    "Rule",
    "RuleBlock",
    "ShapeTerm",
    "Sigmoid",
    "SugenoSystem",
    "TConorm",
    "TNorm",
    "TermShape",
    "Trapezoidal",
    "Triangular",
    "batch_least_squares",
    "batch_least_squares_shared",
    "complement",
    "default_aggregation",
    "fbf_basis",
    "fbf_expansion_symbolic",
    "fbf_predict",
    "fit_shared",
    "from_fis",
    "from_fll",
    "fuzzy_and",
    "fuzzy_or",
    "gaussian",
    "generalized_bell",
    "grid_centres",
    "implication",
    "normalized_memberships",
    "plot_fbf_membership",
    "plot_fbf_surface",
    "plot_mamdani_firing",
    "plot_mamdani_surface",
    "plot_membership_functions",
    "rls_update",
    "sigmoid",
    "t_conorm",
    "t_norm",
    "term_labels",
    "to_fis",
    "to_fll",
    "trapezoidal",
    "triangular",
    "windup_message",
]
