"""Plants several test files run (imported, not collected): one definition each.

* :func:`readme_tank`: the README's tank, h' = 0.8 q - k sqrt(h), h in [0.8, 1.6] m, its
  inflow q >= 0;
* :func:`squared_heater`: T' = (-(T - 300) + g u^2) / tau over hours, heating only, so
  the exact inverse has no root where the demand asks it to cool;
* :func:`tanh_stage`: a stage behind tanh(u) with ms dynamics, no root beyond the
  actuator's reach;
* :func:`sqrt_furnace`: T' = -(T - 300)/tau + g sqrt(u) in hours, u in [0, 4] (its input
  gain is infinite at u = 0);
* :func:`squared_fan`: a fan's speed in rpm near 1e3 over milliseconds, second order,
  its thrust k u^2 with u in [0, 10] (an inverse that commands u < 0 gets thrust back);
* :func:`sqrt_heater`: T'' + 2 T' + (T - 300) = g sqrt(max(P, 0)) in hours, P in [0, 100]
  (a user trial's thermal plant: second order, the heater's gain infinite at P = 0);
* :func:`piezo_stage`: x'' + 2 z w x' + w^2 x = b tanh(v) in ms, x near 1e-5, v in [-3, 3]
  (a user trial's piezo: the demand beyond tanh's reach on the drifted w);
* :func:`stiff_plant`: y' = -a (y - u) - 0.5 y^3, stiff for large a (the RK4 check's
  plant), with :func:`square_input`, the input sequence it is stepped with.

Each call makes a new Plant (tests that compare two instances need that).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from nimc_toolbox.plants import Plant


def readme_tank(k: float = 0.5, **overrides: Any) -> Plant:
    """The README's tank; ``overrides`` replace Plant arguments (e.g. ``time_unit="h"``)."""
    kw: dict[str, Any] = {
        "order": 1,
        "outputs": ["h"],
        "inputs": ["q"],
        "parameters": {"k": k},
        "operating_range": [(0.8, 1.6)],
        "input_range": [(0.0, np.inf)],
        "name": "tank",
    }
    return Plant(
        lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u, **(kw | overrides)
    )


def squared_heater() -> Plant:
    """T' = (-(T - 300) + g u^2) / tau (hours), T in [330, 370], u >= 0."""
    return Plant(
        lambda d, u, p: p.tau * d[1] + (d[0] - 300.0) - p.g * u**2,
        order=1,
        outputs=["T"],
        inputs=["u"],
        parameters={"tau": 2.0, "g": 50.0},
        operating_range=[(330.0, 370.0)],
        input_range=[(0.0, np.inf)],
        name="heater",
    )


def tanh_stage() -> Plant:
    """x'' + 420 x' + 9e4 x = 1800 b tanh(u) (ms dynamics), x in [5, 15] mm."""
    return Plant(
        lambda d, u, p: d[2] + 420.0 * d[1] + 9e4 * d[0] - p.b * 1800.0 * ca.tanh(u),
        order=2,
        outputs=["x"],
        inputs=["u"],
        parameters={"b": 1.0},
        operating_range=[(0.005, 0.015)],
        name="stage",
    )


def stiff_plant(a: float = 10.0) -> Plant:
    """y' = -a (y - u) - 0.5 y^3, y in [-1, 1]: RK4 needs substeps for large a."""
    return Plant(
        lambda d, u, p: d[1] + p.a * (d[0] - u) + 0.5 * d[0] ** 3,
        order=1,
        outputs=["y"],
        inputs=["u"],
        parameters={"a": a},
        operating_range=[(-1.0, 1.0)],
        name="stiff",
    )


def square_input(n: int = 400, level: float = 0.5) -> np.ndarray:
    """±level switching every second at dt = 0.01, shape (n, 1)."""
    t = np.arange(n) * 0.01
    return (level * np.sign(np.sin(2 * np.pi * t / 2)))[:, None]


def sqrt_furnace() -> Plant:
    """T' = -(T - 300)/tau + g sqrt(u), hours, T in [500, 800] K, u in [0, 4]."""
    return Plant(
        lambda d, u, p: d[1] + (d[0] - 300.0) / p.tau - p.g * ca.sqrt(ca.fmax(u[0], 0.0)),
        order=1,
        outputs=["T"],
        inputs=["u"],
        parameters={"tau": 2.0, "g": 150.0},
        operating_range=[(500.0, 800.0)],
        input_range=[(0.0, 4.0)],
        time_unit="h",
        name="furnace",
    )


def squared_fan(k: float = 25.0) -> Plant:
    """n'' + 2 z w n' + w^2 n = w^2 k u^2 (ms), n in [800, 1200] rpm, u in [0, 10]."""
    return Plant(
        lambda d, u, p: d[2] + 2 * p.z * p.w * d[1] + p.w**2 * (d[0] - p.k * u[0] ** 2),
        order=2,
        outputs=["n"],
        inputs=["u"],
        parameters={"z": 0.7, "w": 0.05, "k": k},
        operating_range=[(800.0, 1200.0)],
        input_range=[(0.0, 10.0)],
        time_unit="ms",
        name="fan",
    )


def sqrt_heater(g: float = 10.0) -> Plant:
    """T'' + a1 T' + a0 (T - Ta) = g sqrt(max(P, 0)), hours, T in [330, 370], P in [0, 100]."""
    return Plant(
        lambda d, u, p: d[2] + p.a1 * d[1] + p.a0 * (d[0] - p.Ta)
        - p.g * ca.sqrt(ca.fmax(u[0], 0.0)),
        order=2, outputs=["T"], inputs=["P"],
        parameters={"a1": 2.0, "a0": 1.0, "Ta": 300.0, "g": g},
        operating_range=[(330.0, 370.0)], input_range=[(0.0, 100.0)], time_unit="h",
        name="thermal",
    )  # fmt: skip


def piezo_stage(w: float = 2.0) -> Plant:
    """x'' + 2 z w x' + w^2 x = b tanh(v), ms, x in [2e-6, 1.4e-5], v in [-3, 3]."""
    return Plant(
        lambda d, u, p: d[2] + 2 * p.z * p.w * d[1] + p.w**2 * d[0] - p.b * ca.tanh(u[0]),
        order=2, outputs=["x"], inputs=["v"], parameters={"z": 0.3, "w": w, "b": 8e-5},
        operating_range=[(0.2e-5, 1.4e-5)], input_range=[(-3.0, 3.0)], time_unit="ms",
        name="piezo",
    )  # fmt: skip
