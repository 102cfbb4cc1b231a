"""export_c: the generated C, compiled by the system compiler, driven from Python by ctypes.

The reference is ``simulate(..., engine="python")``; the C loop runs the same plant with
the same rk stepper in Python, feeding each y_k back to ``<name>_step``. Inputs,
outputs may differ only by round-off, 1e-12 of their size, the recorded signals 1e-11
(numpy sums dot products in another order than the generated straight-line code);
measured: at most 1.5e-12 in u (the saturated PID-FLC, |u| <= 2.7), 6.5e-13 for the
exact NIMC, 2.5e-12 in the y'' feature (|D| <= 5.6).
"""

import ctypes
import math
import re
import shutil
import subprocess

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.codegen import export_c
from nimc_toolbox.controllers import NIMC, PID, Adaptation, ExactInverse
from nimc_toolbox.design import IdentificationRecipe, baseline, identify
from nimc_toolbox.estimation import ExtendedKalman, KalmanDifferentiator, SavitzkyGolay
from nimc_toolbox.exceptions import InvalidParameterError, NotCompilableError, NotInvertibleError
from nimc_toolbox.experiments import plant_spec
from nimc_toolbox.plants import make_stepper, seed_plant
from nimc_toolbox.references import initial_state, square

PLANT = seed_plant("inverted_pendulum")
SPEC = plant_spec("inverted_pendulum")
F = SPEC.filter
DT, T_FINAL = 0.01, 20.0
CC = shutil.which("gcc") or shutil.which("cc")
needs_cc = pytest.mark.skipif(
    CC is None, reason="no C compiler (gcc or cc) on PATH: the exported C cannot be built"
)
FLAGS = [
    "-O2",
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-pedantic",
    "-Werror",
    "-ffp-contract=off",  # no fused multiply-adds: the same rounding as the Python side
]


