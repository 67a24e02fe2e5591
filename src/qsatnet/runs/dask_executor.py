"""A Dask executor: simulator calls on a Dask cluster, local or spread over several machines.

It has the interface of the executors in :mod:`qsatnet.runs.executors` (``workers``,
``map_unordered``, ``close``), so the driver stays the only writer of the run store: workers
compute and return values, the driver stores each one the moment it is yielded.

Failure model:

- A worker that dies mid-task (killed, out of memory, its machine gone) is Dask's business: the
  scheduler hands its tasks to other workers. A task is given up on only after it has been on
  ``distributed.scheduler.allowed-failures`` workers that died; that raises :class:`QsatnetError`.
- A scheduler that goes away mid-run cancels every pending future; :meth:`DaskExecutor.map_unordered`
  then raises :class:`QsatnetError`. Everything already yielded has been stored, so re-running
  the same command resumes where the run stopped.

``distributed`` is imported here only, so the rest of qsatnet works without it.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import signal
import threading
import uuid
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import CancelledError
from typing import Any, Self

from qsatnet.errors import QsatnetError
from qsatnet.runs.executors import single_threaded_worker

# Worker deaths one task may survive before Dask gives up on it. Dask's default is 3; one more,
# because a long study on shared machines loses workers for reasons unrelated to the task.
ALLOWED_FAILURES = 4
# Environment of local worker processes: one thread each. The simulator otherwise starts one
# thread per core in every worker, so N workers would run N x cores threads on N cores. Rates do
# not depend on the thread count. Tasks also set QSATNET_THREADS themselves (see
# :func:`run_single_threaded`), so workers started by hand get the same.
WORKER_ENV = {"QSATNET_THREADS": "1", "OMP_NUM_THREADS": "1"}
# How often, s, a wait for results checks that the client is still connected. The client
# cancels pending futures itself when it sees the connection drop; this covers a scheduler
# that closed its stream cleanly without any future being cancelled.
_POLL_S = 0.5


def run_single_threaded(fn: Callable, *args: Any) -> Any:
    """``fn(*args)`` in a worker limited to one simulator thread (see
    :func:`qsatnet.runs.executors.single_threaded_worker`)."""
    single_threaded_worker()
    return fn(*args)


def dask_setup(worker) -> None:
    """Preload hook of the workers of a ``local:N`` cluster, run in each worker process.

    The terminal sends Ctrl-C to every process of the job; the driver stops the run and closes
    the cluster itself, so a worker ignores it rather than printing its own traceback.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The scheduler of a local cluster lives in the driver process: a worker loses it only when
    # the driver stops or dies, which the driver reports itself in one line.
    logging.getLogger("distributed.worker").addFilter(_not_a_lost_heartbeat)


def _not_a_lost_heartbeat(record: logging.LogRecord) -> bool:
    return "heartbeat" not in record.getMessage().lower()


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


