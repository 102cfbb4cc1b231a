"""One thread at a time: a controller stepped from two threads at once raises.

A controller is a state machine (filter states, past outputs, the adaptive model's
parameters and covariance); two threads stepping the same one interleave their updates
and both compute garbage. :func:`exclusive` marks the methods that change that state
(``reset``, ``step``): a second thread entering any of them while another thread is
inside one raises :class:`~nimc_toolbox.exceptions.ConcurrentUseError` instead. The
check is one atomic ``dict.setdefault`` (no lock, so controllers stay copyable and
picklable); give every thread its own controller (``copy.deepcopy``).
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import Any, TypeVar

from ..exceptions import ConcurrentUseError

__all__ = ["exclusive"]

F = TypeVar("F", bound=Callable[..., Any])
_OWNER = "_nimc_thread_owner"


def exclusive(method: F) -> F:
    """Decorate a method that changes a controller's state: one thread at a time."""

    @functools.wraps(method)
    def guarded(self: Any, *args: Any, **kwargs: Any) -> Any:
        token = (threading.get_ident(), id(self))
        state = self.__dict__
        held = state.setdefault(_OWNER, token)  # atomic under the GIL
        if held != token:
            if held[1] == id(self):
                raise ConcurrentUseError(
                    f"{type(self).__name__}.{method.__name__}: this controller is being "
                    "stepped or reset by another thread; a controller holds the state of "
                    "one loop: give each thread its own (copy.deepcopy(controller))"
                )
            state[_OWNER] = token  # a copy made while its original was in use
        try:  # (re-entered by the same thread: held == token, the outer call owns it)
            return method(self, *args, **kwargs)
        finally:
            if state.get(_OWNER) is token:
                del state[_OWNER]

    return guarded  # type: ignore[return-value]
