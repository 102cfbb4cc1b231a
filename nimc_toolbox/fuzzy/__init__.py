"""Fuzzy sets, membership functions and the fuzzy basis function (FBF) expansion (chapter 2)."""

from .basis import fbf_basis, fbf_predict, grid_centres, normalized_memberships
from .fbf import FBFRegressor
from .labels import term_labels
from .least_squares import LeastSquaresResult, batch_least_squares, rls_update
from .membership import (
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
from .plotting import plot_fbf_membership, plot_fbf_surface, plot_membership_functions

__all__ = [
    "FBFRegressor",
    "Gaussian",
    "GeneralizedBell",
    "LeastSquaresResult",
    "MembershipFunction",
    "Sigmoid",
    "Trapezoidal",
    "Triangular",
    "batch_least_squares",
    "fbf_basis",
    "fbf_predict",
    "gaussian",
    "generalized_bell",
    "grid_centres",
    "normalized_memberships",
    "plot_fbf_membership",
    "plot_fbf_surface",
    "plot_membership_functions",
    "rls_update",
    "sigmoid",
    "term_labels",
    "trapezoidal",
    "triangular",
]
