"""Tuning the baselines of the registered plants (the gains that ship with the package).

``python -m nimc_toolbox.experiments.reproduction._baselines [pid] [pidflc]`` reruns
:func:`tune_seed_baseline` for the dissertation's four plants (about 7 minutes) and
writes ``tuned_<kinds>.json``; the shipped ``tuned_baselines.json`` was written so.
"""

from __future__ import annotations

import json
from typing import Any

from ...design import TuningResult, tune_baseline
from ._specs import plant_spec

__all__ = ["tune_seed_baseline", "write_shipped"]


def tune_seed_baseline(kind: str, plant_name: str, **options: Any) -> TuningResult:
    """Tune ``kind`` on a registered plant's design plant, filter and square reference.

    Parameters
    ----------
    kind : {"pid", "pidflc"}
        The baseline.
    plant_name : str
        A registered plant (:func:`~nimc_toolbox.experiments.plant_names`); its first
        table's plant and its filter are used.
    **options
        Keyword arguments of :func:`~nimc_toolbox.design.tune_baseline`; ``bounds``
        defaults to "dissertation" (the box the shipped gains were tuned in).

    Returns
    -------
    TuningResult

    Raises
    ------
    InvalidParameterError
        For an unknown plant or kind.
    """
    spec = plant_spec(plant_name)
    options.setdefault("bounds", "dissertation")  # the box the shipped gains were tuned in
    options.setdefault("chatter_limit", None)  # and their cost: MSE alone
    return tune_baseline(kind, spec.plant(spec.tables[0]), spec.filter, "square", **options)


def write_shipped(
    path: str,
    kinds: tuple[str, ...] = ("pid", "pidflc"),
    plants: tuple[str, ...] = ("inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot"),
) -> dict[str, Any]:
    """Tune every baseline on every listed plant and write the JSON that ships with the package.

    Progress is printed, one line per tuning.

    Parameters
    ----------
    path : str
        The JSON file to write (replaced if it exists).
    kinds : tuple of str, default ("pid", "pidflc")
        Baselines to tune.
    plants : tuple of str, default the dissertation's four plants
        Registered plants to tune them on.

    Returns
    -------
    dict
        ``{plant: {kind: {"gains", "mse", "evaluations", "seconds"}}}``, as written.
    """
    out: dict[str, Any] = {}
    for name in plants:
        for kind in kinds:
            res = tune_seed_baseline(kind, name)
            out.setdefault(name, {})[kind] = {
                "gains": res.gains,
                "mse": res.mse,
                "evaluations": res.evaluations,
                "seconds": round(res.seconds, 1),
            }
            print(
                f"{name:18s} {kind:7s} mse {res.mse} ({res.evaluations} runs, {res.seconds:.0f} s)",
                flush=True,
            )
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)
    return out


if __name__ == "__main__":
    import sys

    chosen = tuple(sys.argv[1:]) or ("pid", "pidflc")
    write_shipped(f"tuned_{'_'.join(chosen)}.json", chosen)
