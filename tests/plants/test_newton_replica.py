"""The replicated Newton root-finder gives CasADi's root-finder's answers, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from nimc_toolbox.plants._newton_replica import NewtonReplica

from ..own_plants import squared_heater as heater
from ..own_plants import tanh_stage as stage


def _columns(name: str, m: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    if name == "heater":  # about half of them with no root (T' too negative)
        cols = np.vstack([rng.uniform(250, 450, m), rng.uniform(-300, 300, m)])
    else:  # mostly reachable, some beyond |tanh| <= 1
        cols = np.vstack(
            [rng.uniform(0.0, 0.02, m), rng.uniform(-2, 2, m), rng.uniform(-500, 500, m)]
        )
    starts = rng.choice([0.1, 0.5, 1.0, 3.0, 10.0, -1.0], size=(1, m))
    return starts * rng.uniform(0.5, 1.5, (1, m)), cols


def _same(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = np.asarray(a, dtype=float).ravel(), np.asarray(b, dtype=float).ravel()
    return (a == b) | (np.isnan(a) & np.isnan(b))


@pytest.mark.parametrize("make", [heater, stage])
def test_replica_is_the_rootfinder_bit_for_bit(make):
    plant = make()
    inv = plant.inverse()
    assert isinstance(inv._newton, NewtonReplica)
    rng = np.random.default_rng(3)
    m = 150
    starts, cols = _columns(plant.name, m, rng)
    reference = inv._rootfinder.map(m)(starts, cols, plant.p)
    got = inv._newton(starts, cols, plant.p)
    for ref, new in zip(reference, got, strict=True):
        assert _same(ref, new).all()
    # the replica's own answers (before untrusted columns go to the root-finder): every
    # trusted column is the root-finder's, and most columns are trusted
    quick, slow = inv._newton.functions
    z0 = np.vstack([starts, np.zeros(m), np.ones(m), cols, np.tile(plant.p[:, None], (1, m))])
    u, f, auth, trusted = (np.asarray(v).ravel() for v in slow.map(m)(z0))
    ok = trusted == 1
    assert ok.mean() > 0.5
    for ref, new in zip(reference, (u, f, auth), strict=True):
        assert _same(ref, new)[ok].all()
    uq, _, _, tq, done = (np.asarray(v).ravel() for v in quick.map(m)(z0))
    fast = (done == 1) & (tq == 1)
    assert fast.sum() >= 10  # the straight-line pass settles the easy columns
    assert _same(reference[0], uq)[fast].all()


def test_roots_found_and_lost_as_before():
    """The inverse's search over a batch decides root / no root as with the root-finder."""
    plant = heater()
    inv = plant.inverse()
    rng = np.random.default_rng(5)
    cols = np.vstack([rng.uniform(320, 380, 60), rng.uniform(-80, 40, 60)])
    new = inv.search(cols)
    inv._newton = inv._rootfinder
    old = inv.search(cols)
    assert 0 < new.done.sum() < cols.shape[1]  # both kinds of sample
    np.testing.assert_array_equal(new.done, old.done)
    np.testing.assert_array_equal(new.U[:, new.done], old.U[:, old.done])


def test_replica_edges():
    """Where the stopping rules decide: each column is one branch of the root-finder."""
    plant = heater()
    inv = plant.inverse()
    root = np.sqrt((40.0 + 2.0) / 50.0)  # T = 340, T' = 1
    cases = [
        (root, [340.0, 1.0]),  # |f| at round-off: stops before any step
        (root + 1.05e-12, [340.0, 1.0]),  # |f| ~ 1e-10, step 1.05e-12: one more step
        (1e-11, [300.0 - 1e-4, 0.0]),  # no root; a step of 5e-17 of 1e5 still descends
        (0.7, [340.0, 1.0]),  # a root: full steps after a halving
        (3.0, [340.0, -100.0]),  # no root: 50 iterations of line searches
    ]
    starts = np.array([[s for s, _ in cases]])
    cols = np.array([c for _, c in cases]).T
    m = len(cases)
    reference = inv._rootfinder.map(m)(starts, cols, plant.p)
    _, slow = inv._newton.functions
    z0 = np.vstack([starts, np.zeros(m), np.ones(m), cols, np.tile(plant.p[:, None], (1, m))])
    u, f, auth, trusted = (np.asarray(v).ravel() for v in slow.map(m)(z0))
    assert (trusted == 1).all()
    for ref, new in zip(reference, (u, f, auth), strict=True):
        assert _same(ref, new).all()
    assert u[0] == root and u[1] != root + 1.05e-12 and u[2] != 1e-11
