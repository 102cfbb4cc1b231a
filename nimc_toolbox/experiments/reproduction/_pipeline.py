"""``nimc reproduce`` as one call: run every scenario, then write the report."""

from __future__ import annotations

import os
import time
from typing import Any

from tqdm.auto import tqdm

from ..._files import check_folder_destination
from ..._validation import check_int
from ...exceptions import InvalidParameterError
from ._lanes import run_lanes
from ._noise_section import NOISE_TABLES, noise_study
from ._report import REPORT_FILES, write_report
from ._reproduction import Reproduction, count_runs, reproduce_runs
from ._scenarios import SETTINGS, setting_name
from ._specs import plant_names

__all__ = ["default_processes", "reproduce"]


def reproduce(
    out: str = "nimc_results",
    *,
    t_final: float = 20.0,
    progress: bool = True,
    figures: bool = True,
    ablations: bool = True,
    workers: int | None = None,
    client: Any = None,
    overwrite: bool = False,
    processes: int = 1,
    **subsets: Any,
) -> tuple[Reproduction, dict[str, Any]]:
    """Run every scenario with every controller and write the report into ``out``.

    Parameters
    ----------
    out : path-like, default "nimc_results"
        Report directory: missing, empty or a report the package wrote (only the files
        its manifest lists are replaced).
    t_final : float, default 20.0
    progress : bool, default True
        Show a progress bar (tqdm).
    figures : bool, default True
        Write the PNG figures.
    ablations : bool, default True
        Also run the ablations and the criterion study
        (:mod:`~nimc_toolbox.experiments.reproduction._ablations`); False for a quick run.
    workers : int, optional
        Run on a Dask ``LocalCluster`` of this many worker processes (as in
        :func:`reproduce_runs`; the same results).
    overwrite : bool, default False
        Write into a folder that also holds files of yours (they are kept, untouched).
    client : distributed.Client or str, optional
        Run on this Dask client or scheduler address.
    processes : int, default 1
        Without ``workers`` or ``client``: run the (setting, plant) groups on this many
        processes, this one and spawned ones, each lane also rendering its groups' run
        figures (:mod:`~._lanes`; the same results and figures as serially). 1: all
        in this process. ``nimc reproduce`` uses 2 where the machine has 2 cores or
        more (:func:`default_processes`).
    **subsets
        ``settings``, ``plants``, ``tables``, ``controllers`` as in :func:`reproduce_runs`.

    Returns
    -------
    (Reproduction, dict of str to pathlib.Path)
        The runs and the written files by kind. ``Reproduction.timings`` holds the wall
        seconds by part (identification, main runs, NMPC, variants and ablations, as
        the report records them, and the report itself, measured after it was written).
    """
    # before any run: a bad folder loses no work
    names = REPORT_FILES if figures else tuple(n for n in REPORT_FILES if n != "figures")
    check_folder_destination(out, overwrite=overwrite, names=names)
    processes = _processes(processes, workers, client)
    total = count_runs(ablations=ablations, **subsets)
    bar = tqdm(total=total, desc="nimc reproduce", unit="run", disable=not progress)

    def tick(desc: str) -> None:
        bar.set_postfix_str(desc, refresh=False)
        bar.update(1)

    try:
        if processes > 1 and _group_count(subsets) > 1:  # one group: serially, here
            rep = _in_lanes(processes, t_final, ablations, figures, tick, subsets)
            return _report(rep, out, figures, overwrite, bar)
        rep = reproduce_runs(
            t_final=t_final,
            ablations=ablations,
            progress=tick,
            workers=workers,
            client=client,
            **subsets,
        )
        if ablations and _runs_the_pendulum(subsets):  # the noise section (issue 26)
            t0 = time.perf_counter()
            tables = subsets.get("tables")
            tables = NOISE_TABLES if tables is None else [t for t in NOISE_TABLES if t in tables]
            # the realistic pendulum's inverse of the main runs: identify_for(pendulum,
            # "realistic") as noise_study would make it, not identified a second time
            inverse = rep.inverses.get(("realistic", "pendulum"))
            rep.noise = (
                noise_study(t_final=t_final, tables=tables, inverse=inverse) if tables else []
            )
            rep.timings["noise section"] = time.perf_counter() - t0
        rep.inverses.clear()  # the report needs none (the robot's hold 3125 x 3125 Q's)
    except BaseException:
        bar.close()
        raise
    return _report(rep, out, figures, overwrite, bar)


def _report(
    rep: Reproduction, out: Any, figures: bool, overwrite: bool, bar: Any
) -> tuple[Reproduction, dict[str, Any]]:
    bar.close()
    t0 = time.perf_counter()
    paths = write_report(rep, out, figures=figures, overwrite=overwrite)
    rep.timings["report and figures" if figures else "report"] = time.perf_counter() - t0
    return rep, paths


def default_processes() -> int:
    """``nimc reproduce``'s processes: 2 where the machine has 2 cores or more, else 1.

    Returns
    -------
    int
    """
    return min(2, os.cpu_count() or 1)


def _processes(processes: int, workers: int | None, client: Any) -> int:
    """The lanes to run on (``processes``, checked; Dask runs on its own workers)."""
    dask = client is not None or (workers is not None and workers != 1)
    processes = check_int(processes, "processes", minimum=1)
    if dask and processes != 1:
        raise InvalidParameterError(
            f"processes must be 1 or None when running on Dask (workers={workers!r}, "
            f"client={client!r}), got {processes}"
        )
    return processes


def _group_count(subsets: dict[str, Any]) -> int:
    settings = subsets.get("settings", tuple(SETTINGS))
    plants = subsets.get("plants")
    return len(settings) * len(plant_names() if plants is None else plants)


def _in_lanes(
    processes: int,
    t_final: float,
    ablations: bool,
    figures: bool,
    tick: Any,
    subsets: dict[str, Any],
) -> Reproduction:
    """The reproduction on ``processes`` lanes of (setting, plant) groups (:mod:`._lanes`)."""
    settings = tuple(setting_name(s) for s in subsets.pop("settings", tuple(SETTINGS)))
    plants = subsets.pop("plants", None)
    plants = plant_names() if plants is None else tuple(plants)
    noise = None
    if ablations and _runs_the_pendulum({"settings": settings, "plants": plants}):
        tables = subsets.get("tables")
        noise = NOISE_TABLES if tables is None else [t for t in NOISE_TABLES if t in tables]
    groups = [(s, p) for s in settings for p in plants]
    options = {"t_final": t_final, "ablations": ablations, **subsets}
    return run_lanes(groups, processes, options, noise, tick, figures)


def _runs_the_pendulum(subsets: dict[str, Any]) -> bool:
    plants, settings = subsets.get("plants"), subsets.get("settings")
    return (plants is None or "pendulum" in plants) and (
        settings is None or "realistic" in settings
    )
