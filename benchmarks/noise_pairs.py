"""The adaptive NIMC's learning pairs under noise: the window (eq 3.26 / Savitzky–Golay) or
the state-variable filter (``Adaptation(pairs="filter")``, issue 26 item 3).

The cases and sensors of ``benchmarks/noise_goals.py`` (Tables 4.2/4.3 designed on 4.1;
the tank, si_small and the micro-stage on their drifted plants), the adaptive fuzzy NIMC
(``Adaptation()``, §3.8) in two loops:

* **noise_sd**: ``NIMC(..., noise_sd=σ)`` (Kalman differentiator, slower inner loop,
  smoother, supervised strategy with dead zones; on the clean sensor the largest level's
  settings), as the ``noise_sd`` rows of ``noise_goals.py``;
* **literal**: no ``noise_sd`` (finite differences, λΔt from the noise-free rule), the
  loop ``nimc reproduce`` runs, through the same sensors.

Each with ``pairs="window"`` (the default) and ``pairs="filter"`` (w by
``pair_filter_rule``: from σ under ``noise_sd``, 10 filter speeds in the literal loop).
MSE against the true output (over span² on the own plants), u peak, chatter; seed 1.

Run: ``PYTHONPATH=. python benchmarks/noise_pairs.py [case ...]`` (about 3
minutes for all); prints a markdown table.
"""

from __future__ import annotations

import copy
import math
import sys
import warnings
from pathlib import Path

from nimc_toolbox.controllers import NIMC, Adaptation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from noise_goals import CASES, run_controller


def run(case: dict, loop: str, pairs: str, sd: float, quant: float | None) -> str:
    top = max(s for _, s, _ in case["sensors"])
    sigma = sd if sd else (quant / math.sqrt(12.0) if quant else top)
    knob = sigma if loop == "noise_sd" else None
    c = NIMC(
        case["filter"],
        copy.deepcopy(case["inverse"]),
        adaptation=Adaptation(pairs=pairs),
        noise_sd=knob,
    )
    r = run_controller(case, c, sd, quant)
    return f"{r['mse']:.3g} / {r['u_peak']:.3g} / {r['chatter']:.2f}"


def main(names: tuple[str, ...]) -> None:
    print("| case | sensor | loop | window pairs | filter pairs |")
    print("| --- | --- | --- | --- | --- |")
    for name in names:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            case = CASES[name]()
            for loop in ("noise_sd", "literal"):
                for label, sd, quant in case["sensors"]:
                    cells = [run(case, loop, p, sd, quant) for p in ("window", "filter")]
                    print(f"| {name} | {label} | {loop} | {cells[0]} | {cells[1]} |", flush=True)


if __name__ == "__main__":
    main(tuple(sys.argv[1:]) or tuple(CASES))
