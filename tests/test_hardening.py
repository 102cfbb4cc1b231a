"""Issue 27's cases outside the folders, the cache and the readers' limits."""

from __future__ import annotations

import copy
import json
import threading
import warnings
import zipfile

import numpy as np
import pytest

from nimc_toolbox import _files, simulate
from nimc_toolbox._files import write_npz
from nimc_toolbox._limits import ReaderLimits
from nimc_toolbox.cli import main
from nimc_toolbox.codegen import check_c_name
from nimc_toolbox.controllers import NIMC, PID, ExactInverse
from nimc_toolbox.exceptions import (
    ConcurrentUseError,
    FileFormatError,
    IllConditionedWarning,
    InvalidParameterError,
    NonFiniteWarning,
)
from nimc_toolbox.filters import design_filter
from nimc_toolbox.fuzzy import FBFRegressor
from nimc_toolbox.fuzzy import _least_squares as least_squares
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.simulation import SimResult

F = design_filter(1.5, 0.9)


class _Blocking:
    """Wraps a DiscreteFilter: the first step_unchecked waits until released."""

    def __init__(self, inner):
        self.inner, self.inside, self.release = inner, threading.Event(), threading.Event()

    def step_unchecked(self, *args, **kwargs):
        self.inside.set()
        self.release.wait(5)
        return self.inner.step_unchecked(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self.inner, name)


@pytest.mark.parametrize(
    "make",
    [
        lambda: NIMC(F, ExactInverse(seed_plant("pendulum"))),
        lambda: PID(F, 1.0, 0.5, 0.1),
    ],
    ids=["NIMC", "PID"],
)
def test_a_controller_stepped_from_two_threads_at_once_raises(make):
    """Failed before: the second thread's step ran on the first one's half-updated state."""
    c = make()
    c.reset(0.01, np.zeros(1))
    blocking = _Blocking(c.discrete_filter)
    c.discrete_filter = blocking
    errors = []
    a = threading.Thread(target=lambda: c.step(np.ones(1), np.zeros(1)))
    a.start()
    assert blocking.inside.wait(5)
    for call in (lambda: c.step(np.ones(1), np.zeros(1)), lambda: c.reset(0.01, np.zeros(1))):
        try:
            call()
        except ConcurrentUseError as exc:
            errors.append(str(exc))
    blocking.release.set()
    a.join(5)
    assert len(errors) == 2 and "another thread" in errors[0]
    c.discrete_filter = blocking.inner
    c.step(np.ones(1), np.zeros(1))  # free again once the first thread is out
    copy.deepcopy(c).step(np.ones(1), np.zeros(1))


