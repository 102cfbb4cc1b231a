"""Start-up cost: ``import nimc_toolbox`` against ``import control, casadi``, and ``nimc --help``.

Each measurement is a fresh interpreter (``python -c ...``), so nothing is cached in
the process; the best of ``REPEATS`` wall-clock times is reported, the commands
interleaved so that load from other jobs spreads over all of them. Bytecode is cached
as an installed package has it (a temporary ``PYTHONPYCACHEPREFIX``, warmed by one
untimed round, ``PYTHONDONTWRITEBYTECODE`` cleared): otherwise the toolbox's own
modules are compiled from source on every run while the site-packages ones are not.
Run from the repository root: ``PYTHONPATH=$PWD python benchmarks/bench_import.py``.

``import nimc_toolbox`` loads no subpackage (they load on first use), so the rows with
``from nimc_toolbox import simulate`` and ``import nimc_toolbox.experiments`` show what
a script that uses the toolbox pays.

Goal (issue 29): ``import nimc_toolbox`` at most 0.3 s more than ``import control,
casadi`` in the same run, ``nimc --help`` under 0.5 s, and none of pandas, pyarrow,
dask or distributed loaded by the import.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

REPEATS = 7
COMMANDS = {
    "import control, casadi": [sys.executable, "-c", "import control, casadi"],
    "import nimc_toolbox": [sys.executable, "-c", "import nimc_toolbox"],
    "from nimc_toolbox import simulate": [
        sys.executable,
        "-c",
        "from nimc_toolbox import simulate",
    ],
    "import nimc_toolbox.experiments": [sys.executable, "-c", "import nimc_toolbox.experiments"],
    "nimc --help": [sys.executable, "-m", "nimc_toolbox.cli", "--help"],
    "nimc -V": [sys.executable, "-m", "nimc_toolbox.cli", "-V"],
    "nimc simulate --help": [sys.executable, "-m", "nimc_toolbox.cli", "simulate", "--help"],
}
GOALS = {"nimc --help": "< 0.5 s", "nimc -V": "< 0.5 s"}
HEAVY = ("pandas", "pyarrow", "dask", "distributed")


def _wall(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    return time.perf_counter() - t0


def main() -> None:
    """Print the Markdown table of the start-up times."""
    with tempfile.TemporaryDirectory(prefix="nimc_pyc_") as cache:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPYCACHEPREFIX"] = cache
        for cmd in COMMANDS.values():  # warm the bytecode cache, untimed
            _wall(cmd, env)
        best = dict.fromkeys(COMMANDS, float("inf"))
        for _ in range(REPEATS):
            for name, cmd in COMMANDS.items():
                best[name] = min(best[name], _wall(cmd, env))
    probe = (
        "import sys, nimc_toolbox.experiments; "
        f"print(len(sys.modules), [m for m in {HEAVY!r} if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    n_modules, heavy = out.stdout.strip().split(" ", 1)
    extra = best["import nimc_toolbox"] - best["import control, casadi"]
    print("| what | measured | unit | goal |")
    print("| --- | ---: | --- | --- |")
    for name, value in best.items():
        goal = GOALS.get(name, "")
        print(f"| `{name}` | {value:.3f} | s | {goal} |")
    print(f"| `import nimc_toolbox` − `import control, casadi` | {extra:.3f} | s | ≤ 0.3 s |")
    for name in ("from nimc_toolbox import simulate", "import nimc_toolbox.experiments"):
        used = best[name] - best["import control, casadi"]
        print(f"| `{name}` − `import control, casadi` | {used:.3f} | s | |")
    print(f"| modules after `import nimc_toolbox.experiments` | {n_modules} | | |")
    print(f"| heavy modules loaded | {heavy} | | [] |")


if __name__ == "__main__":
    main()
