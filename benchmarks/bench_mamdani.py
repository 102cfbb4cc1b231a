"""Speed of a 7x7-rule PD-type Mamdani system (issue: Fuzzy inference).

Run: ``python benchmarks/bench_mamdani.py`` (Markdown table; best of 5 repeats).
"""

from __future__ import annotations

import timeit

import numpy as np

from nimc_toolbox.fuzzy import Defuzzifier, LinguisticVariable, MamdaniSystem


def best(stmt, number: int, repeat: int = 5) -> float:
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number


def main() -> list[tuple[str, float, str, str]]:
    e = LinguisticVariable.uniform("e", (-1, 1), 7)
    de = LinguisticVariable.uniform("de", (-1, 1), 7)
    u = LinguisticVariable.uniform("u", (-1, 1), 7)
    lab = e.labels
    rules = [
        f"IF e is {lab[i]} and de is {lab[j]} THEN u is {lab[min(6, max(0, i + j - 3))]}"
        for i in range(7)
        for j in range(7)
    ]
    X = np.random.default_rng(0).uniform(-1, 1, (10_000, 2))
    rows = []
    for imp, dz in (
        ("mini", "centroid"),
        ("product", "centre_average"),
        ("mini", "maximum"),
        ("max_min", "centroid"),
    ):
        fls = MamdaniSystem([e, de], u, rules, implication=imp, defuzzifier=Defuzzifier(dz))
        one = best(lambda fls=fls: fls.evaluate(X[:1]), 2000)
        batch = best(lambda fls=fls: fls.evaluate(X), 3) / X.shape[0]
        goal1 = "≤ 100 µs" if (imp, dz) == ("mini", "centroid") else ""
        goalb = "≤ 10 µs/point" if (imp, dz) == ("mini", "centroid") else ""
        rows.append((f"{imp} + {dz}, 1 point", one * 1e6, "µs", goal1))
        rows.append((f"{imp} + {dz}, 10,000 points", batch * 1e6, "µs/point", goalb))
    return rows


if __name__ == "__main__":
    print("| what | measured | unit | goal |\n| --- | ---: | --- | --- |")
    for name, value, unit, goal in main():
        print(f"| {name} | {value:.3g} | {unit} | {goal} |")
