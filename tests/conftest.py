"""Shared test set-up: matplotlib draws off screen and figures are closed after each test."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import pytest


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture
def readme_tank():
    """A maker of the README's tank: h' = 0.8 q - k sqrt(h), h in [0.8, 1.6] m (a new
    Plant per call, as tests that compare two instances need)."""
    import casadi as ca
    import numpy as np

    from nimc_toolbox.plants import Plant

    def make() -> Plant:
        return Plant(
            lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u,
            order=1,
            outputs=["h"],
            inputs=["q"],
            parameters={"k": 0.5},
            operating_range=[(0.8, 1.6)],
            input_range=[(0.0, np.inf)],
            name="tank",
        )

    return make
