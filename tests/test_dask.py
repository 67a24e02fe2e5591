"""Dask executor: same results as serial, worker death, lost or unreachable scheduler, bad specs."""

import json
import logging
import os
import signal
import socket
import sys
import threading
import time

import pytest

distributed = pytest.importorskip("distributed")
cloudpickle = pytest.importorskip("cloudpickle")

from qsatnet.errors import QsatnetError
from qsatnet.runs import driver
from qsatnet.runs.dask_executor import DaskExecutor, make_dask_executor
from qsatnet.runs.driver import OptimizeConfig, optimize
from qsatnet.runs.store import RunStore
from qsatnet.scenario import OrbitPlane, Scenario
from qsatnet.search.objective import simulate_design

# The small scenario of test_runs.py: a simulator call costs milliseconds.
SMALL = Scenario(orbits=(OrbitPlane(53.0, 20),), duration_s=3600.0, step_s=120.0)


def _iterations(store, name):
    return [(r["iteration"], r["x"], r["score"]) for r in store.iterations(name)]


def _serial(tmp_path, cfg):
    with RunStore(tmp_path / "serial.sqlite") as store:
        optimize(SMALL, cfg, store, run="r")
        return _iterations(store, "r")


@pytest.fixture
def by_value():
    """Ship this module's callables to workers by value: worker processes cannot import it."""
    module = sys.modules[__name__]
    cloudpickle.register_pickle_by_value(module)
    yield
    cloudpickle.unregister_pickle_by_value(module)


class _KillOnTicket:
    """simulate_design, except that the call with ticket ``at`` SIGKILLs its own worker process.

    Tickets are files created with O_EXCL, so every call (re-runs included) gets a distinct
    number across worker processes; the dying call writes its pid into its ticket.
    """

    def __init__(self, tickets: str, at: int):
        self.tickets, self.at = tickets, at

    def __call__(self, scenario, stations, design):
        k = 0
        while True:
            try:
                fd = os.open(os.path.join(self.tickets, str(k)), os.O_CREAT | os.O_EXCL | os.O_WRONLY)
                break
            except FileExistsError:
                k += 1
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        outcome = simulate_design(scenario, stations, design)
        if k == self.at:
            os.kill(os.getpid(), signal.SIGKILL)  # the result is computed but never returned
        return outcome


class _Slow:
    """simulate_design after a pause, so that a run lasts long enough to lose its scheduler."""

    def __init__(self, pause_s: float):
        self.pause_s = pause_s

    def __call__(self, scenario, stations, design):
        time.sleep(self.pause_s)
        return simulate_design(scenario, stations, design)


class _Recording:
    """An executor wrapper that records the indices each map_unordered call yielded."""

    def __init__(self, inner):
        self.inner, self.workers, self.calls = inner, inner.workers, []

    def map_unordered(self, fn, items):
        items = list(items)
        seen = []
        self.calls.append((len(items), seen))
        for i, result in self.inner.map_unordered(fn, items):
            seen.append(i)
            yield i, result


def test_local_cluster_ga_equals_serial(tmp_path):
    cfg = OptimizeConfig("ga", 2, budget=25, seed=5, batch_size=2)
    ex = make_dask_executor("local:2")
    try:
        assert isinstance(ex, DaskExecutor) and ex.workers == 2
        with RunStore(tmp_path / "dask.sqlite") as store:
            optimize(SMALL, cfg, store, run="r", executor=ex)
            got = _iterations(store, "r")
    finally:
        ex.close()
    assert len(got) == 25
    assert got == _serial(tmp_path, cfg)


def test_identical_items_are_separate_tasks():
    # Two equal calls in one batch and the same call in a later batch: each gets its own result.
    ex = make_dask_executor("local:1")
    try:
        items = [(SMALL, driver.scenario_stations(SMALL), d) for d in _designs(2)] * 2
        first = dict(ex.map_unordered(simulate_design, items))
        again = dict(ex.map_unordered(simulate_design, items[:1]))
    finally:
        ex.close()
    assert sorted(first) == [0, 1, 2, 3] and sorted(again) == [0]
    assert first[0].rate_epr_per_s == first[2].rate_epr_per_s == again[0].rate_epr_per_s
    assert first[1].rate_epr_per_s == first[3].rate_epr_per_s


def _designs(n):
    from qsatnet.search.space import Design

    return [Design((30.0 + 40.0 * k, 100.0), (10, 10), True) for k in range(n)]


