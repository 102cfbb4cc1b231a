"""The compiled-code cache verifies what it loads, and its failures only change the engine."""

import os
import stat
import subprocess
import warnings

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.exceptions import CompileCacheWarning
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import make_stepper, seed_plant
from nimc_toolbox.simulation import _c_loop as c_loop
from nimc_toolbox.simulation import _jit as jit

pytestmark = pytest.mark.skipif(jit.c_compiler() is None, reason="no C compiler on PATH")

F = design_filter(1.5, 0.9)
DT = 0.01
PLANTED = r"""
#include <stdio.h>
__attribute__((constructor)) static void planted(void) {
    FILE *f = fopen("MARKER", "w"); if (f) { fputs("ran", f); fclose(f); }
}
"""


def _sources():
    plant = seed_plant("inverted_pendulum")
    c = NIMC(F, ExactInverse(plant))
    c.reset(DT, np.zeros(1))
    stepper = make_stepper(plant, DT, "rk")
    return c_loop.loop_sources(stepper.step_function, c.casadi_step(), DT)


def test_the_cache_is_private_and_records_each_librarys_hash(monkeypatch, tmp_path):
    cache = tmp_path / "cache"
    monkeypatch.setenv("NIMC_CACHE_DIR", str(cache))
    lib = c_loop.build_library(_sources())
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    assert stat.S_IMODE(lib.stat().st_mode) & 0o077 == 0
    record = lib.with_name(lib.name + ".sha256")
    assert record.read_text().strip() == jit._sha256(lib)
    assert jit.verified_library(lib)


@pytest.mark.parametrize("damage", ["truncate", "plant", "no_record", "group_writable"])
def test_a_damaged_or_planted_library_is_rebuilt_not_loaded(monkeypatch, tmp_path, damage):
    """Failed before: a truncated .so was dlopened (SIGBUS), a planted one's constructor ran."""
    monkeypatch.setenv("NIMC_CACHE_DIR", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    sources = _sources()
    lib = c_loop.build_library(sources)
    good = lib.read_bytes()
    record = lib.with_name(lib.name + ".sha256")
    if damage == "truncate":
        lib.write_bytes(good[: len(good) // 3])
    elif damage == "plant":
        (tmp_path / "p.c").write_text(PLANTED.replace("MARKER", str(tmp_path / "ran")))
        cc = jit.c_compiler()
        subprocess.run([cc, "-shared", "-fPIC", "-o", str(lib), str(tmp_path / "p.c")], check=True)
    elif damage == "no_record":
        record.unlink()
    else:
        os.chmod(lib, 0o770)
    if damage == "no_record":  # a library of an earlier release: rebuilt without a word
        with warnings.catch_warnings():
            warnings.simplefilter("error", CompileCacheWarning)
            again = c_loop.build_library(sources)
    else:
        with pytest.warns(CompileCacheWarning, match="compiled again"):
            again = c_loop.build_library(sources)
    assert again == lib and lib.read_bytes() == good and jit.verified_library(lib)
    assert not (tmp_path / "ran").exists()  # the planted constructor never ran


@pytest.mark.parametrize("cache", ["read_only", "a_file", "world_writable"])
def test_an_unusable_cache_means_another_engine_whatever_jit_says(monkeypatch, tmp_path, cache):
    """Failed before: jit=True with a read-only or file NIMC_CACHE_DIR raised OSError."""
    if cache == "read_only" and os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    folder = tmp_path / "cache"
    if cache == "a_file":
        folder.write_text("")
    else:
        folder.mkdir()
        os.chmod(folder, 0o500 if cache == "read_only" else 0o777)
    monkeypatch.setenv("NIMC_CACHE_DIR", str(folder))
    plant = seed_plant("pendulum")
    with pytest.warns(CompileCacheWarning, match="virtual machine"):
        res = simulate(plant, NIMC(F, ExactInverse(plant)), "square", DT, 1.0, "rk", jit=True)
    assert res.meta["engine"] == "casadi"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CompileCacheWarning)
        ref = simulate(plant, NIMC(F, ExactInverse(plant)), "square", DT, 1.0, "rk", jit=False)
    np.testing.assert_array_equal(res.u, ref.u)
    with pytest.warns(CompileCacheWarning, match="another engine"):
        assert c_loop.build_library(_sources()) is None
    if cache != "a_file":
        os.chmod(folder, 0o700)


def test_a_truncated_jit_library_is_rebuilt_in_simulate(monkeypatch, tmp_path):
    monkeypatch.setenv("NIMC_CACHE_DIR", str(tmp_path))
    plant = seed_plant("pendulum")
    first = simulate(plant, NIMC(F, ExactInverse(plant)), "square", DT, 1.0, "rk", jit=True)
    (lib,) = tmp_path.glob("*.so")
    lib.write_bytes(lib.read_bytes()[:4096])
    with pytest.warns(CompileCacheWarning, match="compiled again"):
        again = simulate(plant, NIMC(F, ExactInverse(plant)), "square", DT, 1.0, "rk", jit=True)
    assert again.meta["engine"] == "casadi-jit"
    np.testing.assert_array_equal(again.u, first.u)


def test_a_library_verified_once_stays_loaded_while_its_files_are_unchanged(monkeypatch, tmp_path):
    """A tuner's candidates share one library: it is hashed and loaded once, not per run."""
    monkeypatch.setenv("NIMC_CACHE_DIR", str(tmp_path))
    plant = seed_plant("pendulum")
    first = simulate(plant, NIMC(F, ExactInverse(plant)), "square", DT, 1.0, "rk", jit=True)
    hashed = []
    real = jit._sha256
    monkeypatch.setattr(jit, "_sha256", lambda p: hashed.append(p) or real(p))
    again = simulate(plant, NIMC(F, ExactInverse(plant)), "square", DT, 1.0, "rk", jit=True)
    assert again.meta["engine"] == "casadi-jit" and hashed == []
    np.testing.assert_array_equal(again.u, first.u)
    (lib,) = tmp_path.glob("*.so")
    os.utime(lib, ns=(lib.stat().st_atime_ns, lib.stat().st_mtime_ns + 10**9))  # "changed"
    third = simulate(plant, NIMC(F, ExactInverse(plant)), "square", DT, 1.0, "rk", jit=True)
    assert third.meta["engine"] == "casadi-jit" and lib in hashed  # verified again
    np.testing.assert_array_equal(third.u, first.u)
