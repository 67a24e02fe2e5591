"""Run store and drivers: storage, resumption after SIGKILL, cache, workers, CLI errors."""

import dataclasses
import json
import os
import signal
import sqlite3
import subprocess
import sys

import pytest
from test_store_integrity import stored_rows

from qsatnet.cli import main
from qsatnet.errors import QsatnetError
from qsatnet.runs.driver import OptimizeConfig, baseline, optimize, summarize
from qsatnet.runs.executors import ProcessExecutor
from qsatnet.runs.store import RunStore
from qsatnet.scenario import OrbitPlane, Scenario

# A small scenario so that a simulator call costs milliseconds: 20 satellites, 1 hour, 2 min steps.
SMALL = Scenario(orbits=(OrbitPlane(53.0, 20),), duration_s=3600.0, step_s=120.0)
SMALL_FLAGS = ["--orbit", "53:20", "--duration-h", "1", "--step-s", "120"]


def _iterations(store, name):
    return [(r["iteration"], r["x"], r["score"]) for r in store.iterations(name)]


def test_optimize_stores_every_iteration_and_config(tmp_path):
    with RunStore(tmp_path / "r.sqlite") as store:
        s = optimize(SMALL, OptimizeConfig("random", 2, budget=12, seed=3), store)
        assert s.iterations == 12 and store.iteration_count(s.run) == 12
        info = store.run(s.run)
        assert info.status == "finished" and info.seed == 3 and info.config["method"] == "random"
        assert info.config["scenario"]["duration_s"] == 3600.0
        assert len(store.station_list(s.run)) == 100
        assert s.simulator_calls + s.infeasible <= 12
        rates = [r["rate"] for r in store.iterations(s.run) if r["rate"] is not None]
        assert s.best_rate_epr_per_s == max(rates)


def test_same_seed_same_run_different_seed_differs(tmp_path):
    with RunStore(tmp_path / "a.sqlite") as a, RunStore(tmp_path / "b.sqlite") as b:
        optimize(SMALL, OptimizeConfig("ga", 2, budget=30, seed=1), a, run="x")
        optimize(SMALL, OptimizeConfig("ga", 2, budget=30, seed=1), b, run="x")
        optimize(SMALL, OptimizeConfig("ga", 2, budget=30, seed=2), b, run="y")
        assert _iterations(a, "x") == _iterations(b, "x")
        assert _iterations(b, "x") != _iterations(b, "y")


def test_cache_reuses_designs(tmp_path):
    # The GA keeps its best individual, so identical designs recur: each is simulated once.
    with RunStore(tmp_path / "c.sqlite") as store:
        s = optimize(SMALL, OptimizeConfig("ga", 1, budget=50, seed=0), store)
        rows = store.iterations(s.run)
        keys = {json.dumps([r["inclinations"], r["counts"]]) for r in rows if r["feasible"]}
        assert s.simulator_calls == len(keys) < 50
        assert any(r["cached"] for r in rows)


def test_finished_run_is_not_recomputed(tmp_path, monkeypatch):
    with RunStore(tmp_path / "f.sqlite") as store:
        first = optimize(SMALL, OptimizeConfig("random", 1, budget=5), store)
        from qsatnet.runs import driver

        def boom(*a, **k):
            raise AssertionError("simulated again")

        monkeypatch.setattr(driver, "simulate_design", boom)
        again = optimize(SMALL, OptimizeConfig("random", 1, budget=5), store)
        assert again.best_rate_epr_per_s == first.best_rate_epr_per_s


def test_reused_name_with_other_config_is_an_error(tmp_path):
    with RunStore(tmp_path / "n.sqlite") as store:
        optimize(SMALL, OptimizeConfig("random", 1, budget=3), store, run="same")
        with pytest.raises(QsatnetError, match="another configuration.*seed"):
            optimize(SMALL, OptimizeConfig("random", 1, budget=3, seed=5), store, run="same")
        with pytest.raises(QsatnetError, match="another configuration.*batch_size"):
            optimize(SMALL, OptimizeConfig("random", 1, budget=3, batch_size=2), store, run="same")
        with pytest.raises(QsatnetError, match="scenario.step_s"):
            optimize(SMALL.replace(step_s=60.0), OptimizeConfig("random", 1, budget=3), store, run="same")