def test_copies_in_threads_give_the_serial_result():
    plant = seed_plant("pendulum")
    proto = NIMC(F, ExactInverse(plant))
    serial = simulate(plant, copy.deepcopy(proto), "square", 0.01, 2.0, "rk", engine="python")
    out = [None] * 4

    def run(i):
        res = simulate(plant, copy.deepcopy(proto), "square", 0.01, 2.0, "rk", engine="python")
        out[i] = res

    threads = [threading.Thread(target=run, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for res in out:
        np.testing.assert_array_equal(res.u, serial.u)


def test_a_fit_on_degenerate_data_warns_with_the_rank():
    """Failed before: 500 identical rows gave rank 1 of 125 silently."""
    X = np.tile([[0.1, -0.2, 0.3]], (500, 1))
    with pytest.warns(IllConditionedWarning, match="rank 1 of the 125 rules"):
        m = FBFRegressor(input_range=[(-1, 1)] * 3).fit(X, np.ones(500))
    assert m.rank_ == 1
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (400, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error", IllConditionedWarning)
        FBFRegressor(n_mf=5, input_range=[(-1, 1)]).fit(X, X[:, 0])  # full rank: silent


def test_the_rls_downdate_does_not_run_on_blas_threads(monkeypatch):
    """Failed before: every step was a threaded BLAS dger (1-28 ms on a loaded machine)."""

    def no_dger(*args, **kwargs):
        raise AssertionError("dger called")

    monkeypatch.setattr(least_squares, "dger", no_dger)
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (300, 3))
    m = FBFRegressor(input_range=[(-1, 1)] * 3, forgetting=0.9).fit(X, X.sum(1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m.partial_fit(np.zeros((200, 3)), np.zeros(200))  # constant: the safeguard acts
    assert m.n_windup_ > 100
    assert m.Q_.trace() <= m._max_trace * (1 + 1e-9)
    np.testing.assert_array_equal(m.Q_, m.Q_.T)  # numpy's outer product is symmetric


@pytest.mark.slow
def test_rls_with_forgetting_on_1e5_constant_samples_finishes():
    m = FBFRegressor(input_range=[(-1, 1)] * 3, forgetting=0.9)
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (300, 3))
    m.fit(X, X.sum(1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m.partial_fit(np.zeros((100_000, 3)), np.zeros(100_000))
    assert m.n_windup_ > 90_000 and np.isfinite(m.Q_).all()


def _old_result(tmp_path, meta, y=None):
    t = np.arange(5) * 0.1
    arrays = {k: np.zeros((5, 1)) for k in ("r", "y_d", "v", "y", "u", "d")}
    arrays.update(t=t, a=np.zeros(5), mse=np.zeros(1), mse_until=np.zeros(1))
    if y is not None:
        arrays["y"] = y
    head = {"diverged": False, "t_diverged": None, "cause": "", "meta": meta}
    return write_npz(tmp_path / "old.npz", "SimResult", 2, head, arrays)


def test_an_old_result_whose_meta_is_a_list_loads_or_errors_typed(tmp_path):
    """Failed before: AttributeError ('list' object has no attribute ...)."""
    res = SimResult.load(_old_result(tmp_path, [["engine", "python"], ["dt", 0.1]]))
    assert res.meta == {"engine": "python", "dt": 0.1}
    (tmp_path / "old.npz").unlink()
    with pytest.raises(FileFormatError, match="run meta is a list"):
        SimResult.load(_old_result(tmp_path, [1, 2, 3]))


def test_a_result_with_nan_outputs_never_loads_stable(tmp_path):
    """Failed before: it loaded with diverged False, summarised 'stable'."""
    y = np.zeros((5, 1))
    y[3, 0] = np.nan
    with pytest.warns(NonFiniteWarning, match="t = 0.3"):
        res = SimResult.load(_old_result(tmp_path, {}, y))
    assert res.diverged and res.t_diverged == pytest.approx(0.3)
    assert "stable" not in res.summary() if hasattr(res, "summary") else True


@pytest.mark.parametrize("name", ["exact_", "_exact", "ex__act", "9x", "int"])
def test_export_names_casadi_or_c_refuse_are_refused_up_front(name):
    """Failed before for exact_ and ex__act: accepted, then CasADi refused 'exact__step'."""
    with pytest.raises(InvalidParameterError, match="name"):
        check_c_name(name)


def test_cli_export_checks_its_folder_before_any_work(tmp_path, capsys, monkeypatch):
    """Failed before: --out under a file failed with a bare OSError after the work."""
    blocker = tmp_path / "file"
    blocker.write_text("")

    def no_work(*args, **kwargs):
        raise AssertionError("the controller was built")

    monkeypatch.setattr("nimc_toolbox.cli._export._plant_and_filter", no_work)
    rc = main(["export", "pendulum", "--controller", "exact", "--out", str(blocker / "sub")])
    assert rc == 2 and "is not a folder" in capsys.readouterr().err
    rc = main(
        ["export", "pendulum", "--controller", "exact", "--name", "exact_", "--out", str(tmp_path)]
    )
    assert rc == 2 and "trailing" in capsys.readouterr().err


def test_cli_sweep_and_reproduce_on_deep_json_give_one_line(tmp_path, capsys):
    """Failed before: RecursionError traceback from nimc reproduce/sweep --out."""
    deep = "[" * 200_000 + "]" * 200_000
    rep = tmp_path / "rep"
    rep.mkdir()
    (rep / "report.md").write_text("x")
    (rep / "results.json").write_text(deep)
    rc = main(["reproduce", "--out", str(rep), "--quick", "--no-progress"])
    assert rc == 2 and "did not write" in capsys.readouterr().err
    sw = tmp_path / "sw"
    sw.mkdir()
    (sw / "sweep.json").write_text(deep)
    rc = main(["sweep", "pendulum", "--param", "m=0.1", "--out", str(sw), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and ("sweep.json" in err or "no sweep" in err)


def test_npz_entries_declaring_huge_arrays_are_refused_unread(tmp_path, monkeypatch):
    """Failed before: a member declaring 1e10 floats was allocated."""
    path = tmp_path / "huge.npz"
    header = np.lib.format.header_data_from_array_1_0(np.zeros(1))
    header["shape"] = (10**10,)
    with zipfile.ZipFile(path, "w") as zf, zf.open("x.npy", "w") as fh:
        np.lib.format.write_array_header_1_0(fh, header)
        fh.write(b"\0" * 64)
    with pytest.raises(FileFormatError, match="array_bytes"):
        FBFRegressor.load(path)
    # a zip bomb: 64 MiB of zeros in 64 KiB, against limits scaled down by 2**5
    monkeypatch.setattr(_files, "LIMITS", ReaderLimits(array_bytes=2**25, archive_bytes=2**26))
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        with zf.open("x.npy", "w") as fh:
            big = np.lib.format.header_data_from_array_1_0(np.zeros(1))
            big["shape"] = (2**23,)
            np.lib.format.write_array_header_1_0(fh, big)
            fh.write(b"\0" * 2**26)
    assert bomb.stat().st_size < 2**17
    with pytest.raises(FileFormatError, match="array_bytes"):
        SimResult.load(bomb)


def test_json_readers_name_the_file(tmp_path):
    from nimc_toolbox.experiments import load_sweep

    (tmp_path / "sweep.json").write_bytes(b"\xff\xfe{")
    with pytest.raises(FileFormatError, match="not UTF-8"):
        load_sweep(tmp_path)
    (tmp_path / "sweep.json").write_text(json.dumps({"result": 3}))
    with pytest.raises(FileFormatError, match="no finished sweep"):
        load_sweep(tmp_path)


def test_dask_security_is_passed_to_the_cluster_and_the_client(monkeypatch):
    from distributed import Security

    from nimc_toolbox.simulation import _executor as executor

    seen = {}

    class Fake:
        def __init__(self, *args, **kwargs):
            seen.setdefault(type(self).__name__, []).append(kwargs)

        def close(self):
            pass

    class LocalCluster(Fake):
        pass

    class Client(Fake):
        pass

    import distributed  # the executor imports it when a cluster is asked for (sweep extra)

    monkeypatch.setattr(distributed, "LocalCluster", LocalCluster)
    monkeypatch.setattr(distributed, "Client", Client)
    sec = Security()
    with executor.dask_client(None, 1, security=sec):
        pass
    assert seen["LocalCluster"][0]["security"] is sec
    assert seen["LocalCluster"][0]["protocol"] == "tls://"
    assert seen["Client"][0]["security"] is sec
    with executor.dask_client("tls://10.0.0.5:8786", None, security=sec):
        pass
    assert seen["Client"][1]["security"] is sec
    with executor.dask_client(None, 1):
        pass
    assert "security" not in seen["LocalCluster"][1]  # Dask's default, documented
    with pytest.raises(InvalidParameterError, match="security"):
        with executor.dask_client(None, 1, security="yes"):
            pass
