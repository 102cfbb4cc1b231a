"""Independent tasks of :func:`~nimc_toolbox.compare` shared with one forked worker process.

:func:`compare` has one step only the caller runs (the identification of the fuzzy
inverse), tasks that need nothing made after the call started (the NMPC's and the exact
NIMC's runs, each baseline's tuning and runs, the filter report) and late tasks that
need the identified inverse (the fuzzy, adaptive and literal rows). :class:`TaskPool`
forks one worker when the call starts: the worker takes tasks off the list while the
caller identifies; the caller then publishes the inverse (to the worker by pickle)
and both take what is left, the late tasks last. Each task is taken once (a shared
counter under a lock), so every task runs exactly as it would in the caller's
process: the same code on the same inputs (forked; only the late tasks' payload is
pickled), one BLAS thread (:func:`~nimc_toolbox._threads.one_blas_thread`), and only
its result (a :class:`~nimc_toolbox.simulation.SimResult`, a tuning's record) travels
back, by pickle, read by a thread as it comes.

The worker is a ``fork`` of the caller (no start-up imports: about 10 ms) and exists
only for the call. A task that raises in the worker, a result that does not pickle, or
a worker that dies is a :class:`~nimc_toolbox.exceptions.WorkerError` naming the task;
the worker is stopped when the call ends, however it ends (error, Ctrl-C).

Where ``fork`` is not the platform's way (Windows; macOS, where forking a process that
has loaded system frameworks is unsafe), in a daemonic process (which may not have
children) or on one usable core, :func:`default_workers` is 1 and nothing is forked.
(Two processes split the CPU time evenly down to 50-sample comparisons, measured: no
short-run exception; ``benchmarks/README.md``.)
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import queue
import sys
import threading
import traceback
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ..._threads import one_blas_thread
from ...exceptions import WorkerError

__all__ = ["Task", "TaskPool", "default_workers"]


@dataclass(frozen=True)
class Task:
    """One independent piece of work.

    Attributes
    ----------
    name : str
        What it is, as an error names it (e.g. ``"drifted nmpc"``).
    run : callable
        ``run() -> result`` (a late task: ``run(payload) -> result``, see
        :class:`TaskPool`); the result must pickle when a worker runs it.
    """

    name: str
    run: Callable[[], Any]


def usable_cores() -> int:
    """The cores this process may run on (its affinity where the platform says)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def default_workers() -> int:
    """2 where a worker can be forked safely and two cores are usable, else 1."""
    if not sys.platform.startswith("linux"):
        return 1
    if multiprocessing.current_process().daemon:
        return 1
    return 2 if usable_cores() >= 2 else 1


def _claim(counter: Any, owner: Any, n: int, mark: int, limit: int | None = None) -> int | None:
    """Take the next task's index (None when none is left) and mark who took it.

    With ``limit``, an index from ``limit`` on is not taken: -1 says so (a late task,
    whose payload the worker has not yet got).
    """
    with counter.get_lock():
        i = counter.value
        if i >= n:
            return None
        if limit is not None and i >= limit:
            return -1
        counter.value = i + 1
        owner[i] = mark
        return i


def _portable(exc: BaseException) -> BaseException | None:
    """``exc`` if it survives a pickle round trip, else None."""
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        return None
    return exc


def _work(
    tasks: Sequence[Task],
    early: int,
    counter: Any,
    owner: Any,
    conn: Any,
    inbox: Any,
    callers: Sequence[Any],
) -> None:
    """The worker: run tasks until none is left, sending (index, ok, payload, warnings).

    Tasks from ``early`` on are late: the worker takes one only once it has the payload
    the caller publishes (read from ``inbox`` once; empty bytes: the payload does not
    pickle, the late tasks are the caller's). ``callers`` are the caller's pipe ends,
    closed here.
    """
    for end in callers:
        end.close()
    payload: list[Any] = []
    with one_blas_thread():
        while (i := _claim(counter, owner, len(tasks), 1, None if payload else early)) is not None:
            if i == -1:
                try:
                    data = inbox.recv_bytes()
                except EOFError:
                    return
                if not data:
                    return
                payload.append(pickle.loads(data))
                continue
            with warnings.catch_warnings(record=True) as caught:
                try:
                    out = tasks[i].run(*payload) if i >= early else tasks[i].run()
                except BaseException as exc:  # sent to the caller, who raises
                    conn.send_bytes(_failure(i, exc))
                    return
            shown = [_warning(w) for w in caught]
            try:
                message = pickle.dumps((i, True, out, shown))
            except Exception as exc:  # a result that does not pickle
                conn.send_bytes(_failure(i, exc))
                return
            conn.send_bytes(message)


def _failure(i: int, exc: BaseException) -> bytes:
    text = "".join(traceback.format_exception_only(type(exc), exc)).strip()
    return pickle.dumps((i, False, _portable(exc), text))


def _warning(w: warnings.WarningMessage) -> tuple[str, type[Warning], str, int]:
    """A caught warning as plain data (its text, category, where it was raised)."""
    category = w.category if _portable_type(w.category) else UserWarning
    return str(w.message), category, w.filename, w.lineno


def _portable_type(cls: type) -> bool:
    try:
        return pickle.loads(pickle.dumps(cls)) is cls
    except Exception:
        return False