def test_a_run_resumes_only_on_its_demand_csvs_content(tmp_path):
    from qsatnet.simulation import scenario_stations

    names = scenario_stations(SMALL).names
    path = tmp_path / "pairs.csv"
    path.write_text(f"station_a,station_b\n{names[0]},{names[1]}\n")
    sc = SMALL.replace(demand=str(path))
    cfg = OptimizeConfig("random", 1, budget=2)
    with RunStore(tmp_path / "d.sqlite") as store:
        first = optimize(sc, cfg, store, run="pairs")
        assert optimize(sc, cfg, store, run="pairs").best_rate_epr_per_s == first.best_rate_epr_per_s
        path.write_text(f"station_a,station_b\n{names[0]},{names[2]}\n")
        with pytest.raises(QsatnetError, match="differs in: the content of the demand CSV"):
            optimize(sc, cfg, store, run="pairs")
        # A run stored before the digest existed resumes on its path, as it did then.
        config = dict(store.run("pairs").config)
        assert config.pop("demand_sha256")
        store._db.execute("UPDATE runs SET config = ? WHERE name = 'pairs'", (json.dumps(config),))
        store._db.commit()
        assert optimize(sc, cfg, store, run="pairs").iterations == 2
        with pytest.raises(QsatnetError, match="no such file"):
            optimize(sc.replace(demand=str(tmp_path / "gone.csv")), cfg, store, run="gone")
        assert "gone" not in [r.name for r in store.runs()]


