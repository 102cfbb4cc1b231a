"""An exact NIMC without u_limit saturates at the plant's input_range where no input solves.

A user trial (twice): a piezo stage in ms whose input acts through tanh, range ±3; on
the drifted plant the demanded x'' needed more than tanh(3) gives, the Newton inverse
found roots only outside the range and the run stopped at 2.5 ms as "diverged" (the
plant had not). With u_limit the same loop saturated and tracked.
"""

import casadi as ca
import numpy as np

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant

from ..own_plants import squared_heater


def piezo(w: float = 2.0) -> Plant:
    return Plant(
        lambda d, u, p: d[2] + 2 * p.z * p.w * d[1] + p.w**2 * d[0] - p.b * ca.tanh(u[0]),
        order=2, outputs=["x"], inputs=["v"], parameters={"z": 0.3, "w": w, "b": 8e-5},
        operating_range=[(0.2e-5, 1.4e-5)], input_range=[(-3.0, 3.0)], time_unit="ms",
    )  # fmt: skip


def test_the_run_saturates_at_the_input_range_instead_of_stopping():
    F, design, drifted = design_filter(5.0, 0.9), piezo(), piezo(2.6)
    kw = {"dt": 0.05, "t_final": 30.0}
    free = simulate(drifted, NIMC(F, ExactInverse(design)), "square", engine="numpy", **kw)
    assert not free.diverged and len(free.t) == 601
    lost = free.signals["saturated"][:, 0]
    assert 0.05 < lost.mean() < 0.6  # measured 0.248: where tanh(3) is not enough
    assert np.all(np.abs(free.u[1:][lost, 0]) == 3.0)  # at a corner of the range
    assert free.verdict.kind.value == "saturated"
    limited = NIMC(F, ExactInverse(design), u_limit=[(-3.0, 3.0)])
    held = simulate(drifted, limited, "square", engine="numpy", **kw)
    assert free.mse[0] < 3 * held.mse[0]  # measured 9.2e-13 against 6.4e-13
    auto = simulate(drifted, NIMC(F, ExactInverse(design)), "square", **kw)
    # compiled since the bracketed inverse (main fell back to Python: the unrolled
    # Newton left the root-finder's root); the same roots to the features' round-off
    assert auto.meta["engine"] == "casadi"
    np.testing.assert_allclose(auto.u, free.u, rtol=0, atol=1e-10)  # measured 2.8e-12


def test_the_compiled_step_saturates_where_the_python_path_does():
    """A one-sided range (u >= 0 through u²): T cannot fall faster than it cools, so the
    inverse has no input there; both engines hold u = 0 and count it saturated."""
    P, F = squared_heater(), design_filter(0.5, order=1)
    runs = [
        simulate(P, NIMC(F, ExactInverse(P)), "square", 0.005, 10.0, engine=e)
        for e in ("numpy", "casadi")
    ]
    py, cc = runs
    assert cc.meta["engine"] == "casadi" and not py.diverged
    lost = py.signals["saturated"][:, 0]
    assert lost.any() and np.all(py.u[1:][lost, 0] == 0.0)
    np.testing.assert_array_equal(cc.signals["saturated"], py.signals["saturated"])
    np.testing.assert_allclose(cc.u, py.u, rtol=0, atol=1e-9 * np.abs(py.u).max())
