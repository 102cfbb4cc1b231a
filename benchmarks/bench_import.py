"""Start-up cost: ``import nimc_toolbox`` against ``import control, casadi``, and ``nimc --help``.

Each measurement is a fresh interpreter (``python -c ...``), so nothing is cached in
the process; the best of ``REPEATS`` wall-clock times is reported, the three commands
interleaved so that load from other jobs spreads over all of them. Run from the
repository root: ``PYTHONPATH=$PWD python benchmarks/bench_import.py``.

Goal (issue 29): ``import nimc_toolbox`` at most 0.3 s more than ``import control,
casadi`` in the same run, ``nimc --help`` under 0.5 s, and none of pandas, pyarrow,
dask or distributed loaded by the import.
"""

from __future__ import annotations

import subprocess
import sys
import time

REPEATS = 7
COMMANDS = {
    "import control, casadi": [sys.executable, "-c", "import control, casadi"],
    "import nimc_toolbox": [sys.executable, "-c", "import nimc_toolbox"],
    "nimc --help": [sys.executable, "-m", "nimc_toolbox.cli", "--help"],
}
HEAVY = ("pandas", "pyarrow", "dask", "distributed")


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    """Print the Markdown table of the start-up times."""
    best = dict.fromkeys(COMMANDS, float("inf"))
    for _ in range(REPEATS):
        for name, cmd in COMMANDS.items():
            best[name] = min(best[name], _wall(cmd))
    probe = (
        "import sys, nimc_toolbox; "
        f"print(len(sys.modules), [m for m in {HEAVY!r} if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    n_modules, heavy = out.stdout.strip().split(" ", 1)
    extra = best["import nimc_toolbox"] - best["import control, casadi"]
    print("| what | measured | unit | goal |")
    print("| --- | ---: | --- | --- |")
    for name, value in best.items():
        goal = "< 0.5 s" if name == "nimc --help" else ""
        print(f"| `{name}` | {value:.3f} | s | {goal} |")
    print(f"| `import nimc_toolbox` − `import control, casadi` | {extra:.3f} | s | ≤ 0.3 s |")
    print(f"| modules after `import nimc_toolbox` | {n_modules} | | |")
    print(f"| heavy modules loaded | {heavy} | | [] |")


if __name__ == "__main__":
    main()
