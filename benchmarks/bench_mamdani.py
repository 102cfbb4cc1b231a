"""Speed of a 7x7-rule PD-type Mamdani system (issue: Fuzzy inference).

Run: ``python benchmarks/bench_mamdani.py`` (Markdown table; best of 5 repeats).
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
    return rows


if __name__ == "__main__":
    print_table(main())
