"""Stepper.internal_from_physical on a whole path: the row-by-row mapping, as a copy."""

from __future__ import annotations

import casadi as ca
import numpy as np

from nimc_toolbox.plants import Plant, make_stepper


def _io_plant() -> Plant:
    return Plant(
        lambda d, u, p: d[2] + d[1] + p.k * d[0] - u,
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={"k": 2.0},
        name="io",
    )


def _ss_plant() -> Plant:
    return Plant.from_state_space(
        lambda x, u, p: ca.vertcat(x[1], -x[0] - 0.5 * x[1] + u),
        lambda x, p: 3.0 * x[0] + x[1] ** 2,
        states=["a", "b"],
        inputs=["u"],
        outputs=["y"],
        name="ss",
    )


def test_a_path_maps_as_its_rows_do_and_never_aliases_the_input():
    rng = np.random.default_rng(1)
    for plant, integrator in (
        (_io_plant(), "rk"),
        (_io_plant(), "symplectic"),
        (_ss_plant(), "rk"),
    ):
        stepper = make_stepper(plant, 0.01, integrator)
        X = rng.normal(size=(7, plant.n_states))
        keep = X.copy()
        S = stepper.internal_from_physical(X)
        rows = np.array([stepper.internal_from_physical(x) for x in X])
        np.testing.assert_array_equal(S, rows)
        S[...] = 0.0
        np.testing.assert_array_equal(X, keep)  # the caller's array is its own
    ss = make_stepper(_ss_plant(), 0.01, "rk").internal_from_physical(np.array([[1.0, 2.0]]))
    np.testing.assert_allclose(ss, [[7.0, 1.0, 2.0]])  # (h(x), x)
