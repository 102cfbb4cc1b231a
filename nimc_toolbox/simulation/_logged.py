"""``simulate`` with the solvers' messages kept in the run instead of on the terminal."""

from __future__ import annotations

import functools
from typing import Any

from .._solver_log import solver_messages
from ._result import SimResult
from ._runner import simulate as _simulate

__all__ = ["simulate"]


@functools.wraps(_simulate)
def simulate(*args: Any, **kwargs: Any) -> SimResult:
    with solver_messages() as log:
        result = _simulate(*args, **kwargs)
    if log.count:
        result.meta["solver_messages"] = list(log.lines)
        result.meta["solver_message_count"] = log.count
    return result


simulate.__doc__ = (_simulate.__doc__ or "").replace(
    "    SimResult\n",
    "    SimResult\n"
    '        What the integrators wrote while it ran (CVODES\' "mxstep steps taken", ...)\n'
    '        is kept in ``meta["solver_messages"]`` (the first 200 lines) and\n'
    '        ``meta["solver_message_count"]``, not printed.\n',
    1,
)