def test_not_a_store(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_text("hello, not a database" * 50)
    with pytest.raises(QsatnetError, match="not a qsatnet run store"):
        RunStore(junk)
    other = tmp_path / "other.sqlite"
    db = sqlite3.connect(other)
    db.execute("CREATE TABLE t (a)")
    db.commit()
    db.close()
    with pytest.raises(QsatnetError, match="not a qsatnet run store"):
        RunStore(other)


def test_workers_same_seed_same_result(tmp_path):
    cfg = OptimizeConfig("ga", 2, budget=25, seed=4, batch_size=2)
    ex = ProcessExecutor(2)
    try:
        with RunStore(tmp_path / "p.sqlite") as a, RunStore(tmp_path / "s.sqlite") as b:
            optimize(SMALL, cfg, a, run="r", executor=ex)
            optimize(SMALL, cfg, b, run="r")  # same batch size, serial execution
            assert _iterations(a, "r") == _iterations(b, "r")
    finally:
        ex.close()


def test_a_run_over_every_element_is_the_same_run_for_any_workers_and_when_extended(tmp_path):
    cfg = OptimizeConfig("ga", 2, budget=30, seed=5, batch_size=2, vary=("raan", "altitude", "phase"))
    ex = ProcessExecutor(2)
    try:
        with RunStore(tmp_path / "p.sqlite") as a, RunStore(tmp_path / "s.sqlite") as b:
            full = optimize(SMALL, cfg, a, run="r", executor=ex)
            optimize(SMALL, dataclasses.replace(cfg, budget=12, batch_size=1), b, run="r")
            extended = optimize(SMALL, dataclasses.replace(cfg, batch_size=1), b, run="r")
            assert _iterations(a, "r") == _iterations(b, "r")
            assert full == dataclasses.replace(extended, wall_s=full.wall_s)
            rows = a.iterations("r")
            assert all(len(r["elements"]["raan_deg"]) == 2 for r in rows)
            assert all(400.0 <= h <= 1200.0 for r in rows for h in r["elements"]["altitude_km"])
            assert len(full.best_altitude_km) == 2 and full.best_altitude_km != [550.0, 550.0]
            # another element set is another run, named by what differs
            with pytest.raises(QsatnetError, match="vary"):
                optimize(SMALL, dataclasses.replace(cfg, vary=("raan",)), a, run="r")
    finally:
        ex.close()


def test_baselines(tmp_path):
    with RunStore(tmp_path / "b.sqlite") as store:
        eq = baseline(SMALL, "equispaced", store, n_planes=2)
        labels = [t["label"] for t in eq.trials]
        assert labels == ["endpoints", "interior", "mid", "grid"]
        assert [t["inclinations_deg"] for t in eq.trials] == [
            [0, 180], [60, 120], [45, 135], [0, 90]]
        assert all(t["counts"] == [10, 10] for t in eq.trials)
        assert eq.best_rate_epr_per_s == max(t["rate_epr_per_s"] for t in eq.trials)
        bf = baseline(SMALL, "brute-force", store, step_deg=30.0)
        assert [t["inclinations_deg"][0] for t in bf.trials] == [0, 30, 60, 90, 120, 150]
        assert bf.iterations == 6 and bf.simulator_calls == 6


KILL_SCRIPT = r"""
import sys
from qsatnet.runs.driver import OptimizeConfig, optimize
from qsatnet.runs.store import RunStore
from qsatnet.scenario import OrbitPlane, Scenario
SMALL = Scenario(orbits=(OrbitPlane(53.0, 20),), duration_s=3600.0, step_s=120.0)
from qsatnet.runs.executors import make_executor
def progress(done, total, best):
    print(done, flush=True)
workers = int(sys.argv[4])
executor = make_executor(workers)
with RunStore(sys.argv[1]) as store:
    optimize(SMALL, OptimizeConfig(sys.argv[2], 2, budget=int(sys.argv[3]), seed=7,
                                   batch_size=workers), store,
             run="k", progress=progress, executor=executor)
executor.close()
"""


@pytest.mark.parametrize("method, budget, workers", [("ga", 60, 2), ("bo-ei", 24, 1)])
def test_sigkill_then_resume_equals_uninterrupted(tmp_path, method, budget, workers):
    killed = tmp_path / "killed.sqlite"
    script = [sys.executable, "-c", KILL_SCRIPT, str(killed), method, str(budget), str(workers)]
    proc = subprocess.Popen(script, stdout=subprocess.PIPE, text=True)
    # kill it once it has stored a third of its iterations
    for line in proc.stdout:
        if int(line) >= budget // 3:
            os.kill(proc.pid, signal.SIGKILL)
            break
    proc.wait(timeout=120)
    assert proc.returncode == -signal.SIGKILL
    with RunStore(killed) as store:
        partial = store.iteration_count("k")
        assert budget // 3 <= partial < budget
    # resume with the same command, then compare with an uninterrupted run, row for row
    subprocess.run(script, check=True, capture_output=True, timeout=600)
    fresh = tmp_path / "fresh.sqlite"
    subprocess.run([*script[:3], str(fresh), *script[4:]], check=True, capture_output=True,
                   timeout=600)
    assert stored_rows(killed, "k") == stored_rows(fresh, "k")
    with RunStore(killed) as a, RunStore(fresh) as b:
        assert summarize(a, "k") == summarize(b, "k")


def test_cli_optimize_json_and_runs(tmp_path, capsys):
    store = str(tmp_path / "cli.sqlite")
    code = main(["optimize", "--method", "random", "--orbits", "2", "--budget", "6", "--store", store,
                 "--json", *SMALL_FLAGS])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in ("method", "orbits", "best_rate_epr_per_s", "best_inclinations_deg", "best_counts",
                "iterations", "simulator_calls", "infeasible", "first_iteration_of_best", "wall_s", "run"):
        assert key in data
    assert data["iterations"] == 6 and data["orbits"] == 2
    code = main(["baseline", "equispaced", "--orbits", "2", "--store", store, "--json", *SMALL_FLAGS])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and len(data["trials"]) == 4 and set(data["best"]) == {
        "label", "rate_epr_per_s", "inclinations_deg", "counts", "raan_deg", "altitude_km",
        "phase_deg"}
    assert data["best"]["label"] in ("endpoints", "interior", "mid", "grid")
    assert data["best"]["raan_deg"] == [0.0, 0.0] and data["best"]["altitude_km"] == [550.0, 550.0]
    code = main(["runs", "--store", store])
    out = capsys.readouterr().out
    assert code == 0 and "random-D2-population-seed0" in out and "equispaced" in out and "6/6" in out


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["optimize", "--method", "sgd", "--orbits", "2"], "sgd"),
        (["optimize", "--method", "ga", "--orbits", "0"], "D = 0"),
        (["optimize", "--method", "ga", "--orbits", "2", "--budget", "0"], "--budget 0"),
        (["optimize", "--method", "ga", "--orbits", "2", "--allocation", "fair"], "fair"),
        (["baseline", "equispaced"], "--orbits"),
        (["baseline", "brute-force", "--step-deg", "0"], "step"),
    ],
)
def test_cli_bad_input(argv, fragment, capsys, tmp_path):
    code = main(argv + ["--store", str(tmp_path / "e.sqlite")])
    err = capsys.readouterr().err
    assert code == 2 and fragment in err and err.count("\n") == 1


def test_cli_not_a_store_and_reuse(tmp_path, capsys):
    junk = tmp_path / "junk.sqlite"
    junk.write_text("x" * 4096)
    code = main(["runs", "--store", str(junk)])
    assert code == 2 and "not a qsatnet run store" in capsys.readouterr().err
    store = str(tmp_path / "r.sqlite")
    assert main(["optimize", "--method", "random", "--orbits", "1", "--budget", "2", "--store", store,
                 "--run", "mine", *SMALL_FLAGS]) == 0
    capsys.readouterr()
    code = main(["optimize", "--method", "ga", "--orbits", "1", "--budget", "2", "--store", store,
                 "--run", "mine", *SMALL_FLAGS])
    err = capsys.readouterr().err
    assert code == 2 and "another configuration" in err and err.count("\n") == 1
