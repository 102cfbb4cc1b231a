"""The extended Kalman filter's symbolic update: the numpy update's numbers, compiled."""

import numpy as np
import pytest

import nimc_toolbox as nt
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.estimation import ExtendedKalman
from nimc_toolbox.exceptions import InvalidParameterError, NotCompilableError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant


def _drive(ekf, steps, q, seed):
    """Feed the numpy update and the symbolic one the same noisy samples; both outputs."""
    f, x = ekf.casadi_update(q)
    rng = np.random.default_rng(seed)
    out_np, out_sx = [], []
    for k in range(steps):
        y = 0.1 * np.sin(0.05 * k + np.arange(q)) + 1e-3 * rng.standard_normal(q)
        u = 0.3 * np.cos(0.03 * k + np.arange(q))
        out_np.append(ekf.update(y, u))
        x, X = f(x, y, u)
        x = np.asarray(x).ravel()
        out_sx.append(np.asarray(X))
    return np.array(out_np), np.array(out_sx), x


@pytest.mark.parametrize(
    ("name", "table"), [("pendulum", "4.1"), ("cylindrical_robot", None)], ids=str
)
def test_the_symbolic_update_gives_the_numpy_update(name, table):
    """One output (order 2) and two outputs (the robot: levels of r and theta interleaved)."""
    model = seed_plant(name, table) if table else seed_plant(name)
    q = model.n_outputs
    ekf = ExtendedKalman(model, 1e-3, input_sd=0.05)  # the robot's inputs are unbounded
    ekf.reset(0.01, np.zeros(q))
    a, b, x = _drive(ekf, 150, q, seed=3)
    assert a.shape == b.shape == (150, model.order + 1, q)
    scale = np.abs(a).max(axis=0)  # per level and output: the levels differ by decades
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-11 * scale.max())
    np.testing.assert_allclose(b / scale, a / scale, rtol=0, atol=1e-11)
    nz = model.n_states + q
    # the state it carries is the filter's: (z, P) with P column by column
    np.testing.assert_allclose(x[:nz], np.r_[ekf._z], rtol=0, atol=1e-11 * scale.max())
    np.testing.assert_allclose(
        x[nz:].reshape(nz, nz, order="F"), ekf.P, rtol=1e-9, atol=1e-14 * np.abs(ekf.P).max()
    )


def test_a_nimc_with_the_ekf_compiles_and_agrees_with_the_numpy_path():
    design, plant = seed_plant("pendulum", "4.1"), seed_plant("pendulum", "4.2")
    F = design_filter(1.5, 0.9)
    runs = {}
    for engine in ("numpy", "casadi"):
        c = NIMC(F, ExactInverse(design), estimator=ExtendedKalman(design, 1e-3))
        runs[engine] = nt.simulate(
            plant, c, "square", 0.01, 3.0, "rk", engine=engine, measurement_noise=1e-3, seed=1
        )
    assert runs["casadi"].meta["engine"] == "casadi"
    u = runs["numpy"].u
    np.testing.assert_allclose(runs["casadi"].u, u, rtol=0, atol=1e-11 * np.abs(u).max())


def test_the_symbolic_update_is_refused_where_it_has_no_form():
    model = seed_plant("pendulum", "4.1")
    ekf = ExtendedKalman(model, 1e-3)
    with pytest.raises(NotCompilableError, match="reset"):
        ekf.casadi_update(1)
    ekf.reset(0.01, np.zeros(1))
    with pytest.raises(InvalidParameterError, match="q must be"):
        ekf.casadi_update(2)
