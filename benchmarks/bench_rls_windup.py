"""RLS with forgetting 0.9 on constant samples: the wind-up safeguard acts every step.

Issue 27 measured about 21 ms a step (35 minutes for 1e5 samples) for the 125-rule
FBF; the cost was OpenBLAS running each 125 x 125 rank-one ``dger`` on all its threads
on a loaded 2-core machine. Run: ``PYTHONPATH=. python benchmarks/bench_rls_windup.py``.
"""

import time
import warnings

import numpy as np

from nimc_toolbox.fuzzy import FBFRegressor


def main(n: int = 100_000) -> None:
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (300, 3))
    model = FBFRegressor(input_range=[(-1, 1)] * 3, forgetting=0.9).fit(X, X.sum(1))
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.partial_fit(np.zeros((n, 3)), np.zeros(n))
    seconds = time.perf_counter() - t0
    print(
        f"{n} samples, {model.n_rules_} rules: {seconds:.1f} s ({1e6 * seconds / n:.0f} us a "
        f"step), safeguard acted {model.n_windup_} times, trace(Q) {model.Q_.trace():.4g}"
    )


if __name__ == "__main__":
    main()
