"""The Table 4.2/4.3 pendulum rows of ``nimc reproduce`` as JSON (to compare two trees).

Run: ``PYTHONPATH=$PWD python benchmarks/verdict_reproduction_rows.py OUT.json``; then
compare two outputs with ``--diff A.json B.json`` (timings are left out).
"""

from __future__ import annotations

import json
import sys

from nimc_toolbox.experiments import reproduce_runs

SKIP = {"seconds", "seconds_per_sample"}


def rows() -> dict[str, dict]:
    rep = reproduce_runs(
        plants=("pendulum", "inverted_pendulum"),
        tables=("4.1", "4.2", "4.3"),
        controllers=("fuzzy", "adaptive", "exact", "pidflc", "pid"),
        ablations=False,
    )
    out = {}
    for run in rep.runs:
        s = run.summary()
        key = f"{s['setting']} {s['scenario']} {s['controller']}"
        out[key] = {k: v for k, v in s.items() if k not in SKIP}
    return out


def diff(a: dict, b: dict, path: str = "") -> list[str]:
    lines = []
    for k in sorted(set(a) | set(b)):
        p = f"{path}.{k}" if path else k
        if k not in a or k not in b:
            lines.append(f"{p}: only in {'B' if k not in a else 'A'}")
        elif isinstance(a[k], dict) and isinstance(b[k], dict):
            lines += diff(a[k], b[k], p)
        elif a[k] != b[k]:
            lines.append(f"{p}: {a[k]!r} -> {b[k]!r}")
    return lines


if __name__ == "__main__":
    if sys.argv[1] == "--diff":
        A, B = (json.load(open(f)) for f in sys.argv[2:4])
        print("\n".join(diff(A, B)) or "identical")
    else:
        json.dump(rows(), open(sys.argv[1], "w"), indent=1, default=str)
