"""The identification's noisy excitation loop on the compiled engine (StepFunction.data)."""

from __future__ import annotations

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.codegen import export_c
from nimc_toolbox.controllers import NIMC, ExactInverse, StepFunction, controller_iosys
from nimc_toolbox.design import NoisyInput
from nimc_toolbox.exceptions import InvalidParameterError, NotCompilableError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square


def _noisy(tank: Plant, rows: int) -> NoisyInput:
    noise = np.random.default_rng(0).normal(size=(rows, 1)) * 0.4
    limits = (np.array([0.0]), np.array([2.5]))  # the clip acts (u near 0 and above 2.5)
    return NoisyInput(NIMC(design_filter(2.0, order=1), ExactInverse(tank)), noise, limits)


def test_the_noisy_loop_compiles_and_gives_the_python_numbers(readme_tank):
    tank = readme_tank()
    ref = square(0.8, 1.6, 4.0)
    runs = {
        e: simulate(tank, _noisy(tank, 600), ref, 0.01, 6.0, "rk", engine=e)
        for e in ("auto", "python")
    }
    assert runs["auto"].meta["engine"] == "casadi"
    np.testing.assert_allclose(runs["auto"].u, runs["python"].u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(runs["auto"].y, runs["python"].y, rtol=0, atol=1e-12)
    u = runs["python"].u[1:, 0]
    assert np.any(u == 0.0) and np.any(u == 2.5)  # both clips were exercised
    for key, value in runs["python"].signals.items():
        np.testing.assert_allclose(runs["auto"].signals[key], value, rtol=0, atol=1e-12)


def test_a_run_longer_than_the_noise_stays_on_the_python_path_and_raises_there(readme_tank):
    tank = readme_tank()
    with pytest.raises(IndexError):
        simulate(tank, _noisy(tank, 100), square(0.8, 1.6, 4.0), 0.01, 2.0, "rk")


def test_a_step_with_data_is_checked_and_refused_by_export_and_python_control(
    readme_tank, tmp_path
):
    tank = readme_tank()
    c = _noisy(tank, 50)
    c.reset(0.01, np.array([0.8]))
    step = c.casadi_step()
    assert step.data is not None and step.data.shape == (50, 1)
    with pytest.raises(InvalidParameterError, match="data must have shape"):
        StepFunction(step.function, step.x0, step.signals, data=np.zeros((5, 2)))
    with pytest.raises(InvalidParameterError, match="with data"):
        StepFunction(step.function, step.x0, step.signals)
    with pytest.raises(NotCompilableError, match="recorded sequence"):
        export_c(c, tmp_path / "noisy.c", 0.01, [0.8])
    with pytest.raises(NotCompilableError, match="recorded sequence"):
        controller_iosys(c, 0.01, [0.8])
