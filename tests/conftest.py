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
    """A maker of the README's tank (``tests/own_plants.py``; a new Plant per call)."""
    from .own_plants import readme_tank as make

    return make
