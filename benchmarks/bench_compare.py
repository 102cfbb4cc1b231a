"""Wall time of ``nimc compare`` on a plant file (goal: <= 60 s for a 20 s horizon).

Runs the command line as a user would, on the tank of ``examples/compare_own_plants.py``
(all five controllers, nominal and drifted: identification, two tunings, ten runs), and
the same with the NIMC controllers only; prints the Markdown table of
``benchmarks/README.md`` and the machine's load average, which the figure depends on.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from common import print_table

EXAMPLE = Path(__file__).parents[1] / "examples" / "compare_own_plants.py"
ARGS = ["--ts", "2", "--reference", "square:0.8:1.6:10", "--drift", "k=0.9", "--no-progress"]


def wall(extra: list[str]) -> float:
    """Seconds of one ``nimc compare`` process."""
    cmd = [sys.executable, "-m", "nimc_toolbox.cli", "compare", f"{EXAMPLE}:tank", *ARGS, *extra]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> list[tuple[str, float, str, str]]:
    """Measure both variants; returns the table rows."""
    load = os.getloadavg()[0]
    rows = [
        ("nimc compare, tank, 5 controllers x 2 plants, 20 s", wall([]), "s", "<= 60 s"),
        (
            "nimc compare, tank, NIMC only (exact, fuzzy, adaptive)",
            wall(["--controllers", "exact,fuzzy,adaptive"]),
            "s",
            "",
        ),
    ]
    print_table(rows)
    print(f"\nload average before the runs: {load:.2f} (2 cores)")
    return rows


if __name__ == "__main__":
    main()
