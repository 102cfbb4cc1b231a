"""Reference outputs of fuzzylite's example files, computed by pyfuzzylite 8.

pyfuzzylite 8 needs numpy < 2, so this runs in its own environment::

    python -m venv /tmp/fl && /tmp/fl/bin/pip install "numpy<2" pyfuzzylite
    /tmp/fl/bin/python tests/data/fuzzy_files/make_reference.py EXAMPLES OUT.json [FILES...]

EXAMPLES is fuzzylite's ``examples/`` folder. For each ``.fll`` the engine is evaluated
at ``N_POINTS`` inputs drawn (seed 0) uniformly over each input's range, plus the
range ends. A ``.fis`` has no pyfuzzylite importer: its reference is the ``.fll`` of
the same name evaluated the MATLAB way (the aggregated set sampled at
``linspace(lo, hi, 101)``, ``som``/``lom`` by magnitude, the middle of the range where
nothing fires).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import fuzzylite as fl
import numpy as np

N_POINTS = 40


def _inputs(engine: fl.Engine) -> np.ndarray:
    rng = np.random.default_rng(0)
    cols = []
    for v in engine.input_variables:
        x = rng.uniform(v.minimum, v.maximum, N_POINTS)
        cols.append(np.concatenate([[v.minimum, v.maximum], x]))
    return np.stack(cols, axis=1)


def _matlab(engine: fl.Engine, X: np.ndarray) -> list[list[float]]:
    out = []
    for row in X:
        for v, x in zip(engine.input_variables, row, strict=True):
            v.value = x
        engine.process()
        vals = []
        for o in engine.output_variables:
            d = type(o.defuzzifier).__name__
            mid = 0.5 * (o.minimum + o.maximum)
            if d in ("WeightedAverage", "WeightedSum"):
                y = float(o.value)
            else:
                g = np.linspace(o.minimum, o.maximum, 101)
                mu = np.asarray(o.fuzzy.membership(g), dtype=float).ravel()
                if mu.sum() <= 0:
                    y = float("nan")
                elif d == "Centroid":
                    y = float((g * mu).sum() / mu.sum())
                elif d == "Bisector":
                    y = float(g[np.argmax(np.cumsum(mu) >= mu.sum() / 2)])
                else:
                    at = g[mu == mu.max()]
                    y = float(
                        at.mean()
                        if d == "MeanOfMaximum"
                        else at[np.argmin(np.abs(at))]
                        if d == "SmallestOfMaximum"
                        else at[np.argmax(np.abs(at))]
                    )
            vals.append(mid if np.isnan(y) else y)
        out.append(vals)
    return out


def reference(path: Path) -> dict:
    """Inputs and pyfuzzylite's outputs for one example file."""
    fll = path.with_suffix(".fll")
    engine = fl.FllImporter().from_string(fll.read_text())
    X = _inputs(engine)
    if path.suffix == ".fis":
        Y = _matlab(engine, X)
    else:
        for i, v in enumerate(engine.input_variables):
            v.value = X[:, i]
        engine.process()
        Y = np.stack([np.atleast_1d(o.value) for o in engine.output_variables], axis=1).tolist()
    return {"inputs": X.tolist(), "outputs": [[None if np.isnan(y) else y for y in r] for r in Y]}


def main() -> None:
    """Write the JSON of references for the files named (default: every .fll and .fis)."""
    root, target = Path(sys.argv[1]), Path(sys.argv[2])
    files = [root / f for f in sys.argv[3:]] or sorted(
        p for p in root.rglob("*") if p.suffix in (".fll", ".fis")
    )
    refs = {}
    for f in files:
        try:
            refs[str(f.relative_to(root))] = reference(f)
        except Exception as exc:
            refs[str(f.relative_to(root))] = {"error": f"{type(exc).__name__}: {exc}"}
    target.write_text(json.dumps(refs, indent=0))


if __name__ == "__main__":
    main()