def test_worker_killed_mid_task_run_completes(tmp_path, monkeypatch, by_value):
    budget = 24
    cfg = OptimizeConfig("ga", 2, budget=budget, seed=8, batch_size=2)
    tickets = tmp_path / "tickets"
    tickets.mkdir()
    # The fifth call dies: after the first batches are stored, with a sibling task in flight.
    monkeypatch.setattr(driver, "simulate_design", _KillOnTicket(str(tickets), at=4))
    ex = make_dask_executor("local:2")
    try:
        pids = set(ex.client.run(os.getpid).values())
        rec = _Recording(ex)
        with RunStore(tmp_path / "killed.sqlite") as store:
            optimize(SMALL, cfg, store, run="r", executor=rec)
            got = _iterations(store, "r")
            rows = store.iterations("r")
            calls = store.simulator_calls("r")
    finally:
        ex.close()
    dead = int((tickets / "4").read_text())
    assert dead in pids
    with pytest.raises(ProcessLookupError):
        os.kill(dead, 0)
    # Every index of every batch yielded once; every distinct feasible design stored once.
    assert all(sorted(seen) == list(range(n)) for n, seen in rec.calls)
    keys = {json.dumps([r["inclinations"], r["counts"]]) for r in rows if r["feasible"]}
    assert len(got) == budget and calls == len(keys)
    # The killed task ran again elsewhere: one ticket more than simulations.
    assert len(os.listdir(tickets)) == calls + 1
    monkeypatch.undo()
    assert got == _serial(tmp_path, cfg)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_is_a_quick_error():
    address = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    with pytest.raises(QsatnetError, match="cannot reach the Dask scheduler at tcp://127.0.0.1") as err:
        make_dask_executor(address)
    assert time.perf_counter() - t0 < 15.0
    msg = str(err.value)
    assert "\n" not in msg and address in msg and "dask scheduler" in msg


def test_scheduler_without_workers_is_an_error():
    cluster = distributed.LocalCluster(n_workers=0, dashboard_address=None,
                                       silence_logs=logging.ERROR)
    try:
        with pytest.raises(QsatnetError, match="has no workers.*dask worker"):
            make_dask_executor(cluster.scheduler_address, worker_timeout_s=0.5)
    finally:
        cluster.close()


def test_scheduler_lost_mid_run_then_resume(tmp_path, monkeypatch, by_value):
    budget = 40
    cfg = OptimizeConfig("ga", 2, budget=budget, seed=3, batch_size=2)
    monkeypatch.setattr(driver, "simulate_design", _Slow(0.1))
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.ERROR)
    ex = make_dask_executor(cluster.scheduler_address)
    stored, go = [], threading.Event()
    killer = threading.Thread(target=lambda: (go.wait(60), cluster.close()))
    killer.start()

    def progress(done, total, best):
        stored.append(done)
        if done >= 6:
            go.set()

    path = tmp_path / "lost.sqlite"
    try:
        with RunStore(path) as store:
            with pytest.raises(QsatnetError, match="lost the Dask scheduler at tcp://.*re-run") as err:
                optimize(SMALL, cfg, store, run="r", executor=ex, progress=progress)
            assert "\n" not in str(err.value)
            # Every iteration the driver reported is in the store, and the run is unfinished.
            assert 6 <= store.iteration_count("r") == stored[-1] < budget
            assert store.run("r").status == "running"
    finally:
        go.set()
        killer.join()
        t0 = time.perf_counter()
        ex.close()
        assert time.perf_counter() - t0 < 15.0
    monkeypatch.undo()
    with RunStore(path) as store:
        optimize(SMALL, cfg, store, run="r")  # the same run, resumed serially
        got = _iterations(store, "r")
    assert got == _serial(tmp_path, cfg)


@pytest.mark.parametrize("spec", ["local:0", "local:x", "local:-2", "local:", "local", "",
                                  "local:1.5", "nonsense", "tcp://host-without-port"])
def test_bad_specs(spec):
    with pytest.raises(QsatnetError) as err:
        make_dask_executor(spec)
    assert "\n" not in str(err.value)


def test_ctrl_c_in_a_local_cluster_run_is_one_line(tmp_path):
    import sqlite3
    import subprocess

    store = tmp_path / "c.sqlite"
    argv = [sys.executable, "-m", "qsatnet", "optimize", "--method", "random", "--orbits", "2",
            "--budget", "100000", "--dask", "local:2", "--store", str(store),
            "--orbit", "53:20", "--duration-h", "1", "--step-s", "120"]
    # A session of its own: Ctrl-C reaches every process of the job, as from a terminal.
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.monotonic() + 180
    stored = 0
    while not stored and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
        try:
            db = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
            stored = db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
            db.close()
        except sqlite3.Error:
            pass
    try:
        assert stored, "no iteration stored"
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 130
    # A cold kernel cache adds its one-line notice before the run starts.
    lines = [ln for ln in err.decode().splitlines(keepends=True)
             if not ln.startswith("qsatnet: compiling kernels once")]
    assert lines == ["qsatnet: interrupted; everything finished so far is stored, re-run "
                     "the same command to resume\n"]