def build(exported, tmp_path, *sources):
    """Compile the exported source (and any others) into a shared library; load it."""
    lib = tmp_path / f"lib{exported.name}.so"
    files = [str(exported.source), *map(str, sources)]
    done = subprocess.run(
        [CC, *FLAGS, "-fPIC", "-shared", "-o", str(lib), *files, "-lm"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return ctypes.CDLL(str(lib))


class CController:
    """The exported controller through ctypes: init, step, signals, fault messages."""

    def __init__(self, lib, exported):
        self.name, self.q = exported.name, exported.n_outputs
        self.exported = exported
        c = lambda suffix: getattr(lib, f"{self.name}_{suffix}")  # noqa: E731
        c("state_size").restype = ctypes.c_size_t
        c("signals").restype = ctypes.POINTER(ctypes.c_double)
        c("fault_message").restype = ctypes.c_char_p
        self._lib = lib
        self._step, self._init, self._signals = c("step"), c("init"), c("signals")
        self._message = c("fault_message")
        words = -(-c("state_size")() // 8)
        self.state = (ctypes.c_double * words)()  # 8-byte aligned storage for the struct
        self.r = (ctypes.c_double * self.q)()
        self.y = (ctypes.c_double * self.q)()
        self.u = (ctypes.c_double * self.q)()
        self.init()

    def init(self):
        self._init(self.state)

    def reset(self, y0):
        """``<name>_reset``: the state ``reset(dt, y0)`` leaves; returns its code."""
        y = (ctypes.c_double * self.q)(*[float(v) for v in y0])
        return getattr(self._lib, f"{self.name}_reset")(self.state, y)

    def step(self, r, y):
        self.r[:] = [float(v) for v in r]
        self.y[:] = [float(v) for v in y]
        code = self._step(self.state, self.r, self.y, self.u)
        return code, np.array(self.u[:])

    def signals(self):
        n = sum(s.size for s in self.exported.signals)
        row = np.array(self._signals(self.state)[:n])
        return self.exported.signals and {
            k: v[0] for k, v in _unpack(self.exported.signals, row).items()
        }

    def message(self, code):
        return self._message(code).decode()


def _unpack(slots, row):
    out, col = {}, 0
    for s in slots:
        out[s.name] = row[col : col + s.size].reshape((1, *s.shape))
        col += s.size
    return out


def c_run(controller, tmp_path, plant=PLANT, reference="square", reset=False):
    """The Python engine's run, and the same loop with the exported C controller.

    ``reset``: export at rest at y0 = 0, then ``<name>_reset`` the C to the run's y0.
    """
    ref = simulate(plant, controller, reference, DT, T_FINAL, "rk", engine="python")
    exported = export_c(controller, tmp_path, DT, np.zeros_like(ref.y[0]) if reset else ref.y[0])
    c = CController(build(exported, tmp_path), exported)
    if reset:
        assert exported.has_reset
        assert c.reset(ref.y[0]) == 0
    y, u, signals = drive(c, ref, plant)
    return ref, y, u, signals, exported


def drive(c, ref, plant):
    """The closed loop of ``ref`` (its reference and start) with the C controller ``c``."""
    stepper = make_stepper(plant, DT, "rk")
    N, q = ref.r.shape[0] - 1, plant.n_outputs
    y, u = np.zeros((N + 1, q)), np.zeros((N + 1, q))
    y[0] = stepper.reset(initial_state(plant, ref.r[0]))
    signals = []
    for k in range(1, N + 1):
        code, u[k] = c.step(ref.r[k], y[k - 1])
        assert code == 0, c.message(code)
        signals.append(c.signals())
        y[k] = stepper.step(u[k])
    return y, u, signals


def close(actual, desired, rel=1e-12, what=""):
    """Equal to ``rel`` times the larger of 1 and the largest |value| of each column.

    Round-off scales with the size of the numbers summed: the PID-FLC's input is 360
    times the rule base's output, the y'' feature of the robust NIMC comes from terms
    near 1e3 that cancel (signals are held to 1e-11).
    """
    desired = np.asarray(desired, dtype=float).reshape(len(desired), -1)
    actual = np.asarray(actual, dtype=float).reshape(desired.shape)
    scale = np.maximum(1.0, np.abs(desired).max(axis=0))
    worst = (np.abs(actual - desired) / scale).max()
    assert worst <= rel, f"{what}: differs by {worst:.3g} x its scale"


U_REL_PIDFLC = 1e-11
"""The PID-FLC's u against C: Python's one-point Mamdani (mini + centroid) sums by
inclusion-exclusion (``fuzzy/_clipped_sums.py``), equal to C's grid sums to ~1e-15 of the
rule base's output; its u is 360 times that output, through the loop (measured 1.16e-12)."""


def assert_c_matches(ref, y, u, signals, rel_u=1e-12):
    assert not ref.diverged
    close(u, ref.u, rel=rel_u, what="u")
    close(y, ref.y, what="y")
    for key in signals[0]:
        c_values = np.array([s[key] for s in signals])
        py = ref.signals[key]
        if py.dtype == bool:
            np.testing.assert_array_equal(c_values > 0.5, py, err_msg=key)
        else:  # the y'' feature cancels terms near 1e3: 1e-12 of them is 1e-12 of |D|
            close(c_values, py, rel=1e-11, what=key)


@pytest.fixture(scope="module")
def fuzzy_inverse():
    """A small FBF inverse (27 rules), identified on rk runs in about half a second."""
    recipe = IdentificationRecipe.dissertation(n_samples=400, n_mf=3, integrator="rk")
    return identify(PLANT, F, recipe).inverse


CONTROLLERS = {
    "exact": lambda inv: NIMC(F, ExactInverse(PLANT)),
    "exact-limited": lambda inv: NIMC(F, ExactInverse(PLANT), u_limit=3.0, du_limit=60.0),
    "exact-classic": lambda inv: NIMC(F, ExactInverse(PLANT), structure="classic", model=PLANT),
    "fuzzy": lambda inv: NIMC(F, inv),
    "exact-kalman": lambda inv: NIMC(
        F, ExactInverse(PLANT), estimator=KalmanDifferentiator(2, bandwidth_samples=1.0)
    ),
    "exact-savgol": lambda inv: NIMC(F, ExactInverse(PLANT), estimator=SavitzkyGolay(2, 5)),
    "exact-ekf": lambda inv: NIMC(
        F, ExactInverse(PLANT), estimator=ExtendedKalman(PLANT, 1e-3, input_sd=0.05)
    ),
    # noise_sd's settings, the command smoother among them (its sections in the state)
    "exact-noise-sd": lambda inv: NIMC(F, ExactInverse(PLANT), noise_sd=1e-3),
    "pid": lambda inv: baseline("pid", PLANT, SPEC.tuned["pid"], F),
    "pidflc": lambda inv: baseline("pidflc", PLANT, SPEC.tuned["pidflc"], F),
    "pidflc-limited": lambda inv: baseline("pidflc", PLANT, SPEC.tuned["pidflc"], F, u_limit=2.7),
}


@needs_cc
@pytest.mark.parametrize("kind", list(CONTROLLERS))
def test_the_c_controller_gives_the_python_inputs(kind, fuzzy_inverse, tmp_path):
    controller = CONTROLLERS[kind](fuzzy_inverse)
    ref, y, u, signals, _ = c_run(controller, tmp_path)
    assert_c_matches(ref, y, u, signals, U_REL_PIDFLC if "pidflc" in kind else 1e-12)
    if "limited" in kind:
        assert ref.signals["saturated"].any()


@needs_cc
@pytest.mark.parametrize("kind", ["exact", "pidflc"])
def test_a_run_from_rest_off_zero_starts_from_the_exported_state(kind, tmp_path):
    """y0 = 1/17 (17 digits): the filter's rest state and the past outputs are in x0."""
    ref, y, u, signals, exported = c_run(
        CONTROLLERS[kind](None), tmp_path, reference=square(1 / 17, 0.25, 10.0)
    )
    assert np.abs(exported.x0).max() > 0.04
    assert_c_matches(ref, y, u, signals)


@needs_cc
@pytest.mark.parametrize(
    "kind", ["exact", "exact-classic", "fuzzy", "pidflc", "exact-kalman", "exact-savgol"]
)
def test_reset_starts_the_c_controller_at_rest_at_another_y0(kind, fuzzy_inverse, tmp_path):
    """Exported at y0 = 0, reset in C to y0 = 1/17: the run is the Python run from there."""
    ref, y, u, signals, exported = c_run(
        CONTROLLERS[kind](fuzzy_inverse),
        tmp_path,
        reference=square(1 / 17, 0.25, 10.0),
        reset=True,
    )
    # exported at rest at 0 (the PID-FLC's last 4 entries are its gains Ke, Kd, Ku, Ki)
    rest = exported.x0[:-4] if kind == "pidflc" else exported.x0
    assert np.abs(rest).max() == 0.0
    assert_c_matches(ref, y, u, signals)


@needs_cc
def test_reset_of_the_adaptive_c_controller_restores_the_covariance(fuzzy_inverse, tmp_path):
    """After a run RLS has moved theta and Q; reset puts them and the monitor back, so a
    second run from another y0 is the Python run from there."""
    plant = seed_plant("inverted_pendulum", "4.2")
    adaptive = NIMC(F, fuzzy_inverse, adaptation=Adaptation())
    first = simulate(plant, adaptive, "square", DT, 5.0, "rk", engine="python")
    second = simulate(plant, adaptive, square(1 / 17, 0.25, 10.0), DT, 5.0, "rk", engine="python")
    assert first.events() and second.events()
    exported = export_c(adaptive, tmp_path, DT)
    assert exported.has_reset and exported.n_cov == 27 * 27
    c = CController(build(exported, tmp_path), exported)
    assert c.reset(first.y[0]) == 0
    _, u1, _ = drive(c, first, plant)
    close(u1, first.u, what="u, first run")
    assert c.reset(second.y[0]) == 0
    y2, u2, _ = drive(c, second, plant)
    close(u2, second.u, what="u after reset")
    close(y2, second.y, what="y after reset")


@needs_cc
def test_a_non_finite_y0_is_refused_by_reset_and_changes_nothing(tmp_path):
    exported = export_c(NIMC(F, ExactInverse(PLANT)), tmp_path, DT)
    c = CController(build(exported, tmp_path), exported)
    before = np.array(c.state[:])
    assert c.reset([float("nan")]) == -2
    np.testing.assert_array_equal(np.array(c.state[:]), before)
    assert "int nimc_reset(nimc_state* state, const double* y0);" in exported.header.read_text()


@needs_cc
def test_the_check_sees_a_gain_off_by_one_part_in_a_billion(tmp_path):
    """The comparison has teeth: the C of a PID whose Kp is 1e-9 off fails it."""
    good = baseline("pid", PLANT, SPEC.tuned["pid"], F)
    ref = simulate(PLANT, good, "square", DT, T_FINAL, "rk", engine="python")
    off = PID(F, good.kp * (1 + 1e-9), good.ki, good.kd)
    _, y, u, signals, _ = c_run(off, tmp_path)
    with pytest.raises(AssertionError):
        assert_c_matches(ref, y, u, signals)


@needs_cc
def test_each_block_is_its_own_named_c_function(fuzzy_inverse, tmp_path):
    expected = {
        "exact": ["filter_step", "features", "exact_inverse"],
        "fuzzy": ["filter_step", "features", "fuzzy_inverse"],
        "pid": ["filter_step"],
        "pidflc": ["filter_step", "mamdani"],
    }
    for kind, blocks in expected.items():
        exported = export_c(CONTROLLERS[kind](fuzzy_inverse), tmp_path / kind, DT, name=kind)
        text = exported.source.read_text()
        assert exported.blocks == tuple(f"{kind}_{b}" for b in blocks)
        body = text[text.index(f"/* {kind}_casadi:") :]
        for b in blocks:
            assert re.search(rf"^static int {kind}_{b}\(const casadi_real\*\* arg", text, re.M)
            assert re.search(rf"if \({kind}_{b}\(arg1, res1, iw, w, 0\)\) return 1;", body), b
        includes = set(re.findall(r"#include\s+(\S+)", text + exported.header.read_text()))
        assert includes == {"<math.h>", "<stddef.h>", f'"{kind}.h"'}
        lib = build(exported, tmp_path / kind)
        assert hasattr(lib, f"{kind}_step") and hasattr(lib, f"{kind}_init")
        for hidden in ("casadi", "filter_step", "copy", "casadi_n_in"):  # not exported
            assert not hasattr(lib, f"{kind}_{hidden}"), hidden


@needs_cc
def test_two_exported_controllers_link_into_one_library(tmp_path):
    one = export_c(NIMC(F, ExactInverse(PLANT)), tmp_path, DT)
    two = export_c(baseline("pid", PLANT, SPEC.tuned["pid"], F), tmp_path, DT)
    lib = build(one, tmp_path, two.source)
    a, b = CController(lib, one), CController(lib, two)
    assert a.step([0.1], [0.0])[0] == 0 and b.step([0.1], [0.0])[0] == 0


@needs_cc
def test_a_fault_leaves_the_state_and_names_the_cause(tmp_path):
    """Where the feature D[0] is pi/2 the pendulum's input has no authority: code 1."""
    exported = export_c(NIMC(F, ExactInverse(PLANT)), tmp_path, DT)
    c = CController(build(exported, tmp_path), exported)
    fresh = c.step([0.1], [0.0])[1]
    c.init()
    code, _ = c.step([0.1], [0.974864509941898])  # the feature D[0] is pi/2 ...
    python = NIMC(F, ExactInverse(PLANT))
    python.reset(DT, [0.0])
    with pytest.raises(NotInvertibleError, match="singular"):  # ... where Python raises
        python.step([0.1], [0.974864509941898])
    assert code == 1
    assert c.message(1).startswith("NotInvertibleError: ExactInverse(inverted_pendulum")
    assert "at D = <features>" in c.message(1)
    assert c.message(7) == "unknown fault"
    assert c.message(0) == "no fault"  # failed before: "unknown fault"
    code, u = c.step([0.1], [0.0])  # the state is the one init set
    assert code == 0 and u[0] == fresh[0]


@needs_cc
def test_a_non_finite_measurement_or_input_is_a_fault_not_a_saturated_input(tmp_path):
    """With u_limit, fmax(NaN, -U) would be -U: the C checks r, y and u itself."""
    pid = baseline("pid", PLANT, SPEC.tuned["pid"], F, u_limit=2.0)
    exported = export_c(pid, tmp_path, DT)
    c = CController(build(exported, tmp_path), exported)
    fresh = c.step([0.1], [0.0])[1]
    c.init()
    assert c.step([0.1], [math.nan])[0] == -2
    assert c.step([math.inf], [0.0])[0] == -2
    assert c.message(-2) == "r or y is not finite (NaN or infinite)"
    assert c.step([0.1], [0.0]) == (0, pytest.approx(fresh, abs=0))  # the state was kept
    huge = export_c(PID(F, 1e308), tmp_path / "huge", DT)
    c = CController(build(huge, tmp_path / "huge"), huge)
    assert c.step([0.0], [-1e10])[0] == -3  # kp e overflows
    assert c.message(-3) == "the computed input is not finite"


def test_an_adaptive_exact_nimc_is_refused_with_the_reason(tmp_path):
    adaptive = NIMC(F, ExactInverse(PLANT), adaptation=Adaptation())
    with pytest.raises(NotCompilableError, match="cannot be exported to C: the adaptive NIMC"):
        export_c(adaptive, tmp_path, DT)
    assert not list(tmp_path.iterdir())  # nothing written


@needs_cc
def test_the_adaptive_fuzzy_nimc_in_c_adapts_like_python(fuzzy_inverse, tmp_path):
    """§3.8 and RLS in C: the mismatched plant's events happen, u is Python's to 1e-12.

    In output units (the dissertation's thresholds, ``scale=1.0``): the run this tolerance
    was measured on. The relative defaults on this span (0.4), like the same thresholds
    given in output units (4e-4, floor 0.02), learn more often and agree to 8e-8.
    """
    adaptive = NIMC(F, fuzzy_inverse, adaptation=Adaptation(scale=1.0))
    ref, y, u, _, exported = c_run(adaptive, tmp_path, plant=seed_plant("inverted_pendulum", "4.2"))
    assert len(ref.events()) >= 4  # large-error episodes: the RLS acted
    close(u, ref.u, what="u")
    close(y, ref.y, what="y")
    # staged: the 27 x 27 covariance in state.cov, updated in place by the C function
    assert exported.n_cov == 27 * 27 and exported.blocks[-1] == "nimc_rls_update"
    header = exported.header.read_text()
    assert f"NIMC_N_STATES {exported.n_states - 27 * 27} " in header
    assert "NIMC_N_COV 729 " in header


def test_a_step_calling_cvodes_is_refused_with_the_reason(tmp_path):
    classic = NIMC(
        F, ExactInverse(PLANT), structure="classic", model=PLANT, model_integrator="cvodes"
    )
    with pytest.raises(NotCompilableError, match="cannot be exported to C: the step calls"):
        export_c(classic, tmp_path, DT)
    assert not list(tmp_path.iterdir())


def test_the_users_controller_is_not_touched(tmp_path):
    c = baseline("pidflc", PLANT, SPEC.tuned["pidflc"], F)
    assert c.discrete_filter is None
    export_c(c, tmp_path, DT, [0.1])
    assert c.discrete_filter is None  # export_c reset a copy
    res = simulate(PLANT, c, "square", DT, 1.0, "rk", engine="python")
    state, last = c.discrete_filter.state, c.signals()
    export_c(c, tmp_path, DT, [0.1], overwrite=True)
    np.testing.assert_array_equal(c.discrete_filter.state, state)
    assert c.signals() is last
    assert not res.diverged


def test_files_names_and_refusals(tmp_path):
    pid = baseline("pid", PLANT, SPEC.tuned["pid"], F)
    exported = export_c(pid, tmp_path / "out" / "axis1.c", DT)
    assert exported.name == "axis1" and exported.header == tmp_path / "out" / "axis1.h"
    assert "int axis1_step(axis1_state* state" in exported.header.read_text()
    assert exported.x0.shape == (exported.n_states,) and exported.n_outputs == 1
    with pytest.raises(InvalidParameterError, match="exists"):
        export_c(pid, tmp_path / "out" / "axis1.c", DT)
    export_c(pid, tmp_path / "out" / "axis1.c", DT, overwrite=True)
    with pytest.raises(InvalidParameterError, match="name must be a C identifier"):
        export_c(pid, tmp_path, DT, name="1st")
    with pytest.raises(InvalidParameterError, match="C keyword"):
        export_c(pid, tmp_path, DT, name="double")
    with pytest.raises(InvalidParameterError, match=r"y0 must have shape \(1,\)"):
        export_c(pid, tmp_path, DT, [0.0, 0.0])
    with pytest.raises(InvalidParameterError, match="dt must be > 0"):
        export_c(pid, tmp_path, -0.01)
    with pytest.raises(NotCompilableError, match="casadi_step"):
        export_c(object.__new__(_StepOnly), tmp_path, DT)


class _StepOnly:
    """A controller without a symbolic step."""

    q = 1

    def reset(self, dt, y0):
        pass

    def step(self, r, y):
        return np.zeros(1)


STRICT = {
    "gcc": ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"],
    "g++": ["-x", "c++", "-Wall", "-Wextra", "-Werror", "-pedantic"],
}


@needs_cc
@pytest.mark.parametrize("kind", ["exact", "fuzzy", "adaptive", "pid", "pidflc"])
def test_every_export_is_clean_under_strict_c_and_cpp(kind, fuzzy_inverse, tmp_path):
    """Failed before: unused parameters (CasADi's iw, w, mem) broke -Wextra -Werror."""
    make = CONTROLLERS.get(kind) or (lambda inv: NIMC(F, inv, adaptation=Adaptation()))
    exported = export_c(make(fuzzy_inverse), tmp_path, DT)
    for compiler, flags in STRICT.items():
        if shutil.which(compiler) is None:
            continue
        done = subprocess.run(
            [compiler, *flags, "-c", str(exported.source), "-o", str(tmp_path / "x.o")],
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 0, f"{compiler}: {done.stderr[:2000]}"


@needs_cc
def test_the_adaptive_export_keeps_its_state_on_a_refused_measurement(fuzzy_inverse, tmp_path):
    """The header's promise: -2 (r or y not finite) leaves the whole state as it was."""
    exported = export_c(NIMC(F, fuzzy_inverse, adaptation=Adaptation()), tmp_path, DT)
    c = CController(build(exported, tmp_path), exported)
    for k in range(50):
        c.step([0.1], [0.05 * math.sin(k / 5)])
    before = bytes(c.state)
    code, _ = c.step([0.1], [math.nan])
    assert code == -2 and bytes(c.state) == before
    assert "-2, and -1 from the monitor before the RLS step: left as it was" in " ".join(
        exported.header.read_text().split()
    )


def test_the_header_says_the_sampling_period_in_the_plants_time_unit(tmp_path):
    """A plant in hours: FUZZY_DT 0.01 is 36 s, and the header said "(s)" (user trial:
    firmware built from it would sample 3600 times too fast)."""
    hours = export_c(PID(F, 1.0), tmp_path / "h", 0.01, time_unit="h").header.read_text()
    assert "#define PID_DT 0.01 /* sampling period (h = 36 s) */" in hours
    assert "every PID_DT h (the plant's time unit)" in hours and "seconds" not in hours
    other = export_c(PID(F, 1.0), tmp_path / "o", 0.05, time_unit="shift").header.read_text()
    assert "#define PID_DT 0.05 /* sampling period (shift) */" in other
    secs = export_c(PID(F, 1.0), tmp_path / "s", 0.01).header.read_text()
    assert "#define PID_DT 0.01 /* sampling period (s) */" in secs
    assert "every PID_DT seconds" in secs
