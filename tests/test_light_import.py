"""The core import stays light: the sweep extra's packages load only where a sweep needs them."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from nimc_toolbox import _validation
from nimc_toolbox.exceptions import MissingDependencyError

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("pandas", "pyarrow", "dask", "distributed")


def _modules_after(code: str) -> set[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    probe = f"{code}; import sys; print(' '.join(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, env=env
    )
    return set(out.stdout.split())


def test_import_leaves_the_sweep_extra_out():
    loaded = _modules_after("import nimc_toolbox.experiments, nimc_toolbox.cli._sweep")
    assert "nimc_toolbox.experiments.sweeps" in loaded  # the sweep code itself is imported
    assert not {m for m in loaded if m.split(".")[0] in HEAVY}


def test_a_missing_extra_names_it(monkeypatch):
    real = _validation.importlib.import_module

    def fake(name: str, *args: object) -> object:
        if name == "distributed":
            raise ModuleNotFoundError("No module named 'distributed'")
        return real(name, *args)

    monkeypatch.setattr(_validation.importlib, "import_module", fake)
    with pytest.raises(MissingDependencyError, match=r"nimc_toolbox\[sweep\]"):
        _validation.require_extra("distributed", "sweep", "a sweep on Dask")
    assert _validation.require_extra("math", "sweep", "x").sqrt(4.0) == 2.0


def test_package_is_typed():
    assert (ROOT / "nimc_toolbox" / "py.typed").is_file()


def test_the_package_face_loads_subpackages_on_first_use():
    import json

    bare = _modules_after("import nimc_toolbox")
    assert {m for m in bare if m.startswith("nimc_toolbox")} == {
        "nimc_toolbox",
        "nimc_toolbox._version",
    }
    assert not {m for m in bare if m.split(".")[0] in ("casadi", "control", "matplotlib")}
    probe = (
        "import nimc_toolbox as n; from nimc_toolbox import simulate, SimResult, compare; "
        "assert simulate is n.simulation.simulate and compare is n.experiments.compare; "
        "import json; print(json.dumps(sorted(dir(n))))"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, env=env
    )
    listed = set(json.loads(out.stdout))
    names = json.loads((ROOT / "tests" / "data" / "public_names.json").read_text())
    assert set(names["nimc_toolbox"]) <= listed
    import nimc_toolbox

    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        nimc_toolbox.nothing  # noqa: B018
