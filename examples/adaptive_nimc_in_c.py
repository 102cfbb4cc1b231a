"""The adaptive fuzzy NIMC as C, in closed loop
==============================================

Export the adaptive fuzzy NIMC (§3.8's strategy with RLS on a 125-rule FBF inverse) to
C with ``export_c``, compile it with the system C compiler, and run it sample by sample
through ``ctypes`` against the Table 4.3 inverted pendulum, the plant where the fixed
fuzzy NIMC falls over. The C controller is what a controller board would run: a state
struct, ``nimc_init`` and ``nimc_step(state, r_k, y_{k-1}, u)``; its RLS update works
in place on the covariance (``nimc_rls_update``). Beside it, the same run on the
toolbox's Python path: the inputs agree to round-off and the events are the same.

Without a C compiler on PATH the example draws the Python run alone and says so.

Run: ``python examples/adaptive_nimc_in_c.py``
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from nimc_toolbox import simulate
from nimc_toolbox.codegen import export_c
from nimc_toolbox.controllers import NIMC, Adaptation
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import make_stepper, seed_plant
from nimc_toolbox.references import initial_state


def c_controller(controller, dt: float, y0: np.ndarray, folder: Path):
    """Export, compile and load the controller; return a step function and the library."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return None
    exported = export_c(controller, folder, dt, y0, name="nimc")
    lib_path = folder / "libnimc.so"
    subprocess.run(
        [cc, "-O2", "-fPIC", "-shared", "-o", str(lib_path), str(exported.source), "-lm"],
        check=True,
    )
    lib = ctypes.CDLL(str(lib_path))
    lib.nimc_state_size.restype = ctypes.c_size_t
    lib.nimc_fault_message.restype = ctypes.c_char_p
    state = (ctypes.c_double * (-(-lib.nimc_state_size() // 8)))()  # 8-byte aligned
    lib.nimc_init(state)
    q = exported.n_outputs
    r_c, y_c, u_c = (ctypes.c_double * q)(), (ctypes.c_double * q)(), (ctypes.c_double * q)()

    def step(r: np.ndarray, y: np.ndarray) -> np.ndarray:
        r_c[:], y_c[:] = r.tolist(), y.tolist()
        code = lib.nimc_step(state, r_c, y_c, u_c)
        if code != 0:
            raise RuntimeError(lib.nimc_fault_message(code).decode())
        return np.array(u_c[:])

    return step, exported


def main(plot: bool = True, t_final: float = 20.0) -> dict[str, float]:
    dt = 0.01
    F = design_filter(1.5, 0.9)
    model = seed_plant("inverted_pendulum")  # Table 4.1: what the inverse is learnt on
    plant = seed_plant("inverted_pendulum", "4.3")  # the mismatched plant it runs on
    inverse = identify(model, F, IdentificationRecipe(integrator="rk")).inverse

    def make() -> NIMC:
        return NIMC(F, inverse, adaptation=Adaptation())

    ref = simulate(plant, make(), "square", dt, t_final, "rk", engine="python")
    out: dict[str, float] = {"events": float(len(ref.events()))}
    u_c = y_c = None
    with tempfile.TemporaryDirectory() as tmp:
        built = c_controller(make(), dt, ref.y[0], Path(tmp))
        if built is None:
            print("no C compiler (gcc or cc) on PATH: the Python run only")
        else:
            step, exported = built
            print(f"exported {exported.source.name}: blocks {', '.join(exported.blocks)}")
            stepper = make_stepper(plant, dt, "rk")
            N = ref.t.size - 1
            y_c, u_c = np.zeros((N + 1, 1)), np.zeros((N + 1, 1))
            y_c[0] = stepper.reset(initial_state(plant, ref.r[0]))
            t0 = time.perf_counter()
            for k in range(1, N + 1):
                u_c[k] = step(ref.r[k], y_c[k - 1])  # r_k with y_{k-1}
                y_c[k] = stepper.step(u_c[k])
            seconds = time.perf_counter() - t0
            du = float(np.abs(u_c[1:] - ref.u[1:]).max())
            dy = float(np.abs(y_c - ref.y).max())
            out.update(max_du=du, max_dy=dy)
            print(
                f"C controller vs Python path over {t_final:g} s: max |du| = {du:.2e} N, "
                f"max |dy| = {dy:.2e} rad ({seconds / N * 1e6:.0f} µs a sample with the "
                "ctypes call and the Python plant step)"
            )
    print(f"events of the Python run: {ref.events()[:4]} ...")
    if plot:
        import matplotlib.pyplot as plt

        fig, (ax1, ax2, ax3) = plt.subplots(3, 1, sharex=True, figsize=(7, 7))
        ax1.plot(ref.t, ref.y_d[:, 0], "k:", label="y_d = F(r)")
        ax1.plot(ref.t, ref.y[:, 0], lw=2.5, alpha=0.5, label="Python path")
        ax2.plot(ref.t[1:], ref.u[1:, 0], lw=2.5, alpha=0.5, label="Python path")
        if u_c is not None:
            ax1.plot(ref.t, y_c[:, 0], "--", label="C controller")
            ax2.plot(ref.t[1:], u_c[1:, 0], "--", label="C controller")
            ax3.semilogy(ref.t[1:], np.abs(u_c[1:, 0] - ref.u[1:, 0]) + 1e-18)
            ax3.set_ylabel("|u_C - u_Python| (N)")
        else:
            ax3.text(
                0.5, 0.5, "no C compiler: Python run only", ha="center", transform=ax3.transAxes
            )
        for t, kind in ref.events():
            if kind == "large_error":
                ax1.axvline(t, color="0.85", lw=0.8, zorder=0)
        ax1.set_ylabel("theta (rad)")
        ax1.legend(loc="upper right")
        ax2.set_ylabel("u (N)")
        ax2.legend(loc="upper right")
        ax3.set_xlabel("t (s)")
        fig.suptitle("Adaptive fuzzy NIMC exported to C, Table 4.3 inverted pendulum")
        plt.show()
    return out


if __name__ == "__main__":
    main()
