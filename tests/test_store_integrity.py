"""Run store integrity: run identity (station content), extension, row-for-row resumption after a
failure at every point, store creation, SQLite trouble, read-only stores, one process per run, and
runs that fail before their first iteration."""

import json
import os
import pickle
import socket
import sqlite3
import subprocess
import sys
import threading

import pytest

import qsatnet.runs.store as store_module
from qsatnet.cli import main
from qsatnet.errors import QsatnetError
from qsatnet.runs.driver import OptimizeConfig, optimize
from qsatnet.runs.executors import ProcessExecutor
from qsatnet.runs.store import RunStore, station_digest
from qsatnet.scenario import OrbitPlane, Scenario
from qsatnet.simulation import _cached_stations
from qsatnet.stations import load_stations

STATIONS = [("Vienna", 48.2, 16.37), ("Madrid", 40.42, -3.7), ("Delhi", 28.61, 77.21),
            ("Lima", -12.05, -77.04), ("Tokyo", 35.68, 139.69), ("Nairobi", -1.29, 36.82)]
# 20 satellites, 1 hour in 2-minute steps: a simulator call costs about a millisecond.
SMALL = Scenario(orbits=(OrbitPlane(53.0, 20),), duration_s=3600.0, step_s=120.0)
SMALL_FLAGS = ["--orbit", "53:20", "--duration-h", "1", "--step-s", "120"]


def _write_csv(path, rows=STATIONS, altitude_m=None):
    # A process loads a station file once; each CLI command is a process of its own.
    _cached_stations.cache_clear()
    head = "name,lat_deg,lon_deg" + (",altitude_m" if altitude_m is not None else "")
    lines = [head] + [
        f"{n},{lat},{lon}" + (f",{altitude_m}" if altitude_m is not None else "")
        for n, lat, lon in rows
    ]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def stored_rows(path, run):
    """Every stored row of a run, times aside (wall times, creation and finishing times)."""
    db = sqlite3.connect(path)
    try:
        runs = db.execute(
            "SELECT name, method, orbits, stations, seed, budget, config, station_list, version, "
            "status FROM runs WHERE name = ?", (run,)).fetchall()
        sims = db.execute(
            "SELECT key, inclinations, counts, rate, fidelity, coverage, seq FROM simulations "
            "WHERE run = ? ORDER BY key", (run,)).fetchall()
        evals = db.execute(
            "SELECT * FROM evaluations WHERE run = ? ORDER BY iteration", (run,)).fetchall()
        state = db.execute(
            "SELECT iteration, state FROM optimizer_state WHERE run = ?", (run,)).fetchall()
    finally:
        db.close()
    # Pickles of equal states may differ in their bytes (array layout, memo order): compare the
    # iteration the state follows and the points the optimiser asks next.
    state = [(i, pickle.loads(blob).ask(3).tolist()) for i, blob in state]
    return {"runs": runs, "simulations": sims, "evaluations": evals, "state": state}


def _optimize_argv(store, *extra):
    return ["optimize", "--method", "random", "--orbits", "2", "--store", str(store),
            *SMALL_FLAGS, *extra]


# --- run identity ---------------------------------------------------------------------------


