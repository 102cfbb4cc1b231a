"""One BLAS thread inside the hot loops, the caller's setting restored on exit."""

import threading

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from nimc_toolbox import _threads
from nimc_toolbox._threads import one_blas_thread
from nimc_toolbox.design import identify
from nimc_toolbox.experiments import compare
from nimc_toolbox.fuzzy import FBFRegressor, _fbf, fit_shared
from nimc_toolbox.simulation import simulate


def blas_threads():
    return sorted({lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"})


@pytest.fixture
def two_threads():
    """The caller's setting: two BLAS threads (the machine's cores)."""
    with threadpool_limits(limits=2, user_api="blas"):
        assert blas_threads() == [2]
        yield


def test_a_block_runs_on_one_thread_and_restores_the_callers(two_threads):
    with one_blas_thread():
        assert blas_threads() == [1]
        with one_blas_thread():  # nested: still one, and the outer pin survives
            assert blas_threads() == [1]
        assert blas_threads() == [1]
    assert blas_threads() == [2]


def test_the_setting_is_restored_when_the_block_raises(two_threads):
    with pytest.raises(ZeroDivisionError), one_blas_thread():
        raise ZeroDivisionError("in the block")
    assert blas_threads() == [2]
    assert _threads._PIN["depth"] == 0


def test_overlapping_threads_share_one_pin_and_the_last_exit_restores(two_threads):
    """The first entry pins, the last exit restores, whichever thread they are on.

    (Whether OpenBLAS then reports the count set on another Python thread is its own
    business: measured with OpenBLAS 0.3.30/0.3.31, a count set on a worker thread after
    one set and restored on the main thread was not reported there.)
    """
    inside, release = threading.Event(), threading.Event()
    depths = []

    def worker():
        with one_blas_thread():
            inside.set()
            release.wait(10)
            depths.append(_threads._PIN["depth"])

    t = threading.Thread(target=worker)
    t.start()
    inside.wait(10)
    with one_blas_thread():
        depths.append(_threads._PIN["depth"])
    limiter = _threads._PIN["limiter"]
    release.set()
    t.join(10)
    assert depths == [2, 1]
    assert limiter is not None  # the main thread's exit did not restore under the worker
    assert _threads._PIN["depth"] == 0 and _threads._PIN["limiter"] is None
    assert blas_threads() == [2]


def test_fit_runs_its_least_squares_on_one_thread(two_threads, monkeypatch):
    seen = []
    real = _fbf.shared_from_basis

    def spy(*args, **kwargs):
        seen.append(blas_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(_fbf, "shared_from_basis", spy)
    X = np.random.default_rng(0).uniform(-1, 1, size=(60, 2))
    FBFRegressor(n_mf=3).fit(X, X[:, 0])
    assert seen == [[1]]
    assert blas_threads() == [2]


@pytest.mark.parametrize("entry", [simulate, identify, compare, fit_shared, FBFRegressor.fit])
def test_the_hot_entry_points_are_pinned(entry):
    layers = [entry]  # the public function may wrap the pinned one (functools.wraps)
    while hasattr(layers[-1], "__wrapped__") and len(layers) < 5:
        layers.append(layers[-1].__wrapped__)
    pinned = any(
        isinstance(cell.cell_contents, one_blas_thread)
        for layer in layers
        for cell in getattr(layer, "__closure__", None) or ()
    )
    assert pinned, f"{entry.__qualname__} does not run under one_blas_thread"
