"""Executors: where simulator calls run. The driver submits, collects, and alone writes the store.

An executor maps a function over items and yields ``(index, result)`` pairs as they finish, so
the driver can store each result at once; the driver restores submission order itself, which
keeps results independent of completion order.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterable, Iterator

from qsatnet.errors import QsatnetError


def single_threaded_worker() -> None:
    """Limit this worker process's simulations to one thread: a worker is one core's share, and
    the simulator's own threads would oversubscribe the cores."""
    os.environ["QSATNET_THREADS"] = "1"


class SerialExecutor:
    """Runs every call in this process, in order."""

    workers = 1

    def map_unordered(self, fn: Callable, items: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        for i, item in enumerate(items):
            yield i, fn(*item)

    def close(self) -> None:
        pass


class ProcessExecutor:
    """Runs calls in ``workers`` local processes (fork where available, so JIT code is shared)."""

    def __init__(self, workers: int):
        if workers < 1:
            raise QsatnetError(f"--workers {workers} must be >= 1")
        self.workers = workers
        methods = multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        self._pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=single_threaded_worker
        )

    def map_unordered(self, fn: Callable, items: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        futures = {self._pool.submit(fn, *item): i for i, item in enumerate(items)}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in sorted(done, key=futures.get):
                yield futures[f], f.result()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def make_executor(workers: int = 1):
    """A serial executor for one worker, a process pool otherwise."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise QsatnetError(f"--workers {workers} must be a whole number >= 1")
    return SerialExecutor() if workers == 1 else ProcessExecutor(workers)
