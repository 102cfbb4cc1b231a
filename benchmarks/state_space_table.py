"""Measured table of the state-space docs page (issue 31): run with
``PYTHONPATH=. python benchmarks/state_space_table.py`` (a few minutes, mostly the NMPC).

The van de Vusse reactor (time in hours, c_B in mol/L): exact-inverse NIMC on the
internal model's state and the NMPC on both branches; the pendulum and Van der Pol as
state-space models against their input-output form (same controller, same numbers).
MSE is normalised by the square of the operating range's width.
"""

import time

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, NMPC, Adaptation, ExactInverse
from nimc_toolbox.design import identify_state
from nimc_toolbox.exceptions import NonMinimumPhaseError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import as_state_space, pendulum, van_de_vusse, van_der_pol
from nimc_toolbox.references import square


def row(name, plant, controller, ref, dt, t_final, integrator="cvodes"):
    t0 = time.perf_counter()
    res = simulate(plant, controller, ref, dt=dt, t_final=t_final, integrator=integrator)
    ((lo, hi),) = plant.operating_range
    m = res.metrics()[plant.outputs[0]]
    print(
        f"| {name} | {res.mse[0]:.3g} | {res.mse[0] / (hi - lo) ** 2:.3g} | "
        f"{m.get('u_peak', float('nan')):.4g} | {res.diverged} | {time.perf_counter() - t0:.1f} |",
        flush=True,
    )
    return res


ts = 0.02  # h: the filter's settling time, 72 s
dt = ts / 100
print("| run | MSE | MSE / width^2 | u_peak | diverged | wall s |")
print("| --- | --- | --- | --- | --- | --- |")
high = van_de_vusse("high")
F = design_filter(ts, order=1)
ref = square(0.85, 1.15, 0.1)
row(
    "vdV high, exact NIMC (classic, model state)",
    high,
    NIMC(F, ExactInverse(high), structure="classic", model=high),
    ref,
    dt,
    0.4,
)
mismatch = high.with_parameters(k1=55.0, k2=90.0)
row(
    "vdV high, k1 +10 %, k2 -10 %: exact NIMC",
    mismatch,
    NIMC(F, ExactInverse(high), structure="classic", model=high),
    ref,
    dt,
    0.4,
)
ident = identify_state(high, F, dt=dt, n_samples=2000, sigma=3.0)
print(f"identified: fit rms {ident.fit_rms[0]:.3g} /h ({ident.relative_rms[0]:.2%} of the input)")
row(
    "vdV high, fuzzy NIMC (classic, model state)",
    high,
    NIMC(F, ident.inverse, structure="classic", model=high),
    ref,
    dt,
    0.4,
)
row(
    "vdV high, adaptive fuzzy NIMC",
    high,
    NIMC(F, ident.inverse, structure="classic", model=high, adaptation=Adaptation()),
    ref,
    dt,
    0.4,
)
row(
    "vdV high, k1 +10 %, k2 -10 %: fuzzy NIMC",
    mismatch,
    NIMC(F, ident.inverse, structure="classic", model=high),
    ref,
    dt,
    0.4,
)
row(
    "vdV high, k1 +10 %, k2 -10 %: adaptive fuzzy NIMC",
    mismatch,
    NIMC(F, ident.inverse, structure="classic", model=high, adaptation=Adaptation()),
    ref,
    dt,
    0.4,
)
row("vdV high, NMPC", high, NMPC(F, high), ref, dt, 0.4)
row("vdV high, k1 +10 %, k2 -10 %: NMPC", mismatch, NMPC(F, high), ref, dt, 0.4)
low = van_de_vusse("low")
try:
    ExactInverse(low)
except NonMinimumPhaseError as exc:
    print("refused:", str(exc)[:160], "...")
row("vdV low (non-minimum phase), NMPC", low, NMPC(F, low), square(0.75, 0.95, 0.1), dt, 0.4)
for factory in (pendulum, van_der_pol):
    io = factory()
    ss = as_state_space(io)
    F2 = design_filter(1.5, 0.9, rule="dissertation")
    # each integrator with the formulation it pairs with (cvodes: robust; the dissertation's
    # backward differences: eq 3.26)
    for integ, form in (("cvodes", "robust"), ("backward_difference", "dissertation")):
        a = simulate(
            io,
            NIMC(F2, ExactInverse(io), formulation=form),
            "square",
            dt=0.01,
            t_final=20.0,
            integrator=integ,
        )
        b = simulate(
            ss,
            NIMC(F2, ExactInverse(io), formulation=form),
            "square",
            dt=0.01,
            t_final=20.0,
            integrator=integ,
        )
        print(
            f"{io.name} {integ} {form}: io plant MSE {a.mse[0]:.6g}, as state space "
            f"{b.mse[0]:.6g} (max|dy| {abs(a.y - b.y).max():.2g})",
            flush=True,
        )
    c = simulate(
        ss,
        NIMC(F2, ExactInverse(ss), structure="classic", model=ss),
        "square",
        dt=0.01,
        t_final=20.0,
    )
    print(f"{io.name}: state inverse on the model (classic, cvodes) MSE {c.mse[0]:.3g}")
