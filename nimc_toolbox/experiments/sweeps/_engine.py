"""Where a sweep's tasks run (in-process or on Dask) and where their results are kept.

* :func:`run_serial` runs the batches one after the other in this process;
* :func:`run_dask` submits every batch to a ``dask.distributed`` client and hands the
  rows on as batches complete. A worker that dies mid-batch has its batch rescheduled
  by Dask; a batch that keeps killing workers (:class:`distributed.KilledWorker`) is
  split into single tasks, and a single task that still kills its worker is recorded
  as failed. Ctrl-C cancels what is pending;
* :func:`dask_client` yields the client: the one given, one connected to a scheduler
  address, or a :class:`distributed.LocalCluster` on 127.0.0.1 (every port on the
  loopback interface, one single-threaded worker process per core, :data:`WORKER_ENV`
  set) started and closed around the sweep;
* :class:`PartStore` writes each finished batch as one Parquet part (atomically) into
  ``out/parts/`` and reads the parts back, so an interrupted sweep loses at most the
  batches that were running.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..._files import atomic_path
from ..._validation import require_extra
from ...simulation import WORKER_ENV, dask_client, worker_count
from ._tasks import Task, failed_row, frame, run_batch

if TYPE_CHECKING:
    from distributed import Client

__all__ = [
    "WORKER_ENV",
    "PartStore",
    "batches",
    "dask_client",
    "default_batch_size",
    "run_dask",
    "run_serial",
    "worker_count",
]

Rows = list[dict[str, Any]]


def default_batch_size(n_tasks: int, n_workers: int) -> int:
    """Tasks per batch: about 8 batches per worker, at most 32 tasks a batch.

    A task is a closed-loop run of 0.05-2 s; Dask's overhead per batch is a few
    milliseconds, so even one task per batch keeps it small. Batching bounds the
    number of Parquet parts and scheduler round trips; at most 32 tasks a batch keeps
    the work an interruption can lose, and the idle tail at the end, short.
    """
    per = -(-n_tasks // max(1, 8 * n_workers))
    return max(1, min(32, per))


def batches(tasks: Sequence[Task], size: int) -> list[list[Task]]:
    """The tasks dealt round-robin into ``ceil(len / size)`` batches.

    Dealing (task i into batch i mod n) mixes cheap and costly controllers and points
    in every batch; results do not depend on the batching.
    """
    if not tasks:
        return []
    n = -(-len(tasks) // size)
    return [list(tasks[b::n]) for b in range(n)]


class PartStore:
    """The Parquet parts of a sweep's output folder (or nothing, without a folder).

    Parameters
    ----------
    folder : pathlib.Path or None
        ``out/parts``; None keeps nothing.
    schema : mapping of str to str
        :func:`~nimc_toolbox.experiments.sweeps._tasks.columns`.
    """

    def __init__(self, folder: Path | None, schema: Mapping[str, str]) -> None:
        self.folder = folder
        self.schema = dict(schema)
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)

    def load(self, keys: set[str]) -> dict[str, dict[str, Any]]:
        """The stored rows whose task key is in ``keys``, by key.

        Parts that cannot be read, or that lack some of the schema's columns (written
        by another release), are skipped with a warning; their tasks run again.
        """
        found: dict[str, dict[str, Any]] = {}
        if self.folder is None:
            return found
        pd = require_extra("pandas", "sweep", "reading a sweep's results")
        for part in sorted(self.folder.glob("part-*.parquet")):
            try:
                df = pd.read_parquet(part)
            except Exception as exc:  # a damaged part costs its tasks, not the sweep
                warnings.warn(f"skipping unreadable part {part}: {exc}", stacklevel=2)
                continue
            if "task" not in df.columns:
                continue
            df = df[df["task"].isin(keys)]
            missing = set(self.schema) - set(df.columns)
            if len(df) and missing:  # written with other columns (another release)
                warnings.warn(
                    f"part {part.name} lacks the columns {sorted(missing)}: its "
                    f"{len(df)} runs are made again",
                    stacklevel=2,
                )
                continue
            for row in df.to_dict("records"):
                found[row["task"]] = row
        return found

    def write(self, rows: Rows) -> Path | None:
        """Write one batch's rows as a part; returns its path (None without a folder)."""
        if self.folder is None or not rows:
            return None
        keys = "".join(sorted(r["task"] for r in rows))
        path = self.folder / f"part-{hashlib.sha256(keys.encode()).hexdigest()[:16]}.parquet"
        with atomic_path(path, overwrite=True) as tmp:
            frame(rows, self.schema).to_parquet(tmp, index=False)
        return path


def run_serial(data: bytes, todo: Sequence[Sequence[Task]], done: Callable[[Rows], None]) -> None:
    """Run the batches in this process, handing each batch's rows to ``done``."""
    for batch in todo:
        done(run_batch(data, batch))


def run_dask(
    client: Client, data: bytes, todo: Sequence[Sequence[Task]], done: Callable[[Rows], None]
) -> None:
    """Run the batches on ``client``'s cluster, handing rows to ``done`` as batches finish.

    Parameters
    ----------
    client : distributed.Client
    data : bytes
        The payload (sent with every batch, so a restarted worker has it too).
    todo : sequence of sequences of Task
    done : callable
        Called in this process with each finished batch's rows.
    """
    pending: dict[Any, list[Task]] = {}

    def submit(batch: Sequence[Task]) -> Any:
        fut = client.submit(run_batch, data, list(batch), pure=False)
        pending[fut] = list(batch)
        return fut

    distributed = require_extra("distributed", "sweep", "a sweep on Dask")
    killed_worker = distributed.KilledWorker
    ac = distributed.as_completed([submit(b) for b in todo])
    try:
        for fut in ac:
            batch = pending.pop(fut)
            try:
                rows = fut.result()
            except killed_worker as exc:
                if len(batch) > 1:  # find the task that kills its worker
                    for t in batch:
                        ac.add(submit([t]))
                    continue
                rows = [failed_row(batch[0], f"KilledWorker: {exc}")]
            except Exception as exc:  # the batch never ran (e.g. a worker cannot load it)
                cause = f"the worker could not run the batch: {type(exc).__name__}: {exc}"
                rows = [failed_row(t, cause[:700]) for t in batch]
            done(rows)
    except BaseException:
        client.cancel(list(pending))
        raise
