"""The filter's matrices and fastest pole written out equal python-control's, bit for bit."""

from __future__ import annotations

import control
import numpy as np
import pytest

from nimc_toolbox.filters import DiscreteFilter, design_filter
from nimc_toolbox.filters._discrete_closed import discretise, fastest_pole, poly_roots


def _filters() -> list[control.TransferFunction]:
    rng = np.random.default_rng(7)
    out = [design_filter(ts, z) for ts in rng.uniform(0.01, 100.0, 25) for z in (0.6, 0.9, 1.0)]
    out += [design_filter(ts, order=1) for ts in rng.uniform(1e-3, 1e3, 25)]
    out += [design_filter(ts, 0.8, order=o) for ts in rng.uniform(0.1, 10.0, 8) for o in (3, 4)]
    out.append(control.tf([4.0], [2.0, 3.0, 4.0]))  # not monic
    return out


def _phase(f: control.TransferFunction) -> tuple[np.ndarray, np.ndarray]:
    den = np.asarray(f.den[0][0], dtype=float)
    b0 = float(np.squeeze(f.num[0][0])) / den[0]
    den = den / den[0]
    n = den.size - 1
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -den[1:][::-1]
    B = np.zeros((n, 1))
    B[-1, 0] = b0
    return A, B


@pytest.mark.parametrize("method", ["backward_diff", "tustin", "zoh"])
def test_matrices_are_python_controls_c2d(method):
    for f in _filters():
        A, B = _phase(f)
        dt = 0.05 / fastest_pole(f.den[0][0])
        want = control.c2d(control.ss(A, B, np.eye(A.shape[0])[:1], 0), dt, method=method)
        ad, bd = discretise(A, B, dt, method)
        np.testing.assert_array_equal(ad, want.A)
        np.testing.assert_array_equal(bd, want.B)
        filt = DiscreteFilter(f, dt, method)  # what the filter itself holds
        np.testing.assert_array_equal(filt._ad, want.A)
        np.testing.assert_array_equal(filt._bd, want.B)


def test_fastest_pole_is_control_poles_value():
    for f in _filters():
        assert fastest_pole(f.den[0][0]) == float(np.max(np.abs(control.poles(f))))


def test_first_order_roots_are_numpys():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        lead = rng.uniform(0.1, 10.0) * rng.choice([-1, 1])
        p = np.array([lead, rng.normal() * 10.0 ** rng.uniform(-6, 6)])
        np.testing.assert_array_equal(poly_roots(p), np.roots(p))
    for p in ([1.0, 2.0, 3.0], [2.0, 0.0], [1.0, -3.0, 0.0, 2.0]):
        np.testing.assert_array_equal(poly_roots(np.array(p)), np.roots(p))
