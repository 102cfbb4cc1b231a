"""The Python path of ``simulate`` against a plain pure-Python RK4 loop with the same law.

Inverted pendulum (Table 4.1 model, eq 4.1), ``design_filter(1.5, 0.9)``, Δt = 0.01 s,
the square reference, RK4 with 4 substeps per sample (``integrator="rk"``), the robust
formulation. The plain loops below are what a user would write by hand in Python
floats: the filter's discrete matrix, the formulation's linear feature map and the
inverse (the exact one written out from eq 4.1, or the 125-rule FBF expansion of
eq 2.16 as nested sums) with the matrices taken from the controller after ``reset``,
and the plant advanced by RK4 written out. They give the same outputs as ``simulate``
to round-off (checked before any time is reported). Per step = (a 2000-sample run
minus a 1-sample run) / 1999, best of 5, the two sides interleaved.

``engine="python"`` runs the controller's symbolic step translated to Python floats
(:mod:`nimc_toolbox.simulation._translated`), ``engine="numpy"`` its numpy ``step``
(the Python path before 0.4). Beside them, not a path of ``simulate``: the same loop
on the controller's own symbolic step (``casadi_step()``, the compiled engines' step)
and the RK4 step, both translated to straight-line Python floats
(``plants.python_function``): what the translated step costs without ``simulate``'s
per-sample bookkeeping.

Run: ``PYTHONPATH=$PWD python benchmarks/bench_python_path.py`` (Markdown table).
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np
from common import check_tracking, print_table

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.design import identify
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import make_stepper, python_function, seed_plant
from nimc_toolbox.references import initial_state, reference_signal

DT = 0.01
N = 2000
SUBSTEPS = 4


def _pendulum(p: dict[str, float]):
    m, M, ell, g = p["m"], p["M"], p["l"], p["g"]

    def accel(th: float, w: float, u: float) -> float:
        s, c = math.sin(th), math.cos(th)
        return ((m + M) * g * s - m * ell * s * c * w * w - u * c) / (ell * (M + m * s * s))

    def inverse(th: float, w: float, a: float) -> float:
        s, c = math.sin(th), math.cos(th)
        return -(ell * (M + m * s * s) * a + m * ell * s * c * w * w - (m + M) * g * s) / c

    def rk4(th: float, w: float, u: float) -> tuple[float, float]:
        h = DT / SUBSTEPS
        for _ in range(SUBSTEPS):
            k1t, k1w = w, accel(th, w, u)
            k2t, k2w = w + 0.5 * h * k1w, accel(th + 0.5 * h * k1t, w + 0.5 * h * k1w, u)
            k3t, k3w = w + 0.5 * h * k2w, accel(th + 0.5 * h * k2t, w + 0.5 * h * k2w, u)
            k4t, k4w = w + h * k3w, accel(th + h * k3t, w + h * k3w, u)
            th += h / 6 * (k1t + 2 * k2t + 2 * k3t + k4t)
            w += h / 6 * (k1w + 2 * k2w + 2 * k3w + k4w)
        return th, w

    return inverse, rk4


def _fbf(model):
    """The FBF expansion at one point in Python floats (eq 2.16 as nested sums)."""
    scale, offset = model._u_scale.tolist(), model._u_offset.tolist()
    centres = model._u_centres.tolist()
    m = model.n_mf
    theta = model.theta_.reshape(m, m, m).tolist()  # three inputs, 5 Gaussians each

    def predict(x0: float, x1: float, x2: float) -> float:
        t = []
        for x, sc, off, cs in zip((x0, x1, x2), scale, offset, centres, strict=True):
            z = x * sc + off
            t.append([math.exp(-((z - c) ** 2)) for c in cs])
        t0, t1, t2 = t
        num = 0.0
        for i in range(m):
            row = theta[i]
            acc = 0.0
            for j in range(m):
                acc += t1[j] * sum(a * b for a, b in zip(row[j], t2, strict=True))
            num += t0[i] * acc
        return num / (sum(t0) * sum(t1) * sum(t2))

    return predict


def plain_loop(controller: NIMC, plant, n: int, fuzzy=None) -> tuple[np.ndarray, float]:
    """The NIMC loop by hand: (outputs y_0 ... y_n, seconds)."""
    t = np.arange(n + 1) * DT
    r = reference_signal("square", plant, t)[:, 0].tolist()
    x0 = initial_state(plant, np.array([r[0]]))
    controller.reset(DT, x0[:1])
    filt = controller.discrete_filter
    G = filt._G.tolist()
    xi = filt.state.tolist()
    fmap = controller._features
    Av, Ap, Aw = fmap.A_v.tolist(), fmap.A_p.tolist(), fmap.A_w.tolist()
    inverse, rk4 = _pendulum(plant.values)
    if fuzzy is not None:
        predict = _fbf(fuzzy.models[0])
    t0 = time.perf_counter()
    th, om = float(x0[0]), float(x0[1])
    past = [th, th, th]
    v, w_prev = th, 0.0
    ys = [th]
    ns = len(xi)
    for k in range(1, n + 1):
        past = [th, past[0], past[1]]
        e = r[k] - (th - v)
        z = [*xi, e]
        out = [sum(a * b for a, b in zip(row, z, strict=True)) for row in G]
        xi, V = out[:ns], out[ns:]
        D = [
            sum(a * b for a, b in zip(Av[i], V, strict=True))
            + sum(a * b for a, b in zip(Ap[i], past, strict=True))
            + Aw[i] * w_prev
            for i in range(3)
        ]
        u = inverse(*D) if fuzzy is None else predict(*D)
        if not math.isfinite(u):
            raise RuntimeError("the plain loop's input is not finite")
        w_prev, v = D[2], V[0]
        th, om = rk4(th, om, u)
        if not -1e6 < th < 1e6:
            raise RuntimeError("the plain loop diverged")
        ys.append(th)
    return np.array(ys), time.perf_counter() - t0


def symbolic_loop(controller: NIMC, plant, n: int) -> tuple[np.ndarray, float]:
    """The loop on the controller's own symbolic step as Python floats: (y_0 ... y_n, s).

    Not what ``simulate`` runs: ``casadi_step()`` (the compiled engines' step, in
    CasADi's operation order) and the RK4 stepper's step, both translated to
    straight-line Python by ``plants.python_function``; what a Python path in the
    compiled step's order of operations would cost.
    """
    t = np.arange(n + 1) * DT
    r = reference_signal("square", plant, t)[:, 0].tolist()
    stepper = make_stepper(plant, DT, "rk")
    y0 = stepper.reset(initial_state(plant, np.array([r[0]])))
    controller.reset(DT, y0)
    step = controller.casadi_step()
    f = python_function(step.function.expand())
    g = stepper.step_function
    g = python_function(g if g.is_a("SXFunction") else g.expand())
    p = plant.p.tolist()
    t0 = time.perf_counter()
    x, s, y = step.x0.tolist(), stepper.internal_state.tolist(), [float(y0[0])]
    ys = [y[0]]
    for k in range(1, n + 1):
        x, u, _, fault = f(x, [r[k]], y)
        if fault[0] != 0 or not math.isfinite(u[0]):
            raise RuntimeError("the symbolic loop's controller failed")
        s = g(s, u, p)[0]
        y = [s[0]]
        if not -1e6 < y[0] < 1e6:
            raise RuntimeError("the symbolic loop diverged")
        ys.append(y[0])
    return np.array(ys), time.perf_counter() - t0


def simulate_per_step(make, plant, engine: str = "python") -> tuple[float, object]:
    t0 = time.perf_counter()
    res = simulate(plant, make(), "square", DT, N * DT, "rk", engine=engine)
    t_long = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate(plant, make(), "square", DT, DT, "rk", engine=engine)
    return (t_long - (time.perf_counter() - t0)) / (N - 1), res


def plain_per_step(make, plant, fuzzy) -> tuple[float, np.ndarray]:
    y, t_long = plain_loop(make(), plant, N, fuzzy)
    _, t_short = plain_loop(make(), plant, 1, fuzzy)
    return (t_long - t_short) / (N - 1), y


def main() -> list[tuple[str, float, str, str]]:
    plant = seed_plant("inverted_pendulum")
    F = design_filter(1.5, 0.9, rule="dissertation")
    fuzzy = identify(plant, F).inverse
    rows = []
    for label, inv in (("exact", ExactInverse(plant)), ("fuzzy (125 rules)", fuzzy)):

        def make(inv=inv):
            return NIMC(F, copy.deepcopy(inv))

        sim, plain, sym, num = [], [], [], []
        for _ in range(5):  # interleaved, best of 5
            tn, res_numpy = simulate_per_step(make, plant, "numpy")
            num.append(tn)
            ts, res = simulate_per_step(make, plant)
            if res.meta["engine"] != "python-translated":
                raise RuntimeError(f"engine='python' ran {res.meta['engine']}")
            tp, y_plain = plain_per_step(make, plant, None if inv is not fuzzy else fuzzy)
            sim.append(ts)
            plain.append(tp)
            y_sym, t_long = symbolic_loop(make(), plant, N)
            sym.append((t_long - symbolic_loop(make(), plant, 1)[1]) / (N - 1))
        check_tracking(res, f"simulate, {label}")
        check_tracking(res_numpy, f"simulate numpy, {label}")
        gap = float(np.max(np.abs(res.y[:, 0] - y_plain)))
        gap_numpy = float(np.max(np.abs(res_numpy.y[:, 0] - y_plain)))
        gap = max(gap, gap_numpy)
        if gap > 1e-9:
            raise RuntimeError(f"the plain {label} loop gives other numbers: max |dy| = {gap:.3g}")
        rows += [
            (f"simulate(engine='python'), {label} NIMC, per step", min(sim) * 1e6, "µs", ""),
            (f"simulate(engine='numpy'), {label} NIMC, per step", min(num) * 1e6, "µs", ""),
            (f"plain Python RK4 loop, {label} inverse, per step", min(plain) * 1e6, "µs", ""),
            (f"simulate(engine='python') / plain, {label}", min(sim) / min(plain), "×", "≤ 1"),
            (f"simulate(engine='numpy') / plain, {label}", min(num) / min(plain), "×", ""),
            (
                f"max |y_python - y_numpy| / max |y|, {label}",
                float(np.max(np.abs(res.y - res_numpy.y)) / np.max(np.abs(res.y))),
                "",
                "",
            ),
            (f"max |y_simulate - y_plain|, {label}", gap, "rad", "round-off"),
            (f"symbolic step as Python floats, {label}, per step", min(sym) * 1e6, "µs", ""),
            (f"symbolic step as Python floats / plain, {label}", min(sym) / min(plain), "×", ""),
            (
                f"max |y_simulate - y_symbolic|, {label}",
                float(np.max(np.abs(res.y[:, 0] - y_sym))),
                "rad",
                "",
            ),
        ]
    return rows


if __name__ == "__main__":
    print_table(main())
