"""release_free_memory: glibc's malloc_trim where there is one, never an error elsewhere."""

from types import SimpleNamespace

import numpy as np

from nimc_toolbox import _memory
from nimc_toolbox.experiments import plant_spec
from nimc_toolbox.experiments.reproduction import _reproduction


def test_release_free_memory_calls_malloc_trim_with_zero(monkeypatch):
    calls = []
    monkeypatch.setattr(_memory, "_malloc_trim", lambda: lambda pad: calls.append(pad) or 1)
    assert _memory.release_free_memory() is True and calls == [0]


def test_without_a_malloc_trim_it_is_a_no_op(monkeypatch):
    monkeypatch.setattr(_memory, "_malloc_trim", lambda: None)
    assert _memory.release_free_memory() is False


def test_the_real_call_answers_a_bool():
    assert isinstance(_memory.release_free_memory(), bool)


def test_each_identification_of_the_reproduction_releases_the_freed_heap(monkeypatch):
    order = []
    model = SimpleNamespace(centres_=np.zeros((1, 3)), sigma_=1.0)
    fake = SimpleNamespace(
        targets=np.zeros((4, 1)),
        inverse=SimpleNamespace(n_rules=[3], models=[model]),
        relative_fit_rms=[0.1],
        cond=[1.0],
        rank=[3],
    )
    monkeypatch.setattr(_reproduction, "identify_for", lambda spec, s: order.append("fit") or fake)
    monkeypatch.setattr(_reproduction, "release_free_memory", lambda: order.append("trim"))
    ident, record = _reproduction._Identify(plant_spec("pendulum"), "dissertation")()
    assert ident is fake and record["rules"] == [3]
    assert order == ["fit", "trim"]
