"""One BLAS thread inside the toolbox's hot loops, whatever the caller's setting.

The loops of the package make many small BLAS calls (an RLS step at 125 rules is a
125 x 125 matrix-vector product and a rank-one downdate) and a few large ones (the
least squares of a fit). Multi-threaded BLAS helps neither on a shared machine:
measured on this project's 2-core machine under load, ``rls_update`` at 125 rules took
19 us with one OpenBLAS thread and 268 us with two, and LAPACK calls inside
``identify``/``fit`` stalled for 1.4-2.3 s at random. With one thread the results are
also the same bits in every process (a reproduction worker, a sweep worker, the
caller's own interpreter).

:func:`one_blas_thread` pins every BLAS library threadpoolctl finds (numpy's and
scipy's OpenBLAS, MKL, ...) to one thread for the duration of a call and restores the
caller's setting on exit; the public entry points of the hot loops (``simulate``,
``identify``, ``identify_states``, ``FBFRegressor.fit``, ``compare``, the reproduction's
and the sweeps' tasks) run under it. Nested and concurrent uses share one pin: the
outermost entry sets it, the last exit restores it.

This module imports only threadpoolctl and the standard library.
"""

from __future__ import annotations

import contextlib
import threading
from typing import Any

from threadpoolctl import ThreadpoolController

__all__ = ["one_blas_thread"]

_LOCK = threading.Lock()
_PIN: dict[str, Any] = {"depth": 0, "limiter": None, "controller": None}
"""Process-wide state: BLAS thread counts are process-wide."""


def _controller() -> ThreadpoolController:
    """The thread-pool controller, built once (inspecting the loaded libraries costs ms)."""
    if _PIN["controller"] is None:
        _PIN["controller"] = ThreadpoolController()
    return _PIN["controller"]


class one_blas_thread(contextlib.ContextDecorator):
    """Run a block or a function on one BLAS thread, then restore the caller's counts.

    Use ``with one_blas_thread():`` around a block, or ``@one_blas_thread()`` on a
    function (a lower-case name: it reads as the context it creates).

    Examples
    --------
    >>> from threadpoolctl import threadpool_info
    >>> with one_blas_thread():
    ...     counts = {lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}
    >>> counts <= {1}
    True
    """

    def __enter__(self) -> one_blas_thread:
        with _LOCK:
            if _PIN["depth"] == 0:
                _PIN["limiter"] = _controller().limit(limits=1, user_api="blas")
            _PIN["depth"] += 1
        return self

    def __exit__(self, *exc: object) -> None:
        with _LOCK:
            _PIN["depth"] -= 1
            if _PIN["depth"] == 0:
                limiter, _PIN["limiter"] = _PIN["limiter"], None
                limiter.restore_original_limits()
