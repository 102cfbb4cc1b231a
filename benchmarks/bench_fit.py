"""Speed of the batch least-squares fit of the FBF model (issue 32, item 4).

Run: ``python benchmarks/bench_fit.py`` (the 125-rule rows, best of 5),
``python benchmarks/bench_fit.py --large`` (adds the synthetic 3125-rule rows, one
repeat each: a fit takes from seconds to minutes) and
``python benchmarks/bench_fit.py --robot`` (the seed robot's own 3125-rule fit, as
``nimc reproduce`` identifies it in the realistic setting, by each solver: CPU seconds
of one process, with the load average, since the machine is shared). One BLAS thread
throughout, as the toolbox pins it. Prints a Markdown table.

Rows:

* ``fit``: :meth:`FBFRegressor.fit` with each solver (basis, least squares, the RLS
  covariance, the rank and cond(P^T P));
* ``plain``: the basis matrix and ``numpy.linalg.lstsq`` only (no covariance, no
  checks), the baseline the 125-rule fit must not be slower than;
* ``shared``: two outputs on one regressor, :func:`fit_shared` against two fits (125
  rules only: at 3125 rules it saves the second fit's factorisation whole);
* ``robot``: the robot's fit (:func:`fit_shared` on the data ``identify`` fitted) by
  "cholesky" (the default there, ``solver="auto"``) and "qr" (eq 2.42's minimum-norm
  rule), each checked before its time is reported: finite parameters, a training
  residual below 1 % of the targets' RMS, a covariance with a positive diagonal.

The 3125-rule regressors are 5 inputs x 5 terms on 6250 samples (2 per rule, as
``default_samples`` gives the seed robot): uniform data (full rank) and data on the
manifold ``x4 = x0 * x1`` (rank-deficient, like the robot's, whose fit takes the SVD
of the square factor).
"""

from __future__ import annotations

import argparse
import os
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
    for solver in ("qr", "svd", "cholesky"):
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
    rows.append((f"fit (cholesky) / fit (qr), {label}", times["cholesky"] / times["qr"], "×", ""))
    if not shared:
        return rows
    two = [FBFRegressor(input_range=[[-1.1, 1.1]] * X.shape[1]) for _ in range(2)]
    Y = np.column_stack([y, y2])
    t_shared = best(lambda: fit_shared(two, X, Y), 1, repeat)
    rows.append((f"two outputs, one regressor, fit_shared, {label}", t_shared, "s", ""))
    rows.append((f"fit_shared / two fits (qr), {label}", t_shared / (2 * times["qr"]), "×", ""))
    return rows


class FitFailedError(RuntimeError):
    """A benchmarked fit did not fit: its time would describe a failed fit."""


def _robot_data():
    """The models, features and targets ``identify`` fitted the robot's 3125 rules on."""
    import nimc_toolbox.design._identification as ident
    from nimc_toolbox.experiments.reproduction._builders import identify_for
    from nimc_toolbox.experiments.reproduction._specs import plant_spec

    seen = []
    real = ident.fit_shared

    def spy(models, X, Y, **kw):
        seen.append((models[0].get_params(), np.array(X), np.array(Y)))
        return real(models, X, Y, **kw)

    ident.fit_shared = spy
    try:
        identify_for(plant_spec("cylindrical_robot"), "realistic")
    finally:
        ident.fit_shared = real
    big = [(p, X, Y) for p, X, Y in seen if p["n_mf"] ** X.shape[1] >= 3125]
    if not big:
        raise FitFailedError("identify fitted no 3125-rule model of the robot")
    return big[0]


def _checked_fit(params, X, Y, solver: str) -> tuple[float, FBFRegressor]:
    model = FBFRegressor(**params)
    t0 = time.process_time()
    fit_shared([model], X, Y, solver=solver)
    seconds = time.process_time() - t0
    rms_y = float(np.sqrt(np.mean(Y**2)))
    ok = (
        np.isfinite(model.theta_).all()
        and model.fit_residual_rms_ < 1e-2 * rms_y
        and (np.diag(model.Q_) > 0).all()
    )
    if not ok:
        raise FitFailedError(
            f"robot fit, solver={solver}: residual {model.fit_residual_rms_:.3g} "
            f"(targets' RMS {rms_y:.3g}), theta finite {np.isfinite(model.theta_).all()}"
        )
    return seconds, model


def robot_rows() -> list[tuple[str, float, str, str]]:
    """The robot's fit by "cholesky" and "qr" (module docstring), CPU seconds."""
    params, X, Y = _robot_data()
    rows = []
    models = {}
    for solver in ("cholesky", "qr"):
        load = os.getloadavg()[0]
        seconds, models[solver] = _checked_fit(params, X, Y, solver)
        goal = "≤ 5 s" if solver == "cholesky" else ""
        rows.append((f"robot fit, solver={solver} (CPU; load {load:.1f})", seconds, "s", goal))
    for solver, m in models.items():
        rows.append((f"robot fit, solver={solver}: rank_", m.rank_, "", ""))
        rows.append((f"robot fit, solver={solver}: theta norm", np.linalg.norm(m.theta_), "", ""))
        rel = m.fit_residual_rms_ / float(np.sqrt(np.mean(Y**2)))
        rows.append((f"robot fit, solver={solver}: residual / targets' RMS", rel, "", ""))
    return rows


def main(large: bool, robot: bool = False) -> list[tuple[str, float, str, str]]:
    rows = []
    with threadpool_limits(limits=1), warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)
        if robot:
            return robot_rows()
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
    parser.add_argument("--robot", action="store_true", help="only the robot's fit rows")
    args = parser.parse_args()
    print_table(main(args.large, args.robot))
