"""Reference filters: design from a ts/zeta spec (python-control), verification, runtime block."""

from ._design import (
    COEFFICIENT_LIMIT,
    EXTRA_POLE_RATIO,
    SETTLING_BAND,
    DesignRule,
    design_filter,
    overshoot_from_zeta,
    settling_time,
    zeta_from_overshoot,
)
from ._discrete import (
    MAX_POLE_DT,
    DiscreteFilter,
    Discretization,
    FilterSpec,
    advance,
    transfer_functions,
)
from ._numbered import NumberedBlock
from ._report import FilterReport, filter_report
from ._run_scales import (
    PERIODS_PER_SETTLING,
    SAMPLES_PER_SETTLING,
    RunScales,
    nice_value,
    run_scales,
)

__all__ = [
    "COEFFICIENT_LIMIT",
    "EXTRA_POLE_RATIO",
    "MAX_POLE_DT",
    "PERIODS_PER_SETTLING",
    "SAMPLES_PER_SETTLING",
    "SETTLING_BAND",
    "DesignRule",
    "DiscreteFilter",
    "Discretization",
    "FilterReport",
    "FilterSpec",
    "NumberedBlock",
    "RunScales",
    "advance",
    "design_filter",
    "filter_report",
    "nice_value",
    "overshoot_from_zeta",
    "run_scales",
    "settling_time",
    "transfer_functions",
    "zeta_from_overshoot",
]