def test_edited_station_csv_does_not_resume(tmp_path, capsys):
    csv = _write_csv(tmp_path / "st.csv")
    store = tmp_path / "r.sqlite"
    argv = _optimize_argv(store, "--stations", csv, "--run", "r")
    assert main(argv + ["--budget", "4"]) == 0
    capsys.readouterr()
    moved = [(n, lat + 0.5 * (n == "Lima"), lon) for n, lat, lon in STATIONS]
    _write_csv(tmp_path / "st.csv", moved)
    assert main(argv + ["--budget", "8"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "differs in: stations" in err
    _write_csv(tmp_path / "st.csv", altitude_m=100.0)  # same places, other altitudes
    assert main(argv + ["--budget", "8"]) == 2
    assert "differs in: stations" in capsys.readouterr().err
    _write_csv(tmp_path / "st.csv")  # the original content again: the run resumes
    assert main(argv + ["--budget", "8"]) == 0
    with RunStore(store, create=False) as s:
        assert s.iteration_count("r") == 8


def test_every_scenario_field_counts(tmp_path):
    with RunStore(tmp_path / "s.sqlite") as store:
        optimize(SMALL, OptimizeConfig("random", 1, budget=2), store, run="r")
        for change in ({"min_elevation_deg": 25.0}, {"altitude_km": 600.0},
                       {"scheduler": "global-greedy"}, {"duration_s": 7200.0}):
            field = next(iter(change))
            with pytest.raises(QsatnetError, match=rf"differs in: scenario\.{field}"):
                optimize(SMALL.replace(**change), OptimizeConfig("random", 1, budget=2), store,
                         run="r")


def test_store_written_before_the_station_digest_still_resumes(tmp_path):
    # Older stores kept the budget in the configuration and had no station digest.
    path = tmp_path / "old.sqlite"
    cfg = OptimizeConfig("ga", 1, budget=6, seed=2)
    with RunStore(path) as store:
        optimize(SMALL, cfg, store, run="r")
    db = sqlite3.connect(path)
    config = json.loads(db.execute("SELECT config FROM runs").fetchone()[0])
    del config["stations_sha256"]
    config["budget"] = 6
    db.execute("UPDATE runs SET config = ?", (json.dumps(config),))
    db.commit()
    db.close()
    with RunStore(path) as store:
        assert store.run("r").stations_sha256 == station_digest(store.station_list("r"))
        s = optimize(SMALL, OptimizeConfig("ga", 1, budget=10, seed=2), store, run="r")
        assert s.iterations == 10
        # The same station set name with other content.
        with pytest.raises(QsatnetError, match="differs in: stations"):
            optimize(SMALL, cfg, store, run="r", stations=load_stations("random-land"))


# --- extension ------------------------------------------------------------------------------


@pytest.mark.parametrize("method, first, total, batch", [
    ("ga", 20, 40, 1), ("ga", 20, 40, 2), ("random", 7, 15, 1), ("bo-lcb", 12, 16, 2),
])
def test_extension_equals_a_run_started_with_the_larger_budget(tmp_path, method, first, total,
                                                               batch):
    ext, fresh = tmp_path / "ext.sqlite", tmp_path / "fresh.sqlite"
    with RunStore(ext) as store:
        a = optimize(SMALL, OptimizeConfig(method, 2, budget=first, seed=1, batch_size=batch),
                     store, run="r")
        assert a.iterations == first and store.run("r").status == "finished"
        b = optimize(SMALL, OptimizeConfig(method, 2, budget=total, seed=1, batch_size=batch),
                     store, run="r")
        assert b.iterations == total
    with RunStore(fresh) as store:
        c = optimize(SMALL, OptimizeConfig(method, 2, budget=total, seed=1, batch_size=batch),
                     store, run="r")
    assert stored_rows(ext, "r") == stored_rows(fresh, "r")
    assert {**b.to_json(), "wall_s": 0} == {**c.to_json(), "wall_s": 0}
    with RunStore(ext) as store:
        info = store.run("r")
        assert info.budget == total and info.status == "finished"


def test_smaller_budget_prints_the_stored_run(tmp_path, capsys):
    store = tmp_path / "r.sqlite"
    assert main(_optimize_argv(store, "--budget", "9", "--json")) == 0
    full = json.loads(capsys.readouterr().out)
    assert main(_optimize_argv(store, "--budget", "3", "--json")) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["iterations"] == 9
    assert {k: v for k, v in again.items() if k != "wall_s"} == {
        k: v for k, v in full.items() if k != "wall_s"}
    with RunStore(store, create=False) as s:
        assert s.runs()[0].budget == 9


# --- row-for-row resumption after a failure at every point ------------------------------------


class _Failure(Exception):
    pass


def _fail_after(monkeypatch, method_name, n):
    """Make RunStore.<method_name> raise right after its n-th call (the call itself completes)."""
    original = getattr(RunStore, method_name)
    calls = [0]

    def wrapper(self, *args, **kwargs):
        out = original(self, *args, **kwargs)
        calls[0] += 1
        if calls[0] == n:
            raise _Failure(f"after {method_name} #{n}")
        return out

    monkeypatch.setattr(RunStore, method_name, wrapper)
    return calls


@pytest.mark.parametrize("workers", [1, 2])
def test_failure_at_every_point_then_resume_stores_the_same_rows(tmp_path, monkeypatch, workers):
    cfg = OptimizeConfig("ga", 2, budget=10, seed=6, batch_size=workers)
    executor = ProcessExecutor(2) if workers == 2 else None
    try:
        ref = tmp_path / "ref.sqlite"
        with RunStore(ref) as store:
            s = optimize(SMALL, cfg, store, run="r", executor=executor)
        expected = stored_rows(ref, "r")
        # After each simulation (mid-batch, and before its batch's iterations are stored), and
        # after some batches' iterations.
        points = [("add_simulation", n) for n in range(1, s.simulator_calls + 1)]
        points += [("add_iterations", n) for n in (1, 3)]
        for method_name, n in points:
            path = tmp_path / f"{method_name}-{n}.sqlite"
            with monkeypatch.context() as m:
                _fail_after(m, method_name, n)
                with RunStore(path) as store, pytest.raises(_Failure):
                    optimize(SMALL, cfg, store, run="r", executor=executor)
            with RunStore(path) as store:
                optimize(SMALL, cfg, store, run="r", executor=executor)
            assert stored_rows(path, "r") == expected, (method_name, n)
    finally:
        if executor is not None:
            executor.close()


# --- store creation ---------------------------------------------------------------------------


def test_failed_creation_leaves_no_store(tmp_path, monkeypatch):
    path = tmp_path / "new.sqlite"

    def interrupted(*args):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(store_module.os, "link", interrupted)
        with pytest.raises(KeyboardInterrupt):
            RunStore(path)
    assert os.listdir(tmp_path) == []
    # A full disk while the new file is initialised: one clear error, nothing left behind.
    real_connect = sqlite3.connect

    def tiny(*args, **kwargs):
        db = real_connect(*args, **kwargs)
        db.execute("PRAGMA max_page_count = 2")
        return db

    with monkeypatch.context() as m:
        m.setattr(store_module.sqlite3, "connect", tiny)
        with pytest.raises(QsatnetError, match="cannot grow.*free disk space"):
            RunStore(path)
    assert os.listdir(tmp_path) == []
    # What a creation killed half-way left (a process that no longer exists) is cleared away.
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    leftover = tmp_path / f".new.sqlite.creating-{socket.gethostname()}-{dead.stdout.strip()}-1"
    leftover.write_bytes(b"SQLite format 3\x00" + bytes(100))
    RunStore(path).close()  # space freed: the store is created
    assert os.listdir(tmp_path) == ["new.sqlite"]
    with RunStore(path, create=False) as store:
        assert store.runs() == []


def test_simultaneous_creations_make_one_store(tmp_path):
    path = tmp_path / "new.sqlite"
    errors = []

    def create():
        try:
            RunStore(path).close()
        except Exception as exc:  # noqa: BLE001 - collected for the assertion below
            errors.append(exc)

    threads = [threading.Thread(target=create) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == [] and os.listdir(tmp_path) == ["new.sqlite"]
    with RunStore(path, create=False) as store:
        assert store.runs() == []


def test_leftover_of_a_failed_creation_is_recreated(tmp_path):
    empty = tmp_path / "empty.sqlite"
    empty.write_bytes(b"")
    # What an older qsatnet killed half-way through its schema left: some tables, no marker.
    half = tmp_path / "half.sqlite"
    db = sqlite3.connect(half)
    db.executescript(store_module._SCHEMA.split(";")[0] + ";" + store_module._SCHEMA.split(";")[1])
    db.close()
    for path in (empty, half):
        with RunStore(path) as store:
            optimize(SMALL, OptimizeConfig("random", 1, budget=2), store, run="r")
        with RunStore(path, create=False) as store:
            assert store.iteration_count("r") == 2


def test_other_files_are_never_replaced(tmp_path):
    # Somebody's SQLite file with only our table names but data in them, or tables of its own.
    data = tmp_path / "data.sqlite"
    db = sqlite3.connect(data)
    db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
    db.execute("INSERT INTO meta VALUES ('owner', 'someone')")
    db.commit()
    db.close()
    text = tmp_path / "notes.sqlite"
    text.write_text("not a database\n" * 100)
    for path in (data, text):
        before = path.read_bytes()
        with pytest.raises(QsatnetError, match="not a qsatnet run store"):
            RunStore(path)
        assert path.read_bytes() == before


def test_runs_on_a_missing_store_is_an_error(tmp_path, capsys):
    path = tmp_path / "missing.sqlite"
    assert main(["runs", "--store", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no run store" in err and str(path) in err
    assert not path.exists()


# --- SQLite trouble ---------------------------------------------------------------------------


def _limit_pages(monkeypatch, extra_pages):
    """Every new store connection may grow the file by ``extra_pages`` pages only."""
    real_connect = sqlite3.connect

    def limited(*args, **kwargs):
        db = real_connect(*args, **kwargs)
        pages = db.execute("PRAGMA page_count").fetchone()[0]
        db.execute(f"PRAGMA max_page_count = {pages + extra_pages}")
        return db

    monkeypatch.setattr(store_module.sqlite3, "connect", limited)


def test_disk_full_mid_run_keeps_what_was_stored(tmp_path, monkeypatch, capsys):
    path = tmp_path / "full.sqlite"
    argv = _optimize_argv(path, "--method", "ga", "--budget", "40", "--run", "r")
    RunStore(path).close()
    with monkeypatch.context() as m:
        _limit_pages(m, 2)
        assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot grow" in err and "re-run" in err
    with RunStore(path, create=False) as store:
        kept = store.iteration_count("r")
        rows = store.iterations("r")
        sims = store.simulations("r")
    assert 0 < kept < 40
    # Every stored iteration's design has its simulation: nothing half-written.
    assert all(r["rate"] is not None for r in rows if r["feasible"]) and sims
    assert main(argv) == 0  # space freed: the run resumes and ends as an uninterrupted one
    capsys.readouterr()
    fresh = tmp_path / "fresh.sqlite"
    assert main(_optimize_argv(fresh, "--method", "ga", "--budget", "40", "--run", "r")) == 0
    assert stored_rows(path, "r") == stored_rows(fresh, "r")


def test_damaged_store_is_one_line(tmp_path, capsys):
    path = tmp_path / "bad.sqlite"
    with RunStore(path) as store:
        optimize(SMALL, OptimizeConfig("random", 1, budget=3), store, run="r")
    raw = bytearray(path.read_bytes())
    page = 4096
    assert len(raw) > 2 * page
    raw[page:] = b"\xa5" * (len(raw) - page)  # every page but the first
    path.write_bytes(bytes(raw))
    for argv in (["runs", "--store", str(path)], _optimize_argv(path, "--budget", "3")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "damaged" in err and str(path) in err


def test_store_locked_too_long_is_one_line(tmp_path, monkeypatch, capsys):
    path = tmp_path / "busy.sqlite"
    RunStore(path).close()
    monkeypatch.setattr(store_module, "BUSY_TIMEOUT_S", 0.2)
    other = sqlite3.connect(path, isolation_level=None)
    other.execute("BEGIN EXCLUSIVE")
    try:
        assert main(_optimize_argv(path, "--budget", "3")) == 2
    finally:
        other.execute("ROLLBACK")
        other.close()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "locked by another process" in err
    assert main(_optimize_argv(path, "--budget", "3")) == 0


def test_read_only_opening_never_writes(tmp_path):
    path = tmp_path / "r.sqlite"
    with RunStore(path) as store:
        optimize(SMALL, OptimizeConfig("random", 1, budget=3), store, run="r")
    before = (path.read_bytes(), path.stat().st_mtime_ns)
    with RunStore(path, create=False) as store:
        assert store.iteration_count("r") == 3
        with pytest.raises(QsatnetError, match="read-only"):
            store.mark_finished("r")
    assert (path.read_bytes(), path.stat().st_mtime_ns) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes read-only files")
def test_read_only_file_and_folder(tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    path = folder / "r.sqlite"
    assert main(_optimize_argv(path, "--budget", "3")) == 0
    capsys.readouterr()
    path.chmod(0o444)
    folder.chmod(0o555)
    try:
        assert main(["runs", "--store", str(path)]) == 0
        assert "3/3" in capsys.readouterr().out
        assert main(_optimize_argv(path, "--budget", "5")) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(path) in err
    finally:
        folder.chmod(0o755)
        path.chmod(0o644)


# --- one process per run ------------------------------------------------------------------------


def test_a_run_is_held_by_one_store_at_a_time(tmp_path, capsys):
    path = tmp_path / "r.sqlite"
    with RunStore(path) as first:
        first.open_run("random-D2-population-seed0", "random", 2, "population", 0, 5,
                       {"kind": "optimize"}, [])
        assert main(_optimize_argv(path, "--budget", "5")) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "held by another process" in err
        assert f"pid {os.getpid()}" in err
        # Other runs of the same store are free.
        assert main(_optimize_argv(path, "--budget", "5", "--seed", "1")) == 0
    capsys.readouterr()
    # Released with its store: the run starts (its stub had no iterations, so it is replaced).
    assert main(_optimize_argv(path, "--budget", "5")) == 0
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".lock")]


def test_status_now_tells_a_held_run_from_a_stopped_one(tmp_path):
    """An unfinished run reads ``running`` while a process holds it and ``stopped`` once none
    does: released (its lock file unlinked), or its process gone (a file naming a dead pid)."""
    path = tmp_path / "r.sqlite"
    name = "random-D2-population-seed0"
    with RunStore(path) as store:
        store.open_run(name, "random", 2, "population", 0, 5, {"kind": "optimize"}, [])
        assert store.status_now(store.run(name)) == "running"
        with RunStore(path) as other:  # another store of this process sees the holder's pid
            assert other.run_is_held(name)
            assert other.status_now(other.run(name)) == "running"
    with RunStore(path) as store:
        info = store.run(name)
        assert info.status == "running" and store.status_now(info) == "stopped"
        lock = store._lock_path(name)
        host = socket.gethostname()
        dead = subprocess.Popen([sys.executable, "-c", "pass"])
        dead.wait()
        for text, held in ((f"pid {dead.pid} on {host}", False), (f"pid {os.getppid()} on {host}",
                           True), (f"pid {dead.pid} on another-{host}", True), ("", True)):
            lock.write_text(text)
            assert store.run_is_held(name) is held, text
            assert store.status_now(info) == ("running" if held else "stopped")
        store.mark_finished(name)
        assert store.status_now(store.run(name)) == "finished"


# --- runs that fail before their first iteration -------------------------------------------------


def test_bad_seed_is_one_line_and_leaves_no_run(tmp_path, capsys):
    path = tmp_path / "r.sqlite"
    for seed in (str(2**64), "-1"):
        assert main(_optimize_argv(path, "--budget", "3", "--run", "mine", "--seed", seed)) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--seed" in err
        assert "2^63" in err or str(2**63 - 1) in err
    assert main(_optimize_argv(path, "--budget", "3", "--run", "mine", "--seed", "1")) == 0


def test_run_that_failed_before_its_first_iteration_does_not_block_its_name(tmp_path,
                                                                             monkeypatch):
    from qsatnet.runs import driver

    def overflow(*args):
        raise OverflowError("math range error")

    path = tmp_path / "r.sqlite"
    with monkeypatch.context() as m:
        m.setattr(driver, "simulate_design", overflow)
        with RunStore(path) as store, pytest.raises(OverflowError):
            optimize(SMALL.replace(altitude_km=3e4), OptimizeConfig("random", 1, budget=3), store,
                     run="mine")
    with RunStore(path) as store:
        s = optimize(SMALL, OptimizeConfig("random", 1, budget=3), store, run="mine")
        assert s.iterations == 3
        assert store.run("mine").config["scenario"]["altitude_km"] == SMALL.altitude_km


# --- batch size ---------------------------------------------------------------------------


def test_ga_run_stores_the_same_rows_for_any_batch_size(tmp_path):
    # 30 iterations span two generations of 25; a batch of 3 would straddle the boundary.
    rows = {}
    for batch in (1, 3):
        path = tmp_path / f"b{batch}.sqlite"
        with RunStore(path) as store:
            optimize(SMALL, OptimizeConfig("ga", 2, budget=30, seed=4, batch_size=batch), store,
                     run="r")
        got = stored_rows(path, "r")
        rows[batch] = (got["evaluations"], got["simulations"])
    assert rows[1] == rows[3]
