"""Identification from logged data: the log's checks, derivatives, order, fit, excitation."""

from __future__ import annotations

import numpy as np
import pytest

from nimc_toolbox.controllers import NIMC
from nimc_toolbox.design import (
    IdentificationData,
    IdentificationResult,
    excitation,
    identify_from_data,
    select_order,
    smooth_derivatives,
)
from nimc_toolbox.exceptions import DataQualityError, InvalidParameterError, MissingDependencyError
from nimc_toolbox.filters import design_filter


def _log(n: int = 400, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    t = np.arange(n) * dt
    u = np.repeat(rng.uniform(-1, 1, n // 20 + 1), 20)[:n]
    y = np.cumsum(u) * dt + 1e-3 * rng.standard_normal(n)
    return t, u, y


# ---------------------------------------------------------------- the log's checks
def test_uneven_sampling_is_refused_with_where():
    t, u, y = _log()
    t = t.copy()
    t[100:] += 0.004  # one interval 1.4 dt
    with pytest.raises(DataQualityError, match=r"not evenly sampled.*samples 99 and 100") as e:
        IdentificationData(t, u, y)
    assert e.value.problem == "gap"
    t2, *_ = _log()
    t2 = t2.copy()
    t2[100] -= 0.003
    with pytest.raises(DataQualityError) as e2:
        IdentificationData(t2, u, y)
    assert e2.value.problem == "uneven_sampling"


def test_nan_is_refused_naming_signal_and_sample():
    t, u, y = _log()
    y = y.copy()
    y[37] = np.nan
    with pytest.raises(DataQualityError, match=r"y\[:, 0\] is not finite at sample 37") as e:
        IdentificationData(t, u, y)
    assert e.value.problem == "non_finite"
    # a named log names the column, as the user's file does
    with pytest.raises(DataQualityError, match=r"column 'w' in log.csv is not finite at sample 37"):
        IdentificationData(t, u, y, input_names=("V",), output_names=("w",), source="log.csv")


def test_constant_input_is_refused():
    t, _, y = _log()
    with pytest.raises(DataQualityError, match="'u0' does not move") as e:
        IdentificationData(t, np.full(t.size, 0.3), y).check()
    assert e.value.problem == "no_excitation"
    one_step = np.where(t > 1.0, 1.0, 0.0)
    with pytest.raises(DataQualityError, match="crosses its mean only 1 times"):
        IdentificationData(t, one_step, y).check()


def test_saturated_input_is_refused():
    t, u, y = _log()
    u = np.clip(u * 5, -1, 1)
    with pytest.raises(DataQualityError, match="sits on its limits") as e:
        IdentificationData(t, u, y, input_range=[(-1, 1)]).check()
    assert e.value.problem == "saturation"


def test_csv_round_trip_and_user_arrays_untouched(tmp_path):
    _, u, y = _log()
    u0 = u.copy()
    d = IdentificationData.from_arrays(u, y, dt=0.01, input_names=("q",), output_names=("h",))
    assert np.array_equal(u, u0)
    path = d.to_csv(tmp_path / "log.csv")
    back = IdentificationData.from_csv(path, inputs=("q",), outputs=("h",))
    np.testing.assert_array_equal(back.y, d.y)
    assert back.dt == pytest.approx(0.01)


def test_parquet_without_pandas_names_the_extra(tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def fake(name, *a, **k):
        if name == "pyarrow":
            raise ImportError("no pyarrow", name="pyarrow")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(MissingDependencyError, match=r"nimc_toolbox\[sweep\]"):
        IdentificationData.from_parquet(tmp_path / "log.parquet")


def test_parquet_round_trip(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    t, u, y = _log()
    pd.DataFrame({"t": t, "u": u, "y": y}).to_parquet(tmp_path / "log.parquet")
    d = IdentificationData.from_parquet(tmp_path / "log.parquet")
    np.testing.assert_allclose(d.u[:, 0], u)


# ---------------------------------------------------------------- derivatives
def test_derivatives_of_a_noisy_sine_within_their_bound():
    dt, w0, sd = 0.01, 2.0, 0.01
    t = np.arange(3001) * dt
    y = np.sin(w0 * t) + sd * np.random.default_rng(3).standard_normal(t.size)
    s = smooth_derivatives(y, dt, 3)
    assert s.noise_sd[0] == pytest.approx(sd, rel=0.1)
    tm = (np.arange(1, t.size) - 0.5) * dt  # mid-interval
    true = np.stack(
        [
            np.sin(w0 * tm),
            w0 * np.cos(w0 * tm),
            -(w0**2) * np.sin(w0 * tm),
            -(w0**3) * np.cos(w0 * tm),
        ],
        axis=1,
    )
    err = s.levels[s.valid, :, 0] - true[s.valid]
    bias = s.bias_bound(dt, w0 ** (s.degree + 1))
    rms = np.sqrt(np.mean(err**2, axis=0))
    # the rms error of each level within its noise sd (x1.5) plus its bias bound
    assert np.all(rms <= 1.5 * s.error_sd[:, 0] + bias)
    assert np.all(np.abs(err).max(axis=0) <= 5 * s.error_sd[:, 0] + bias)
    assert rms[3] < 0.1 * w0**3  # and it is a useful estimate


# ---------------------------------------------------------------- order
def test_order_of_a_known_synthetic_system_is_recovered():
    rng = np.random.default_rng(1)
    N = 1200
    # smooth random signals as y, y', y'', and y''' that u does not depend on
    base = np.cumsum(rng.standard_normal((N, 4)), axis=0)
    base -= base.mean(axis=0)
    L = base / base.std(axis=0)
    u = L[:, 2] + 0.5 * np.tanh(L[:, 0]) * L[:, 1] + 0.3 * L[:, 1]
    feats = {m: L[:, None, : m + 1] for m in (1, 2, 3)}
    sel = select_order(feats, u, block=20)
    assert sel.order == 2
    assert sel.cv_order == 2
    assert sel.validation_rms[1] < 0.5 * sel.validation_rms[0]


# ---------------------------------------------------------------- fit
def _first_order_log(n: int = 2000, noise: float = 0.0):
    """y' = -y + u (1 + 0.3 tanh u) at dt 0.05, a rate-limited APRBS in [-1, 1]."""
    dt = 0.05
    ex = excitation([(-1.0, 1.0)], dt=dt, settling_time=4.0, order=1, n_samples=n, seed=2,
                    rate_limit=2.0 / 0.8)  # fmt: skip
    u = ex.signal[:, 0]
    y = np.zeros(n)
    for k in range(1, n):  # exact ZOH on the linear part, input gain nonlinear
        g = u[k] * (1 + 0.3 * np.tanh(u[k]))
        y[k] = y[k - 1] * np.exp(-dt) + (1 - np.exp(-dt)) * g
    y = y + noise * np.random.default_rng(5).standard_normal(n)
    return IdentificationData(ex.t, ex.signal, y)


def test_identify_from_data_gives_an_inverse_nimc_takes():
    data = _first_order_log()
    res = identify_from_data(data, design_filter(1.0, order=1), order=1, n_mf=4)
    assert isinstance(res, IdentificationResult)
    assert res.selection is None and res.order == 1
    # this open-loop log's y' spans +-1, the filter asks +-11: the grid spread that far
    # fits the log more coarsely (0.12) than the data's own range without a ridge
    assert res.validation_rms[0] < 0.15
    plain = identify_from_data(
        data, design_filter(1.0, order=1), order=1, n_mf=4, reach=None, ridge=None
    )
    assert plain.validation_rms[0] < 0.05
    assert 0 < res.coverage[0].covered <= 1
    # the inverse at rest: u with u (1 + 0.3 tanh u) = y, at y = 0.5
    u_true = 0.5 / (1 + 0.3 * np.tanh(0.4))
    from scipy.optimize import brentq

    u_true = brentq(lambda v: v * (1 + 0.3 * np.tanh(v)) - 0.5, -2, 2)
    pred = res.inverse.models[0].predict(np.array([[0.5, 0.0]]))[0]
    assert pred == pytest.approx(u_true, abs=0.05)
    NIMC(design_filter(1.0, order=1), res.inverse)  # accepted as is
    # the span adaptation's relative thresholds use: the log's output range (no region)
    assert res.inverse.operating_range == res.region
    assert res.region[0] == (float(data.y.min()), float(data.y.max()))
    ranged = identify_from_data(
        data, design_filter(1.0, order=1), order=1, n_mf=4, region=[(-0.5, 0.7)]
    )
    assert ranged.inverse.operating_range == ((-0.5, 0.7),)
    # the log's input range is the adaptive strategy's input guard (none given: none)
    assert res.inverse.input_range is None
    import dataclasses

    bounded = dataclasses.replace(data, input_range=((-1.5, 1.5),))
    res2 = identify_from_data(bounded, design_filter(1.0, order=1), order=1, n_mf=4)
    assert res2.inverse.input_range == ((-1.5, 1.5),)


def test_a_log_of_input_jumps_only_is_refused_with_the_reason():
    t, _, y = _log(n=600)
    u = np.random.default_rng(7).uniform(-1, 1, t.size)  # a jump at every sample
    data = IdentificationData(t, u, y)
    with pytest.raises(DataQualityError, match=r"only 0 of 599 intervals are usable") as e:
        identify_from_data(data, design_filter(1.0, order=1), order=1)
    assert e.value.problem == "unsupported"


@pytest.mark.slow
def test_a_log_too_poor_for_the_model_is_refused_with_the_reason():
    data = _first_order_log(n=1000)
    with pytest.raises(DataQualityError, match=r"cannot support") as e:
        identify_from_data(data, design_filter(1.0, 0.9, order=4), order=4, n_mf=5)
    assert e.value.problem == "unsupported"


# ---------------------------------------------------------------- excitation
def test_excitation_within_range_and_rate_limit(tmp_path):
    ex = excitation([(0.5, 3.0)], dt=0.1, settling_time=5.0, order=2, rate_limit=0.4, seed=4)
    s = ex.signal[:, 0]
    assert s.min() >= 0.5 and s.max() <= 3.0
    assert np.abs(np.diff(s)).max() <= 0.4 * 0.1 + 1e-12
    assert len(s) >= 6 * 5**3  # six samples per rule of an order-2 model
    back = np.loadtxt(ex.to_csv(tmp_path / "u.csv"), delimiter=",", skiprows=1)
    np.testing.assert_array_equal(back[:, 1], s)


def test_a_reference_excitations_dither_is_in_input_units():
    # the reference lives in the output's range (near 1e3), the dither is added to the
    # controller's output (an input in [0, 0.02]): its sd is a share of the input's span
    ex = excitation(
        [(900.0, 1100.0)], dt=1.0, settling_time=60.0, order=1, kind="reference",
        dither=0.1, input_range=[(0.0, 0.02)], n_samples=4000, seed=3,
    )  # fmt: skip
    assert ex.signal.min() >= 900.0 and ex.signal.max() <= 1100.0
    assert abs(ex.dither.std() - 0.1 * 0.02) < 0.1 * 0.002  # 4000 draws: within 10 %
    with pytest.raises(InvalidParameterError, match="input_range"):
        excitation([(900.0, 1100.0)], dt=1.0, settling_time=60.0, kind="reference")
    none = excitation([(900.0, 1100.0)], dt=1.0, settling_time=60.0, kind="reference", dither=0)
    assert none.dither is None


def test_from_arrays_with_dt_names_u_and_y_when_their_lengths_differ():
    """With dt the times come from u: "y has 90 samples, t has 100" named a t never given."""
    from nimc_toolbox.design import IdentificationData
    from nimc_toolbox.exceptions import ShapeError

    with pytest.raises(ShapeError, match=r"^u has 100 samples and y has 90: give one row per"):
        IdentificationData.from_arrays(np.ones(100), np.ones(90), dt=0.01)
    with pytest.raises(ShapeError, match=r"^y has 90 samples, t has 100$"):  # t given: t's words
        IdentificationData.from_arrays(np.ones(100), np.ones(90), t=np.arange(100.0))


def test_an_order_too_high_for_a_rule_base_is_named_as_the_order():
    """`--order 7` failed with a message about n_mf and max_rules only (trial 11)."""
    data = _first_order_log(600)
    with pytest.raises(
        InvalidParameterError,
        match=r"^order=7: the inverse's inputs are y and "
        r"its 7 derivatives \(8 inputs\).*max_rules.*give a lower order",
    ):
        identify_from_data(data, design_filter(1.0, 0.9, order=7), order=7)
