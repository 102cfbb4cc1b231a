"""Speed of a 7x7-rule PD-type Mamdani system (issue: Fuzzy inference).

Run: ``python benchmarks/bench_mamdani.py`` (Markdown table; best of 5 repeats). With
scikit-fuzzy importable (not a dependency: ``pip install --target DIR scikit-fuzzy``
and ``PYTHONPATH=DIR``), the same rule base in ``skfuzzy.control`` (7 triangles per
variable on a 201-point universe, centroid) is timed beside it, one point per call on
the same 100 points (a controller's samples: one ``(1, 2)`` row a call); with
pyfuzzylite importable (``pip install --target DIR pyfuzzylite``, not a dependency
either), the same system written by ``to_fll`` (Centroid 201, Minimum implication,
Maximum aggregation) is timed on the same 10,000 points in one vectorised
``process()``. Each peer is timed interleaved with ours (five rounds, best of each),
so both see the same load, and its outputs are checked against ours first (to their
integration grids: a few 1e-4).
"""

from __future__ import annotations

import numpy as np
from common import best, print_table

from nimc_toolbox.controllers._pidflc import macvicar_whelan
from nimc_toolbox.fuzzy import Defuzzifier


def main() -> list[tuple[str, float, str, str]]:
    X = np.random.default_rng(0).uniform(-1, 1, (10_000, 2))
    rows = []
    for imp, dz in (
        ("mini", "centroid"),
        ("product", "centre_average"),
        ("mini", "maximum"),
        ("max_min", "centroid"),
    ):
        fls = macvicar_whelan(implication=imp, defuzzifier=Defuzzifier(dz))
        one = best(lambda fls=fls: fls.evaluate(X[:1]), 2000)
        batch = best(lambda fls=fls: fls.evaluate(X), 3) / X.shape[0]
        goal1 = "≤ 100 µs" if (imp, dz) == ("mini", "centroid") else ""
        goalb = "≤ 10 µs/point" if (imp, dz) == ("mini", "centroid") else ""
        rows.append((f"{imp} + {dz}, 1 point", one * 1e6, "µs", goal1))
        rows.append((f"{imp} + {dz}, 10,000 points", batch * 1e6, "µs/point", goalb))
    rows += skfuzzy_rows()
    rows += fuzzylite_rows(X)
    return rows


def fuzzylite_rows(X: np.ndarray) -> list[tuple[str, float, str, str]]:
    """pyfuzzylite's vectorised batch against mini + centroid, or nothing."""
    try:
        import fuzzylite as fl
    except ImportError:
        return []
    from nimc_toolbox.fuzzy.io import to_fll

    fls = macvicar_whelan()
    engine = fl.FllImporter().from_string(to_fll(fls))

    def theirs() -> np.ndarray:
        engine.input_values = X
        engine.process()
        return engine.output_values[:, 0]

    gap = float(np.max(np.abs(theirs() - fls.evaluate(X))))
    if gap > 1e-3:  # Centroid 201 integrates by the midpoint rule: 2.4e-4 measured
        raise RuntimeError(f"pyfuzzylite's system gives another output (max gap {gap:.2g})")
    t_ours, t_theirs = [], []
    for _ in range(5):  # interleaved, so both see the same load
        t_ours.append(best(lambda: fls.evaluate(X), 1, repeat=1))
        t_theirs.append(best(theirs, 1, repeat=1))
    ours_t, theirs_t = min(t_ours), min(t_theirs)
    return [
        (
            "pyfuzzylite batch, mini + centroid, 10,000 points",
            theirs_t / X.shape[0] * 1e6,
            "µs/point",
            "",
        ),
        ("pyfuzzylite / nimc_toolbox, 10,000 points", theirs_t / ours_t, "×", "≥ 10"),
        ("max |pyfuzzylite - nimc_toolbox|, 10,000 points", gap, "", ""),
    ]


def skfuzzy_rows() -> list[tuple[str, float, str, str]]:
    """scikit-fuzzy's ``ctrl`` at one point against mini + centroid, or nothing."""
    try:
        import skfuzzy as fuzz
        from skfuzzy import control as ctrl
    except ImportError:
        return []
    grid = np.linspace(-1, 1, 201)
    e, de = ctrl.Antecedent(grid, "e"), ctrl.Antecedent(grid, "de")
    u = ctrl.Consequent(grid, "u", defuzzify_method="centroid")
    labs = ["NB", "NM", "NS", "ZE", "PS", "PM", "PB"]
    peaks = np.linspace(-1, 1, 7)
    h = peaks[1] - peaks[0]
    for v in (e, de, u):
        for k, lab in enumerate(labs):
            v[lab] = fuzz.trimf(grid, [peaks[k] - h, peaks[k], peaks[k] + h])
    rules = [
        ctrl.Rule(e[labs[i]] & de[labs[j]], u[labs[min(6, max(0, i + j - 3))]])
        for i in range(7)
        for j in range(7)
    ]
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))
    fls = macvicar_whelan()
    # a controller's samples: 100 points of the table, one (1, 2) float row per call
    rows = [p[None, :].copy() for p in np.random.default_rng(1).uniform(-1, 1, (100, 2))]

    def sk(x: np.ndarray) -> float:
        sim.input["e"], sim.input["de"] = x[0, 0], x[0, 1]
        sim.compute()
        return sim.output["u"]

    gap = max(abs(sk(x) - float(fls.evaluate(x)[0])) for x in rows)
    if gap > 1e-3:  # the same system, to its grid
        raise RuntimeError(f"scikit-fuzzy's system gives another output (max gap {gap:.2g})")

    def ours() -> None:
        for x in rows:
            fls.evaluate(x)

    def theirs() -> None:
        for x in rows:
            sk(x)

    t_ours, t_theirs = [], []
    for _ in range(5):  # interleaved, so both see the same load
        t_ours.append(best(ours, 20, repeat=1) / len(rows))
        t_theirs.append(best(theirs, 2, repeat=1) / len(rows))
    mine, peer = min(t_ours), min(t_theirs)
    return [
        ("nimc_toolbox, mini + centroid, 1 point (100 points, one a call)", mine * 1e6, "µs", ""),
        ("scikit-fuzzy ctrl, mini + centroid, 1 point (same points)", peer * 1e6, "µs", ""),
        ("scikit-fuzzy / nimc_toolbox, 1 point", peer / mine, "×", "≥ 10"),
        ("max |scikit-fuzzy - nimc_toolbox|, 100 points", gap, "", ""),
    ]


if __name__ == "__main__":
    print_table(main())
