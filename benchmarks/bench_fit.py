"""Speed of the batch least-squares fit of the FBF model (issue 32, item 4).

Run: ``python benchmarks/bench_fit.py`` (the 125-rule rows, best of 5) and
``python benchmarks/bench_fit.py --large`` (adds the 3125-rule rows, one repeat each:
a fit takes from seconds to minutes). One BLAS thread throughout, as the toolbox pins
it. Prints a Markdown table.

Rows:

* ``fit``: :meth:`FBFRegressor.fit` with each solver (basis, least squares, the RLS
  covariance, the rank and cond(P^T P));
* ``plain``: the basis matrix and ``numpy.linalg.lstsq`` only (no covariance, no
  checks), the baseline the 125-rule fit must not be slower than;
* ``shared``: two outputs on one regressor, :func:`fit_shared` against two fits (125
  rules only: at 3125 rules it saves the second fit's factorisation whole).

The 3125-rule regressors are 5 inputs x 5 terms on 6250 samples (2 per rule, as
``default_samples`` gives the seed robot): uniform data (full rank) and data on the
manifold ``x4 = x0 * x1`` (rank-deficient, like the robot's, whose fit takes the SVD
of the square factor).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from common import best, print_table
from threadpoolctl import threadpool_limits

from nimc_toolbox.exceptions import IllConditionedWarning
from nimc_toolbox.fuzzy import FBFRegressor, fbf_basis, fit_shared


def _data(n: int, n_inputs: int, manifold: bool, seed: int = 0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, size=(n, n_inputs))
    if manifold:
        X[:, -1] = X[:, 0] * X[:, 1]
    y = np.sin(2 * X[:, 0]) * X[:, 1] + X[:, 2:].sum(axis=1) ** 2
    return X, y, np.cos(X).sum(axis=1)


def _fit_rows(label: str, X, y, y2, repeat: int, goal: str, shared: bool = True):
    model = FBFRegressor(input_range=[[-1.1, 1.1]] * X.shape[1])
    rows = []
    times = {}
    for solver in ("qr", "svd"):
        times[solver] = best(lambda s=solver: model.fit(X, y, solver=s), 1, repeat)
        rows.append((f"fit, {label}, solver={solver}", times[solver], "s", goal))
    sig = np.full(X.shape[1], model.sigma_)

    def plain():
        P = fbf_basis(X * model.scale_ + model.offset_, model.centres_, sig)
        return np.linalg.lstsq(P, y, rcond=None)[0]

    t_plain = best(plain, 1, repeat)
    rows.append((f"plain basis + numpy lstsq, {label}", t_plain, "s", ""))
    ratio_goal = "≤ 1" if label.startswith("125") else ""
    rows.append((f"fit (qr) / plain, {label}", times["qr"] / t_plain, "×", ratio_goal))
    rows.append((f"fit (svd) / fit (qr), {label}", times["svd"] / times["qr"], "×", ""))
    if not shared:
        return rows
    two = [FBFRegressor(input_range=[[-1.1, 1.1]] * X.shape[1]) for _ in range(2)]
    Y = np.column_stack([y, y2])
    t_shared = best(lambda: fit_shared(two, X, Y), 1, repeat)
    rows.append((f"two outputs, one regressor, fit_shared, {label}", t_shared, "s", ""))
    rows.append((f"fit_shared / two fits (qr), {label}", t_shared / (2 * times["qr"]), "×", ""))
    return rows


def main(large: bool) -> list[tuple[str, float, str, str]]:
    rows = []
    with threadpool_limits(limits=1), warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)
        X, y, y2 = _data(1000, 3, manifold=False)
        rows += _fit_rows("125 rules, 1000 samples", X, y, y2, 5, "")
        if large:
            for manifold, what in ((False, "full rank"), (True, "rank-deficient")):
                X, y, y2 = _data(6250, 5, manifold)
                t = time.perf_counter()
                rows += _fit_rows(f"3125 rules, 6250 samples, {what}", X, y, y2, 1, "≤ 5 s", False)
                print(f"({what}: {time.perf_counter() - t:.0f} s)", rows[-5:], flush=True)
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--large", action="store_true", help="add the 3125-rule rows")
    print_table(main(parser.parse_args().large))
