"""Where many independent runs execute: Dask distributed, or this process.

One executor for every fan-out of the toolbox (sweeps, the baselines' tuning):
:func:`dask_client` yields the client to run on (the one given, one connected to a
scheduler address, or a :class:`distributed.LocalCluster` on 127.0.0.1 started and
closed around the work), and :func:`client_map` turns it into the ``map`` callable
scipy takes. Results never depend on the number of workers: every task is seeded by
itself, not by the worker it lands on.

Security: Dask runs whatever task a connected client submits, so anyone who can reach
a scheduler can run code as its workers' user. The LocalCluster started here listens
on 127.0.0.1 only (other machines cannot reach it, but other local users and processes
can); without ``security`` its traffic is plain TCP. Pass ``security=True`` for TLS
with a temporary self-signed certificate (``distributed.Security.temporary()``), or a
:class:`distributed.Security` with your certificates; for a scheduler address give the
``security`` that scheduler requires (e.g. ``tls://`` with client certificates). See
the manual page "Files, caches, threads, clusters" (docs/safety.md).
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING, Any

from .._validation import require_extra
from ..exceptions import InvalidParameterError

if TYPE_CHECKING:
    from distributed import Client

__all__ = ["WORKER_ENV", "client_imap", "client_map", "dask_client", "worker_count"]

WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""Set in the processes of a LocalCluster the sweep starts: one BLAS thread per worker
(measured on the inverted pendulum's adaptive run: 0.51 s instead of 2.2 s when other
jobs share the cores; :func:`~nimc_toolbox.experiments.sweeps._tasks.run_batch` also
limits the pools of a worker it did not start)."""


@contextlib.contextmanager
def dask_client(
    client: Client | str | None, workers: int | None, *, security: Any = None
) -> Iterator[Client]:
    """The client to run on: ``client`` itself, one on an address, or a new LocalCluster.

    Parameters
    ----------
    client : distributed.Client, str or None
        A client (used as it is, left open), a scheduler address such as
        ``"tcp://10.0.0.5:8786"`` (connected, closed afterwards), or None: a
        :class:`distributed.LocalCluster` on 127.0.0.1 with ``workers`` single-threaded
        worker processes, the scheduler's HTTP endpoint on a free loopback port and
        :data:`WORKER_ENV` in the workers' environment, closed afterwards.
    workers : int or None
        Worker processes of a new LocalCluster (default: the number of cores).
    security : bool, distributed.Security or None, optional
        Passed to the LocalCluster (``True``: TLS with temporary credentials) or to the
        client that connects to an address; ignored for a ``Client`` given as it is
        (its connection is already made).
    """
    distributed = require_extra("distributed", "sweep", "running on Dask")
    if not (security is None or isinstance(security, bool | distributed.Security)):
        raise InvalidParameterError(
            f"security must be None, True/False or a distributed.Security, got {security!r}"
        )
    if security is True:
        security = distributed.Security.temporary()
    elif security is False:
        security = None
    if isinstance(client, distributed.Client):
        yield client
        return
    if isinstance(client, str):
        remote = distributed.Client(client, timeout="20s", security=security)
        try:
            yield remote
        finally:
            remote.close()
        return
    if client is not None:
        raise InvalidParameterError(
            f"client must be None, 'serial', a scheduler address or a distributed.Client, "
            f"got {client!r}"
        )
    n = (os.cpu_count() or 1) if workers is None else workers
    cluster = distributed.LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
        env=dict(WORKER_ENV),
        silence_logs=logging.ERROR,
        **({} if security is None else {"security": security, "protocol": "tls://"}),
    )
    try:
        local = distributed.Client(cluster, security=security)
        try:
            yield local
        finally:
            local.close()
    finally:
        cluster.close()


def worker_count(client: Client) -> int:
    """Threads the cluster has (at least 1, for a cluster whose workers are still coming).

    Parameters
    ----------
    client : distributed.Client

    Returns
    -------
    int
    """
    return max(1, sum(client.nthreads().values()))


def client_map(client: Client) -> Callable[[Callable[[Any], Any], Iterable[Any]], list[Any]]:
    """``map(f, items)`` on ``client``: every item a task, results in the items' order.

    Parameters
    ----------
    client : distributed.Client
        Where the tasks run.

    Returns
    -------
    callable
        ``(f, items) -> list``, the signature of ``scipy.optimize.differential_evolution``'s
        ``workers`` (``f`` and the items are pickled with cloudpickle).
    """
    imap = client_imap(client)
    return lambda f, items: list(imap(f, items))


def client_imap(
    client: Client,
) -> Callable[..., Iterator[Any]]:
    """Like :func:`client_map`, but yields each result (in the items' order) once it is in.

    Every item is submitted at once; a progress display fed by the iterator moves as
    the results arrive. Like the builtin ``map`` it takes several iterables (zipped);
    futures among their items (e.g. from ``client.scatter``) are resolved on the worker,
    so a large object shared by many tasks travels once.

    Parameters
    ----------
    client : distributed.Client
        Where the tasks run.

    Returns
    -------
    callable
        ``(f, *iterables) -> iterator``.
    """

    def mapper(f: Callable[..., Any], *iterables: Iterable[Any]) -> Iterator[Any]:
        futures = client.map(f, *[list(it) for it in iterables], pure=False)
        try:
            for future in futures:
                yield future.result()
        finally:
            client.cancel(futures)

    return mapper
