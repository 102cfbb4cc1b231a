"""Plants as CasADi symbolic ODEs: the seed's plants, exact inverses, steppers (chapter 3-4)."""

from ._bracket import (
    BRACKET_CELLS,
    OUT_OF_REACH,
    ROOT_FOUND,
    UNDECIDED,
    bracket_check,
    bracket_inverse,
    bracketable,
)
from ._conversions import as_state_space
from ._inverse import PlantInverse
from ._inverse_newton import AGREEMENT_RTOL, INVERSE_ITERATIONS, inverse_agrees, newton_inverse
from ._lie import ZeroDynamics, lie_derivative, linear_zeros, output_derivatives
from ._lie_inverse import LieInverse
from ._newton_seed import NEWTON_ITERATIONS, NewtonSeedStepper, newton_unconverged
from ._parameters import Equilibrium, Parameter
from ._plant import DEFAULT_OPERATING_RANGE, Plant, Residual
from ._pyfunc import python_function
from ._reactor import van_de_vusse
from ._rk_check import RK_CHECK_TOLERANCE, RK_SUBSTEPS, rk_step_error
from ._rk_check_cache import StepCheck, checked_step_error, clear_check_cache
from ._roots import SINGULAR_TOLERANCE
from ._seed import (
    OPERATING_RANGES,
    SEED_PARAMETERS,
    cylindrical_robot,
    inverted_pendulum,
    pendulum,
    seed_plant,
    van_der_pol,
)
from ._state_space import StateSpacePlant
from ._steppers import (
    INTEGRATOR_OPTIONS,
    ImplicitEulerStepper,
    Integrator,
    SeedStepper,
    Stepper,
    SymplecticEulerStepper,
    ZOHStepper,
    make_stepper,
)

__all__ = [
    "AGREEMENT_RTOL",
    "BRACKET_CELLS",
    "DEFAULT_OPERATING_RANGE",
    "INTEGRATOR_OPTIONS",
    "INVERSE_ITERATIONS",
    "NEWTON_ITERATIONS",
    "OPERATING_RANGES",
    "OUT_OF_REACH",
    "RK_CHECK_TOLERANCE",
    "RK_SUBSTEPS",
    "ROOT_FOUND",
    "SEED_PARAMETERS",
    "SINGULAR_TOLERANCE",
    "UNDECIDED",
    "Equilibrium",
    "ImplicitEulerStepper",
    "Integrator",
    "LieInverse",
    "NewtonSeedStepper",
    "Parameter",
    "Plant",
    "PlantInverse",
    "Residual",
    "SeedStepper",
    "StateSpacePlant",
    "StepCheck",
    "Stepper",
    "SymplecticEulerStepper",
    "ZOHStepper",
    "ZeroDynamics",
    "as_state_space",
    "bracket_check",
    "bracket_inverse",
    "bracketable",
    "checked_step_error",
    "clear_check_cache",
    "cylindrical_robot",
    "inverse_agrees",
    "inverted_pendulum",
    "lie_derivative",
    "linear_zeros",
    "make_stepper",
    "newton_inverse",
    "newton_unconverged",
    "output_derivatives",
    "pendulum",
    "python_function",
    "rk_step_error",
    "seed_plant",
    "van_de_vusse",
    "van_der_pol",
]
