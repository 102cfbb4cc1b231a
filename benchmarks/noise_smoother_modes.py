"""The command smoother's two modes, side by side: ``smooth_command="command"`` and ``"feedback"``.

The fixed NIMCs (exact and fuzzy) with ``noise_sd`` on every case and sensor of
``benchmarks/noise_goals.py`` (same plants, inverses, seed 1), once with each mode; one
markdown row per case, controller and sensor: MSE / u peak / chatter for each mode.

Run: ``PYTHONPATH=. python benchmarks/noise_smoother_modes.py [case,case,...]`` (all cases
by default; a few minutes).
"""

from __future__ import annotations

import copy
import math
import sys
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import noise_goals as ng

from nimc_toolbox.controllers import NIMC, ExactInverse

MODES = ("command", "feedback")


def row(case: dict, kind: str, sd: float, quant: float | None, sigma: float) -> list[str]:
    """MSE / u peak / chatter of the fixed NIMC ``kind`` under each of :data:`MODES`."""
    out = []
    for mode in MODES:
        inv = ExactInverse(case["design"]) if kind == "exact" else copy.deepcopy(case["inverse"])
        c = NIMC(
            case["filter"],
            inv,
            noise_sd=sigma,
            u_limit=case.get("u_limit"),
            smooth_command=mode,
        )
        m = ng.run_controller(case, c, sd, quant)  # noise_goals' seeded run and metrics
        out.append(f"{m['mse']:.3g} / {m['u_peak']:.3g} / {m['chatter']:.2f}")
    return out


def main(names: list[str]) -> None:
    print("| case | controller | sensor | " + " | ".join(f"`{m}`" for m in MODES) + " |")
    print("| --- | --- | --- | --- | --- |")
    for name in names:
        case = ng.CASES[name]()
        big = max(s for _, s, _ in case["sensors"])
        for kind in ("exact", "fuzzy"):
            for label, sd, quant in case["sensors"]:
                sigma = sd if sd else (quant / math.sqrt(12.0) if quant else big)
                cells = row(case, kind, sd, quant, sigma)
                print(f"| {name} | {kind} | {label} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    warnings.simplefilter("ignore")
    main(sys.argv[1].split(",") if len(sys.argv) > 1 else list(ng.CASES))
