"""Fair tuning of the baselines: minimise the same MSE against y_d that NIMC is judged by.

One documented, seeded routine for every plant: scipy's differential evolution over the
base-10 logarithms of the gains (PID: Kp, Ki, Kd; PID-FLC of PID type: Ke, Kd, Ku, Ki;
one set per output channel), on the nominal (Table 4.1) plant, the plant's standard
square-wave reference for 20 s at dt = 0.01 s, advanced with ``rk`` (the fast ZOH
integrator; it agrees with cvodes to 1e-6 on these runs). The cost is log10 of the
worst channel's MSE of y against y_d = F(r); a run that diverges costs 10. No
saturation: the NIMC runs have none either. The tuned values shipped with the package
(``tuned_baselines.json``) were produced by :func:`tune_baseline` with the defaults and
are reproduced by calling it again.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution

from ..exceptions import InvalidParameterError
from ..filters import design_filter
from ..plants import seed_plant
from .pid import PID
from .pidflc import PIDFLC

__all__ = ["TuningResult", "baseline", "seed_filter", "shipped_tunings", "tune_baseline"]

BOUNDS = {
    "pid": {"kp": (-2.0, 4.0), "ki": (-3.0, 4.0), "kd": (-3.0, 3.0)},
    "pidflc": {"ke": (-2.0, 3.0), "kd": (-3.0, 2.0), "ku": (-2.0, 4.0), "ki": (-2.0, 4.0)},
}
"""log10 bounds of each gain."""


@dataclass(frozen=True)
class TuningResult:
    """Outcome of :func:`tune_baseline`."""

    kind: str
    plant: str
    gains: dict[str, list[float]]
    mse: list[float]
    evaluations: int
    seconds: float


def seed_filter(plant_name: str) -> Any:
    """The seed's filter for a plant: eq 4.3, or §4.4's for the robot (``rule="seed"``)."""
    ts = 4 / (0.9 * 4.5) if plant_name == "cylindrical_robot" else 1.5
    return design_filter(ts, 0.9, rule="seed")


def input_gain_sign(plant_name: str) -> np.ndarray:
    """Sign of d y_j^(n) / d u_j at rest, per channel (the inverted pendulum's is -1).

    The baselines are given this one piece of plant knowledge: their gains are
    positive numbers multiplied by it.
    """
    from ..references import initial_state

    plant = seed_plant(plant_name)
    x0 = initial_state(plant)
    q = plant.n_outputs
    base = plant.ode(x0, np.zeros(q))[-q:]
    return np.array([np.sign(plant.ode(x0, np.eye(q)[j])[-q:][j] - base[j]) for j in range(q)])


def baseline(kind: str, plant_name: str, gains: dict[str, list[float]], filter: Any = None) -> Any:
    """A PID or PID-FLC (PID type) for a seed plant with the given per-channel gains.

    The output gains (Kp, Ki, Kd for PID; Ku, Ki for the FLC) are multiplied by
    :func:`input_gain_sign`.
    """
    q = seed_plant(plant_name).n_outputs
    s = input_gain_sign(plant_name)
    f = filter if filter is not None else seed_filter(plant_name)
    g = {k: np.asarray(v, dtype=float) for k, v in gains.items()}
    if kind == "pid":
        return PID(f, s * g["kp"], s * g["ki"], s * g["kd"], n_outputs=q)
    if kind == "pidflc":
        return PIDFLC(
            f, kind="pid", ke=g["ke"], kd=g["kd"], ku=s * g["ku"], ki=s * g["ki"], n_outputs=q
        )
    raise InvalidParameterError(f"kind must be 'pid' or 'pidflc', got {kind!r}")


def _gains(kind: str, z: np.ndarray, q: int) -> dict[str, list[float]]:
    names = list(BOUNDS[kind])
    vals = 10.0 ** np.asarray(z).reshape(len(names), q)
    return {n: vals[i].tolist() for i, n in enumerate(names)}


def evaluate(
    kind: str,
    plant_name: str,
    gains: dict[str, list[float]],
    integrator: str = "rk",
    t_final: float = 20.0,
) -> list[float]:
    """MSE per channel of a baseline on the nominal plant's standard reference."""
    from ..simulation import simulate

    res = simulate(
        seed_plant(plant_name),
        baseline(kind, plant_name, gains),
        "square",
        0.01,
        t_final,
        integrator,
    )
    return [float(m) for m in res.mse]


def tune_baseline(
    kind: str, plant_name: str, *, maxiter: int = 12, popsize: int = 6, seed: int = 0
) -> TuningResult:
    """Tune a baseline on the nominal seed plant (see the module docstring)."""
    if kind not in BOUNDS:
        raise InvalidParameterError(f"kind must be one of {list(BOUNDS)}, got {kind!r}")
    q = seed_plant(plant_name).n_outputs
    bounds = [b for b in BOUNDS[kind].values() for _ in range(q)]
    count = 0

    def cost(z: np.ndarray) -> float:
        nonlocal count
        count += 1
        mse = evaluate(kind, plant_name, _gains(kind, z, q))
        worst = max(mse)
        return 10.0 if not math.isfinite(worst) else max(math.log10(worst + 1e-300), -30.0)

    t0 = time.perf_counter()
    opt = differential_evolution(
        cost, bounds, maxiter=maxiter, popsize=popsize, seed=seed, polish=False, tol=1e-3
    )
    gains = _gains(kind, opt.x, q)
    return TuningResult(
        kind, plant_name, gains, evaluate(kind, plant_name, gains), count, time.perf_counter() - t0
    )


def shipped_tunings() -> dict[str, dict[str, Any]]:
    """The tuned gains shipped with the package: ``{plant: {kind: {...}}}``."""
    text = resources.files(__package__).joinpath("tuned_baselines.json").read_text()
    return json.loads(text)


def write_shipped(
    path: str,
    kinds: tuple[str, ...] = ("pid", "pidflc"),
    plants: tuple[str, ...] = ("inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot"),
) -> dict[str, Any]:
    """Tune every baseline on every seed plant and write the JSON that ships with the package.

    Run: ``python -m nimc_toolbox.controllers.tuning [kind ...]`` (about 7 minutes).
    """
    out: dict[str, Any] = {}
    for name in plants:
        for kind in kinds:
            res = tune_baseline(kind, name)
            out.setdefault(name, {})[kind] = {
                "gains": res.gains,
                "mse": res.mse,
                "evaluations": res.evaluations,
                "seconds": round(res.seconds, 1),
            }
            print(
                f"{name:18s} {kind:7s} mse {res.mse} ({res.evaluations} runs, {res.seconds:.0f} s)",
                flush=True,
            )
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)
    return out


if __name__ == "__main__":
    import sys

    kinds = tuple(sys.argv[1:]) or ("pid", "pidflc")
    write_shipped(f"tuned_{'_'.join(kinds)}.json", kinds)
