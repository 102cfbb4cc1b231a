"""Plants as CasADi symbolic ODEs: the seed's plants, exact inverses, steppers (chapter 3-4)."""

from ._inverse import PlantInverse
from ._parameters import Equilibrium, Parameter
from ._plant import DEFAULT_OPERATING_RANGE, Plant, Residual
from ._pyfunc import python_function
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
from ._steppers import (
    INTEGRATOR_OPTIONS,
    Integrator,
    SeedStepper,
    Stepper,
    SymplecticEulerStepper,
    ZOHStepper,
    make_stepper,
)

__all__ = [
    "DEFAULT_OPERATING_RANGE",
    "INTEGRATOR_OPTIONS",
    "OPERATING_RANGES",
    "SEED_PARAMETERS",
    "SINGULAR_TOLERANCE",
    "Equilibrium",
    "Integrator",
    "Parameter",
    "Plant",
    "PlantInverse",
    "Residual",
    "SeedStepper",
    "Stepper",
    "SymplecticEulerStepper",
    "ZOHStepper",
    "cylindrical_robot",
    "inverted_pendulum",
    "make_stepper",
    "pendulum",
    "python_function",
    "seed_plant",
    "van_der_pol",
]