class DaskExecutor:
    """Runs calls as tasks of a Dask cluster.

    Build it with :func:`make_dask_executor`. Each call is one task with its own key, so a design
    submitted again (in a later batch, or by another run on the same cluster) is computed again
    rather than confused with an earlier task; the driver's evaluation cache decides what is
    simulated, not Dask. Several threads may call :meth:`map_unordered` at once (a study drives
    several cells over one executor).

    Attributes:
        workers: worker threads on the cluster when it was connected (for ``local:N``, N). The
            driver uses it as its batch size: one task per thread keeps every thread busy. Workers
            that join later share the work but do not change it.
        address: the scheduler's address.
        client: the ``distributed.Client`` (for diagnostics, e.g. ``client.run(os.getpid)``).

    Args:
        client: a connected ``distributed.Client``.
        cluster: the ``LocalCluster`` the executor started, stopped on :meth:`close`; ``None``
            for an external scheduler, which is left running.
    """

    def __init__(self, client, cluster=None):
        self.client = client
        self._cluster = cluster
        self.address = client.scheduler.address
        self.workers = max(1, sum(client.nthreads().values()))

    def _lost(self, reason: str) -> QsatnetError:
        return QsatnetError(
            f"lost the Dask scheduler at {self.address} ({reason}); everything finished so far "
            "is stored, re-run the same command to resume"
        )

    def _check(self, f, name: str) -> None:
        """Raise for a future that did not finish: the task's own error, or a lost scheduler."""
        from distributed import KilledWorker

        if f.status == "error":
            exc = f.exception()
            if isinstance(exc, KilledWorker):
                tries = getattr(exc, "allowed_failures", ALLOWED_FAILURES) + 1
                raise QsatnetError(
                    f"a task of {name} was on {tries} Dask workers that all died (out of memory?); "
                    "everything finished so far is stored, check the workers' logs and re-run the "
                    "same command to resume"
                ) from None
            raise exc
        if f.status != "finished":
            raise self._lost(f"task {f.status}")

    def map_unordered(self, fn: Callable, items: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        """Run ``fn(*item)`` for every item on the cluster; yield results as tasks finish.

        Args:
            fn: a picklable top-level function (workers import it by name).
            items: tuples of positional arguments.

        Yields:
            ``(index, result)``, each index of ``items`` exactly once, in completion order.

        Raises:
            QsatnetError: the scheduler was lost, or one task killed too many workers.
            Exception: whatever ``fn`` raised on a worker, re-raised here.
        """
        from distributed.comm.core import CommClosedError

        name = getattr(fn, "__name__", "call")
        # Keys unique to this call (a fresh id, then the index): calls from several threads (a
        # study drives cells concurrently) or later batches never share a task. Nothing here is
        # shared between calls but the client, which is thread-safe.
        call = uuid.uuid4().hex
        futures = {}
        finished: queue.SimpleQueue = queue.SimpleQueue()
        try:
            for i, item in enumerate(items):
                key = f"{name}-{call}-{i}"
                try:
                    f = self.client.submit(run_single_threaded, fn, *item, key=key, pure=False)
                except (CommClosedError, OSError) as exc:
                    raise self._lost(_one_line(exc)) from None
                futures[f.key] = (i, f)
                # Callbacks run on a Dask thread; the queue hands finished futures to this one.
                f.add_done_callback(finished.put)
            yielded = set()
            while len(yielded) < len(futures):
                try:
                    done = [finished.get(timeout=_POLL_S)]
                except queue.Empty:
                    if self.client.status != "running":
                        raise self._lost(f"client {self.client.status}") from None
                    continue
                # Take every future that is already done too: one gather for the lot costs about
                # what one result() costs, and that round trip is most of the per-task overhead.
                while True:
                    try:
                        done.append(finished.get_nowait())
                    except queue.Empty:
                        break
                for f in done:
                    self._check(f, name)
                try:
                    results = self.client.gather(done)
                except CancelledError:
                    raise self._lost("task cancelled") from None
                except (CommClosedError, OSError, TimeoutError) as exc:
                    raise self._lost(_one_line(exc)) from None
                for f, result in zip(done, results):
                    i, _ = futures[f.key]
                    if i in yielded:  # a future reports done once; this guards the contract
                        continue
                    yielded.add(i)
                    # Drop our reference at once so the worker can free the result.
                    futures[f.key] = (i, None)
                    yield i, result
        finally:
            # The consumer stopped early or something failed: release what is still pending.
            live = [f for _, f in futures.values() if f is not None and not f.done()]
            if live and self.client.status == "running":
                with contextlib.suppress(Exception):
                    self.client.cancel(live)

    def close(self) -> None:
        """Disconnect; stop the local cluster if this executor started it."""
        # A client whose scheduler is gone logs its failed reconnection as an error while
        # closing; the user has already been told, in one line, that the scheduler was lost.
        log = logging.getLogger("distributed.client")
        level = log.level
        log.setLevel(logging.CRITICAL)
        try:
            with contextlib.suppress(Exception):
                self.client.close(timeout=5)
            if self._cluster is not None:
                with contextlib.suppress(Exception):
                    self._cluster.close(timeout=10)
        finally:
            log.setLevel(level)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _parse_local(spec: str) -> int:
    text = spec[len("local:"):] if spec.startswith("local:") else ""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1 or not text.strip().isdigit():
        raise QsatnetError(
            f"--dask {spec}: the local worker count must be a whole number >= 1, e.g. local:2"
        )
    return n


def make_dask_executor(spec: str, connect_timeout_s: float = 5.0,
                       worker_timeout_s: float = 30.0) -> DaskExecutor:
    """A :class:`DaskExecutor` from a ``--dask`` value.

    Args:
        spec: ``local:N`` starts a cluster of N single-threaded worker processes on this machine
            (stopped by ``close()``); anything else is the address of a running scheduler, e.g.
            ``tcp://host:8786``.
        connect_timeout_s: how long to try reaching a scheduler, s.
        worker_timeout_s: how long to wait for a scheduler with no workers to get one, s.

    Returns:
        A connected executor.

    Raises:
        QsatnetError: a malformed spec, an unreachable scheduler, or one without workers.
    """
    import dask
    from distributed import Client, LocalCluster
    from distributed.comm.addressing import parse_address, parse_host_port

    spec = spec.strip() if isinstance(spec, str) else spec
    if not isinstance(spec, str) or not spec:
        raise QsatnetError(
            f"--dask {spec!r} is empty; give local:N or a scheduler address such as tcp://host:8786"
        )
    if spec == "local" or spec.startswith("local:"):
        n = _parse_local(spec)
        # The scheduler of a LocalCluster runs in this process, so this config reaches it.
        try:
            with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
                cluster = LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                    silence_logs=logging.ERROR, env=WORKER_ENV, preload=[__name__],
                )
        except (OSError, RuntimeError, TimeoutError) as exc:
            # A worker that cannot start (a busy port, no memory, a closed loopback) surfaces
            # as a RuntimeError from the nanny.
            raise QsatnetError(
                f"--dask {spec}: the local cluster did not start ({_one_line(exc)}); free the "
                "port or memory it needs, try fewer workers, or use --workers N instead"
            ) from None
        try:
            client = Client(cluster, timeout=connect_timeout_s, set_as_default=False)
        except Exception:
            cluster.close()
            raise
        return DaskExecutor(client, cluster)
    try:
        # A malformed address fails here, before a half-built client lingers until exit.
        parse_host_port(parse_address(spec)[1])
    except ValueError as exc:
        raise QsatnetError(
            f"--dask {spec} is neither local:N nor a scheduler address such as tcp://host:8786 "
            f"({_one_line(exc)})"
        ) from None
    try:
        client = Client(spec, timeout=connect_timeout_s, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise QsatnetError(
            f"cannot reach the Dask scheduler at {spec}: {_one_line(exc)}; start one with "
            "'dask scheduler' or check the address"
        ) from None
    if not client.nthreads():
        try:
            client.wait_for_workers(1, timeout=worker_timeout_s)
        except (OSError, TimeoutError) as exc:
            client.close()
            raise QsatnetError(
                f"the Dask scheduler at {spec} has no workers after {worker_timeout_s:g} s "
                f"({_one_line(exc)}); start some with 'dask worker {spec} --nworkers N --nthreads 1'"
            ) from None
    return DaskExecutor(client)
