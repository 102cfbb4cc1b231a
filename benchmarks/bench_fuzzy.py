"""Speed of the fuzzy core: FBF evaluation and RLS updates (issue: Foundation).

Run: ``python benchmarks/bench_fuzzy.py`` (prints a Markdown table; best of 5 repeats).
"""

from __future__ import annotations

import warnings

import numpy as np
from common import best, print_table

from nimc_toolbox.fuzzy import FBFRegressor, rls_update


def bench_rls(L: int, number: int, rng: np.random.Generator, with_copy: bool = False):
    """Seconds per rls_update with L parameters (and per np.copyto of Q if asked)."""
    A = rng.standard_normal((L, L))
    Q = A @ A.T / L + np.eye(L)
    theta = np.zeros(L)
    ps = rng.random((64, L))
    ps /= ps.sum(axis=1, keepdims=True)  # basis rows sum to one
    k = iter(range(10**9))
    max_trace = 10 * np.trace(Q)  # the guard is checked every step, as in a real run
    t = best(lambda: rls_update(theta, Q, ps[next(k) % 64], 1.0, 0.999, max_trace), number)
    if not with_copy:
        return t
    scratch = np.empty_like(Q)
    return t, best(lambda: np.copyto(scratch, Q), number)


def main() -> list[tuple[str, float, str, str]]:
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, size=(300, 3))
    model = FBFRegressor().fit(X, np.sin(X).sum(axis=1))  # 3 inputs, 125 rules
    row, one = X[:1].copy(), X[0].copy()
    batch = rng.uniform(-1, 1, size=(10_000, 3))
    rows = []
    t = best(lambda: model.predict(row), 20_000)
    rows.append(("predict, 1 point, 125 rules", t * 1e6, "µs", "≤ 10 µs"))
    t = best(lambda: model.predict_one(one), 20_000)
    rows.append(("predict_one, 125 rules", t * 1e6, "µs", "(loop path)"))
    t = best(lambda: model.predict(batch), 20) / batch.shape[0]
    rows.append(("predict, 10,000 points, 125 rules", t * 1e6, "µs/point", "≤ 0.5 µs/point"))

    t = bench_rls(125, 20_000, rng)
    rows.append(("rls_update, 125 parameters", t * 1e6, "µs", "≤ 25 µs"))
    t, t_copy = bench_rls(3125, 10, rng, with_copy=True)
    rows.append(("rls_update, 3125 parameters", t * 1e3, "ms", "≤ 4 × copyto"))
    rows.append(("np.copyto of Q (3125²)", t_copy * 1e3, "ms", ""))
    rows.append(("rls_update / copyto", t / t_copy, "×", "≤ 4"))
    return rows


if __name__ == "__main__":
    warnings.simplefilter("ignore")  # the wind-up guard acts in the 3125-rule case
    print_table(main())