class TaskPool:
    """Tasks shared by the caller's process and ``workers - 1`` forked workers (at most 1).

    Parameters
    ----------
    tasks : sequence of Task
        Taken in this order (longest first balances best).
    workers : int
        1: nothing is forked, :meth:`finish` runs every task here. 2: one worker is
        forked now and starts taking tasks.
    on_result : callable, optional
        ``on_result(index, result)``, called in the caller's process as each result
        arrives (e.g. to move a progress bar).
    late : sequence of Task, optional
        Tasks that need something the caller makes after the fork (compare's
        identified inverse): ``run(payload)``, taken after every task of ``tasks``
        (indices continue theirs) once :meth:`publish` gave the payload; the worker
        receives it by pickle, the caller's own late tasks get the object itself.

    Use as a context manager: leaving it stops a worker still running.
    """

    def __init__(
        self,
        tasks: Sequence[Task],
        workers: int,
        on_result: Callable[[int, Any], None] | None = None,
        late: Sequence[Task] = (),
    ) -> None:
        self.early = len(tasks)
        self.tasks = list(tasks) + list(late)
        self.results: dict[int, Any] = {}
        self._payload: list[Any] = []
        self._outbox: Any = None
        self._queue: queue.Queue[bytes | None] = queue.Queue()
        self._on_result = on_result or (lambda i, out: None)
        self._process: Any = None
        self._conn: Any = None
        ctx = multiprocessing.get_context("fork") if workers > 1 and self.tasks else None
        if ctx is None:
            self._counter, self._owner = _Counter(), [0] * len(self.tasks)
            return
        self._counter = ctx.Value("i", 0)
        self._owner = ctx.Array("b", len(self.tasks))
        receive, send = ctx.Pipe(duplex=False)
        inbox, outbox = ctx.Pipe(duplex=False)
        sys.stdout.flush()
        sys.stderr.flush()
        self._process = ctx.Process(
            target=_work,
            args=(
                self.tasks,
                self.early,
                self._counter,
                self._owner,
                send,
                inbox,
                (receive, outbox),
            ),
            name="nimc-compare-worker",
            daemon=True,
        )
        self._process.start()
        send.close()
        inbox.close()
        self._conn, self._outbox = receive, outbox
        # results are read as they come (a worker never waits on a full pipe)
        self._reader = threading.Thread(target=_drain, args=(receive, self._queue), daemon=True)
        self._reader.start()

    def publish(self, payload: Any) -> None:
        """Give the late tasks their payload (to the worker by pickle); once.

        A payload that does not pickle stays here: the caller runs every late task.
        """
        self._payload = [payload]
        if self._outbox is not None:
            try:
                data = pickle.dumps(payload)
            except Exception:
                data = b""
            # from a thread: the worker reads it only when it reaches a late task
            threading.Thread(target=_send, args=(self._outbox, data), daemon=True).start()

    def __enter__(self) -> TaskPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the worker (if it still runs) and close the pipe."""
        if self._process is not None:
            if self._process.is_alive():
                self._process.terminate()
            self._process.join()
            self._process = None
            self._reader.join(5.0)  # it reads to the end of the worker's pipe
        for conn in (self._conn, self._outbox):
            if conn is not None:
                conn.close()
        self._conn = self._outbox = None

    def poll(self) -> None:
        """Take in the results the worker has sent so far (without waiting)."""
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return
            self._receive(item)

    def finish(self) -> dict[int, Any]:
        """Run the tasks left here, wait for the worker's, and return every result.

        Returns
        -------
        dict of int to object
            ``{task index: result}``, every task.

        Raises
        ------
        WorkerError
            A task failed in the worker, its result did not pickle, or the worker died.
        """
        if len(self.tasks) > self.early and not self._payload:
            raise WorkerError("the late tasks' payload was never published")
        while (i := _claim(self._counter, self._owner, len(self.tasks), 2)) is not None:
            out = self.tasks[i].run(*self._payload) if i >= self.early else self.tasks[i].run()
            self.results[i] = out
            self._on_result(i, out)
            self.poll()
        while len(self.results) < len(self.tasks):
            self._receive(self._queue.get())
        self.close()
        return self.results

    def _receive(self, item: bytes | None) -> None:
        if item is None:  # the worker's end closed: every result it sent came before
            missing = [
                t.name
                for i, t in enumerate(self.tasks)
                if i not in self.results and self._owner[i] == 1
            ]
            if not missing:
                return
            code = None
            if self._process is not None:
                self._process.join(5.0)
                code = self._process.exitcode
            raise WorkerError(
                f"the compare worker process stopped (exit code {code}) before it sent "
                f"the result of {', '.join(missing)}"
            )
        i, ok, payload, text = pickle.loads(item)
        if not ok:
            error = WorkerError(f"the {self.tasks[i].name} task failed in a worker: {text}")
            raise error from payload
        for message, category, filename, lineno in text:  # the worker's warnings, shown here
            warnings.warn_explicit(message, category, filename, lineno)
        self.results[i] = payload
        self._on_result(i, payload)


def _drain(conn: Any, into: queue.Queue[bytes | None]) -> None:
    """Read the worker's messages into ``into`` until its end closes (then None)."""
    try:
        while True:
            into.put(conn.recv_bytes())
    except (EOFError, OSError):
        into.put(None)


def _send(conn: Any, data: bytes) -> None:
    try:
        conn.send_bytes(data)
    except OSError:  # the worker ended: finish says why
        pass


class _Counter:
    """A stand-in for the shared counter when nothing is forked."""

    def __init__(self) -> None:
        self.value = 0
        self._lock = _NoLock()

    def get_lock(self) -> _NoLock:
        return self._lock


class _NoLock:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None
