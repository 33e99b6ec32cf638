"""Worker processes that end with the block that started them, however it ends.

`concurrent.futures.ProcessPoolExecutor` used as a context manager waits, on leaving, for every task
submitted, the queued ones included. A Ctrl-C at a terminal also reaches the workers (they share its
process group), but a SIGTERM sent to the parent alone, which is how a job stops the commands it runs,
does not: agc-record, stopped so by `swinplus-pipeline`, waited for its queued episodes until the job
killed it, and its two workers then recorded on, orphaned. `worker_pool` cancels the queued tasks and
terminates the running ones when its block ends in an error or an interruption."""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any


@contextmanager
def worker_pool(
    workers: int, initializer: Callable[..., None] | None = None, initargs: tuple[Any, ...] = ()
) -> Iterator[ProcessPoolExecutor]:
    """A pool of `workers` spawned processes (the caller may hold threads, which fork would copy). On
    leaving normally it waits for them; on an exception, KeyboardInterrupt included, the tasks not
    yet started are cancelled and the workers terminated, and the exception goes on once they have
    ended, so nothing a worker was writing changes after that."""
    pool = ProcessPoolExecutor(
        workers, mp_context=multiprocessing.get_context("spawn"), initializer=initializer, initargs=initargs
    )
    try:
        yield pool
    except BaseException:
        end_workers(pool)
        raise
    finally:
        pool.shutdown(wait=True)


def end_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel `pool`'s tasks not yet started, terminate its workers and wait until they have ended."""
    # Python 3.14 has `terminate_workers`; before it the workers are only in `_processes`, which
    # `shutdown` clears, so they are taken first.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        proc.terminate()
    for proc in processes:
        proc.join()
