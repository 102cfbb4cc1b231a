"""NMPC against NIMC with an input limit
=====================================

NMPC against NIMC on the inverted pendulum of Table 4.2 with an input limit (issue #19).

Every controller is designed on the Table 4.1 model (m = 0.1 kg, M = 1 kg) and runs on
the Table 4.2 plant (m = 1 kg, M = 3 kg: the input has a third of the authority the
model expects) with the cart force limited to 8.1 N. Holding the pole at ±0.2 rad takes
(m + M) g tan 0.2 = 7.95 N on that plant, so the limit leaves 2 % of headroom and bites
on every swing between the two levels of the square reference.

* NMPC with IPOPT and with the real-time iteration (``solver="sqp-rti"``): the limit is
  a bound of the optimisation, so the plan knows it;
* exact-inverse NIMC: the inverse of the model, clipped to the limit;
* adaptive fuzzy NIMC (§3.8), its FBF inverse identified on the model
  (:func:`nimc_toolbox.design.identify`), clipped the same way.

All are judged against the same y_d = F(r) (the plant's reference filter, ts 1.5 s,
zeta 0.9). Run: ``python examples/nmpc_vs_nimc.py``.
"""

from __future__ import annotations

import copy

import numpy as np

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, NMPC, Adaptation, ExactInverse, solver_statistics
from nimc_toolbox.design import identify
from nimc_toolbox.experiments import plant_spec

U_LIMIT = 8.1
"""Cart force limit (N): 2 % above what holding 0.2 rad takes on the Table 4.2 plant."""


def main(plot: bool = True, seconds: float = 8.0, save: str | None = None) -> dict[str, float]:
    """Run the four controllers, print the table, plot (``save``: also write the figure).

    Returns
    -------
    dict
        Per controller: the MSE over the run (``mse_until``: up to a divergence), the
        largest |theta| and, for NMPC, the number of failed solves.
    """
    spec = plant_spec("inverted_pendulum")
    model, plant, F = spec.plant("4.1"), spec.plant("4.2"), spec.filter
    fuzzy = identify(model, F).inverse
    controllers = {
        "NMPC (IPOPT)": NMPC(F, model, u_limit=U_LIMIT),
        "NMPC (SQP-RTI)": NMPC(F, model, u_limit=U_LIMIT, solver="sqp-rti"),
        "exact-inverse NIMC": NIMC(F, ExactInverse(model), u_limit=U_LIMIT),
        "adaptive fuzzy NIMC": NIMC(
            F, copy.deepcopy(fuzzy), adaptation=Adaptation(), u_limit=U_LIMIT
        ),
    }
    print(
        f"inverted pendulum, model Table 4.1, plant Table 4.2, |u| <= {U_LIMIT} N, "
        f"square reference, {seconds:g} s\n"
    )
    print(
        f"{'controller':22s} {'MSE':>9s} {'u_peak':>7s} {'u_tv':>8s} {'chatter':>7s} "
        f"{'saturated':>9s} {'max|theta|':>10s} {'solve med/max (ms)':>19s}"
    )
    out, runs = {}, {}
    for name, c in controllers.items():
        res = simulate(plant, c, "square", 0.01, seconds, "cvodes")
        m = res.metrics()["theta"]
        solve = ""
        if isinstance(c, NMPC):
            st = solver_statistics(res.signals)
            solve = f"{st['solve_time_median'] * 1e3:.2f} / {st['solve_time_max'] * 1e3:.1f}"
            out[f"{name} failures"] = st["failures"]
        status = f"{res.mse[0]:9.3g}" if not res.diverged else f"{'diverged':>9s}"
        print(
            f"{name:22s} {status} {m['u_peak']:7.3g} {m['u_tv']:8.3g} {m['chatter']:7.3f} "
            f"{m['saturated']:9.3f} {np.abs(res.y[:, 0]).max():10.3g} {solve:>19s}"
        )
        out[name] = float(res.mse_until[0])
        out[f"{name} max|theta|"] = float(np.abs(res.y[:, 0]).max())
        runs[name] = res
    if plot:
        import matplotlib.pyplot as plt

        fig, (ax_y, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(9, 6))
        first = next(iter(runs.values()))
        ax_y.plot(first.t, first.y_d[:, 0], "k--", label="y_d = F(r)")
        for name, res in runs.items():
            ax_y.plot(res.t, res.y[:, 0], label=name)
            ax_u.plot(res.t, res.u[:, 0], label=name)
        ax_u.axhline(U_LIMIT, color="grey", lw=0.8)
        ax_u.axhline(-U_LIMIT, color="grey", lw=0.8)
        ax_y.set_ylabel("theta (rad)")
        ax_y.set_ylim(-0.4, 0.4)
        ax_u.set_ylabel("u (N)")
        ax_u.set_xlabel("t (s)")
        ax_y.legend(loc="upper right", fontsize=8)
        ax_y.set_title("inverted pendulum, Table 4.2 plant, Table 4.1 model, |u| <= 8.1 N")
        fig.tight_layout()
        if save:
            fig.savefig(save, dpi=110)
        plt.show()
    return out


if __name__ == "__main__":
    main()
