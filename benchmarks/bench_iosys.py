"""``to_iosys`` closed loops in python-control against a hand-written ``nlsys`` loop.

The loop of ``examples/controller_iosys.py``: the exact NIMC (Table 4.1 model) on the
inverted pendulum (Table 4.1 plant, where it tracks), ``make_stepper(plant, dt,
"rk").to_iosys()`` and ``NIMC.to_iosys(dt)`` closed by ``control.interconnect`` and run
by ``control.input_output_response`` over 20 s (2000 samples). Beside it the same loop
written by hand as one discrete ``control.nlsys`` whose update calls the controller's
and the plant's CasADi step functions directly (what a user who knows CasADi writes),
and ``simulate`` itself. Every loop's output must equal ``simulate``'s to 1e-9 and the
run's verdict must be tracking before a time is reported.

Run: ``PYTHONPATH=$PWD python benchmarks/bench_iosys.py`` (Markdown table).
"""

from __future__ import annotations

import time

import control as ct
import numpy as np
from common import check_tracking, print_table

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import make_stepper, seed_plant

DT = 0.01
T_FINAL = 20.0


def main() -> list[tuple[str, float, str, str]]:
    plant = seed_plant("inverted_pendulum")
    nimc = NIMC(design_filter(1.5, 0.9), ExactInverse(plant))
    t0 = time.perf_counter()
    ref = simulate(plant, nimc, "square", DT, T_FINAL, "rk", engine="python")
    sim = time.perf_counter() - t0
    check_tracking(ref, "simulate")
    n = len(ref.t) - 1
    T, U = ref.t[:-1], ref.r[1:, 0]

    stepper = make_stepper(plant, DT, "rk")
    stepper.reset(np.r_[ref.y[0], 0.0])
    sampled = stepper.to_iosys()
    controller = nimc.to_iosys(DT, ref.y[0], outputs=plant.outputs, inputs=plant.inputs)
    loop = ct.interconnect(
        [sampled, controller], inplist=["r_theta"], outlist=["theta", "u"], name="loop"
    )
    X0 = [stepper.internal_state, controller.initial_state]
    t0 = time.perf_counter()
    out = ct.input_output_response(loop, T, U, X0=X0)
    iosys = time.perf_counter() - t0
    gap = float(np.max(np.abs(out.outputs[0] - ref.y[:-1, 0])))
    if gap > 1e-9:
        raise RuntimeError(f"the to_iosys loop left simulate's outputs: {gap:.3g}")

    c = NIMC(design_filter(1.5, 0.9), ExactInverse(plant))
    c.reset(DT, ref.y[0])
    f = c.casadi_step().function.expand()
    g = stepper.step_function
    p = plant.p
    ns = stepper.internal_state.size

    def upd(t, x, r, params):  # x = (plant state, controller state)
        xp, xc = x[:ns], x[ns:]
        xc_next, u, _, _ = f(xc, r, xp[:1])
        return np.concatenate([np.asarray(g(xp, u, p)).ravel(), np.asarray(xc_next).ravel()])

    def outp(t, x, r, params):
        return x[:1]

    hand = ct.nlsys(upd, outp, inputs=1, outputs=1, states=ns + f.size1_in(0), dt=DT)
    t0 = time.perf_counter()
    out_h = ct.input_output_response(hand, T, U, X0=np.concatenate([X0[0], X0[1]]))
    written = time.perf_counter() - t0
    gap_h = float(np.max(np.abs(out_h.outputs - ref.y[:-1, 0])))
    if gap_h > 1e-9:
        raise RuntimeError(f"the hand-written loop left simulate's outputs: {gap_h:.3g}")
    return [
        ("to_iosys loop (interconnect), per step", iosys / n * 1e6, "µs", ""),
        ("hand-written nlsys loop (CasADi steps), per step", written / n * 1e6, "µs", ""),
        ("to_iosys / hand-written", iosys / written, "×", "≤ 1"),
        ("simulate(engine='python'), per step", sim / n * 1e6, "µs", ""),
        ("max |y_iosys - y_simulate|", gap, "rad", "≤ 1e-9"),
    ]


if __name__ == "__main__":
    print_table(main())
