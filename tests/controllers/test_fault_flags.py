"""The compiled inverses flag a non-finite input: CasADi simplifies ``u - u == 0`` to
true, so the guard is ``|u| < inf`` (a NaN fails every comparison)."""

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox.controllers import ExactInverse
from nimc_toolbox.plants import Plant


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_the_exact_inverse_flags_a_non_finite_input(bad):
    plant = Plant(lambda d, u, p: d[1] + d[0] - u, order=1, outputs=["y"], inputs=["u"],
                  parameters={})  # fmt: skip
    f = ExactInverse(plant).casadi_function()
    u, fault = f(ca.DM([[0.2, 0.1]]))
    assert float(u) == pytest.approx(0.3) and float(fault) == 0.0
    u, fault = f(ca.DM([[bad, 0.1]]))
    assert not np.isfinite(float(u)) and float(fault) == 1.0
