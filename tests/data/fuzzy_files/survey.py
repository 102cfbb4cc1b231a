"""Every fuzzylite example file against pyfuzzylite's outputs (see README.md).

    PYTHONPATH=$PWD python tests/data/fuzzy_files/survey.py EXAMPLES REFERENCE.json [FILTER]

Prints one line per file that is refused or differs by more than 1e-6, then the counts.
"""

import json
import sys
import warnings
from pathlib import Path

import numpy as np

from nimc_toolbox.fuzzy.io import from_fis, from_fll

root, refs = Path(sys.argv[1]), json.loads(Path(sys.argv[2]).read_text())
ok = bad = refused = 0
only = sys.argv[3] if len(sys.argv) > 3 else ""
for name, ref in sorted(refs.items()):
    if only and only not in name:
        continue
    if "error" in ref:
        print("NOREF", name)
        continue
    text = (root / name).read_text()
    try:
        read = from_fll if name.endswith(".fll") else from_fis
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            e = read(text, system="engine")
    except Exception as exc:
        refused += 1
        print("REFUSED", name, type(exc).__name__, str(exc)[:200])
        continue
    X = np.array(ref["inputs"])
    Y = np.array([[np.nan if v is None else v for v in r] for r in ref["outputs"]])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            got = e.evaluate(X)
    except Exception as exc:
        bad += 1
        print("EVALFAIL", name, type(exc).__name__, str(exc)[:200])
        continue
    if got.shape != Y.shape:
        bad += 1
        print("DIFF", name, "shape", got.shape, Y.shape)
        continue
    err = np.nanmax(np.abs(got - Y)) if np.isfinite(Y).any() else 0
    nanmis = (np.isnan(got) != np.isnan(Y)).sum()
    if err <= 1e-6 and nanmis == 0:
        ok += 1
    else:
        bad += 1
        print("DIFF", name, type(e).__name__, f"{err:.3g}", "nan-mismatch", nanmis)
print("ok", ok, "bad", bad, "refused", refused)
