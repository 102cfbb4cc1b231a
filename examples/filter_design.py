"""The reference filter from a settling-time spec
==============================================

Design a reference filter from a spec and check it (§3.7, eq 4.2-4.3, Fig. 4.3).

The seed's rule wn = 4/(zeta ts) gives its filter 8.778/(s^2 + 5.33 s + 8.778), which
settles in 1.586 s, not the 1.5 s asked; the default exact rule meets the spec. The
discretised filter (backward Euler, eq 3.31) then runs sample by sample, returning v,
v' and v'' as the NIMC controller needs them.

Run: ``python examples/filter_design.py``
"""

from __future__ import annotations

import numpy as np

from nimc_toolbox.filters import DiscreteFilter, design_filter, filter_report


def main(plot: bool = True) -> dict[str, float]:
    seed = design_filter(1.5, 0.9, rule="dissertation")
    exact = design_filter(1.5, 0.9)
    seed_report = filter_report(seed, 1.5, 0.9)
    exact_report = filter_report(exact, 1.5, 0.9)
    print("seed rule:\n", seed_report, "\n\nexact rule:\n", exact_report, sep="")

    block = DiscreteFilter(exact, dt=0.01)
    out = block.run(np.ones(300))  # (samples, channels, [v, v', v''])
    print(
        f"\nafter 3 s: v = {out[-1, 0, 0]:.5f}, v' = {out[-1, 0, 1]:.2e}, v'' = {out[-1, 0, 2]:.2e}"
    )

    if plot:
        import matplotlib.pyplot as plt

        ax = seed_report.plot()
        exact_report.plot(ax=ax)
        plt.show()
    return {
        "seed_settling": seed_report.settling_time,
        "exact_settling": exact_report.settling_time,
        "v_final": float(out[-1, 0, 0]),
    }


if __name__ == "__main__":
    main()
