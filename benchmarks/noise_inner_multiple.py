"""The Kalman differentiator that follows the NIMC's inner loop, ω = m λ.

Table 4.2 pendulum with the exact (Table 4.1) and the identified fuzzy NIMC, and the
exact NIMC on the Table 4.1 plant it was built for; ``design_filter(1.5, 0.9)``, Δt =
0.01 s, ±0.2 rad square of period 10 s, 20 s, ``rk``, noise seed 1; finite differences
and m = 2, 3, 4.

Run: ``PYTHONPATH=. python benchmarks/noise_inner_multiple.py`` (a few minutes).
"""

from __future__ import annotations

import copy

import nimc_toolbox as nt
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.estimation import KalmanDifferentiator
from nimc_toolbox.experiments.reproduction._builders import identify_for
from nimc_toolbox.experiments.reproduction._specs import plant_spec
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.references import square


def main() -> None:
    F = design_filter(1.5, 0.9)
    p41, p42 = seed_plant("pendulum", "4.1"), seed_plant("pendulum", "4.2")
    inverse = identify_for(plant_spec("pendulum"), "realistic").inverse
    ref = square(-0.2, 0.2, 10.0)
    cases = [
        ("exact, 4.2", p42, lambda: ExactInverse(p41)),
        ("fuzzy, 4.2", p42, lambda: copy.deepcopy(inverse)),
        ("exact, own model", p41, lambda: ExactInverse(p41)),
    ]
    for mult in (None, 2.0, 3.0, 4.0):
        for name, plant, make in cases:
            for sd in (0.0, 1e-3):
                est = None if mult is None else KalmanDifferentiator(2, inner_multiple=mult)
                c = NIMC(F, make(), estimator=est)
                r = nt.simulate(
                    plant, c, ref, 0.01, 20.0, "rk", measurement_noise=sd or None, seed=1
                )
                m = r.metrics()["theta"]
                print(
                    f"m={mult} {name:16s} sd {sd:g}: MSE {r.mse[0]:.3g} u_peak {m['u_peak']:.3g} "
                    f"chatter {m['chatter']:.3f} u_tv {m['u_tv']:.3g}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
