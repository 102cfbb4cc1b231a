"""The seed's chapter-4 scenarios, the reproduction runner and its report."""

from .report import write_report
from .reproduce import CONTROLLERS, Reproduction, Run, reproduce_runs
from .scenarios import PLANTS, SETTINGS, TABLES, Scenario, scenario, scenario_names

__all__ = [
    "CONTROLLERS",
    "PLANTS",
    "SETTINGS",
    "TABLES",
    "Reproduction",
    "Run",
    "Scenario",
    "reproduce",
    "reproduce_runs",
    "scenario",
    "scenario_names",
    "write_report",
]


def reproduce(
    out: str = "nimc_results",
    *,
    t_final: float = 20.0,
    progress: bool = True,
    figures: bool = True,
    **subsets,
):
    """Run every scenario with every controller and write the report into ``out``.

    Returns ``(Reproduction, paths)``; see :func:`reproduce_runs` and :func:`write_report`.
    """
    from .reproduce import CONTROLLERS as _C
    from .scenarios import PLANTS as _P
    from .scenarios import SETTINGS as _S
    from .scenarios import TABLES as _T

    total = (
        len(subsets.get("settings", _S))
        * len(subsets.get("plants", _P))
        * len(subsets.get("tables", _T))
        * len(subsets.get("controllers", _C))
    )
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, desc="nimc reproduce", unit="run")

    def tick(desc: str) -> None:
        if bar is not None:
            bar.set_postfix_str(desc, refresh=False)
            bar.update(1)

    rep = reproduce_runs(t_final=t_final, progress=tick, **subsets)
    if bar is not None:
        bar.close()
    paths = write_report(rep, out, figures=figures)
    return rep, paths
