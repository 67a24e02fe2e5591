"""The study grid: cells, resumption cell by cell, the CLI end to end on a tiny grid."""

import dataclasses

import pytest

from qsatnet.cli import main
from qsatnet.errors import QsatnetError
from qsatnet.runs.store import RunStore
from qsatnet.scenario import OrbitPlane, Scenario
from qsatnet.study import Cell, StudyConfig, cells, run_study

TINY = Scenario(orbits=(OrbitPlane(53.0, 12),), duration_s=3600.0, step_s=300.0)


def test_grid_cells():
    cfg = StudyConfig(stations=("population",), orbits=(1, 2), methods=("ga", "random"), seeds=2)
    grid = cells(cfg)
    assert grid[0] == Cell("population", 5, "reference", 0)
    assert grid[1] == Cell("population", 1, "brute-force", 0)
    assert Cell("population", 2, "equispaced", 0) in grid
    assert sum(not c.is_baseline for c in grid) == 2 * 2 * 2
    assert len(grid) == 1 + 2 + 8
    names = [c.run for c in grid]
    assert names[:3] == ["reference-population", "brute-force-population", "ga-D1-population-seed0"]
    assert "equispaced-D2-population" in names and "random-D2-population-seed1" in names
    # Seed by seed: every cell of seed 0 (baselines included) before any of seed 1.
    seeds = [c.seed for c in grid if not c.is_baseline]
    assert seeds == sorted(seeds)
    assert max(i for i, c in enumerate(grid) if c.is_baseline) < names.index(
        "ga-D1-population-seed1")


def test_quick_preset():
    q = StudyConfig.quick()
    assert q.budget == 60 and q.seeds == 1 and q.orbits == (1, 2, 3, 5)
    assert StudyConfig.quick(budget=10).budget == 10


@pytest.mark.parametrize("kwargs", [{"methods": ("sgd",)}, {"orbits": (0,)}, {"seeds": 0}])
def test_bad_config(kwargs):
    with pytest.raises(QsatnetError):
        StudyConfig(**kwargs)


def test_study_resumes_and_does_not_recompute(tmp_path, monkeypatch):
    cfg = StudyConfig(stations=("population",), orbits=(1, 2), methods=("random",), budget=4,
                      brute_force_step_deg=45.0)
    ticks = []
    first = run_study(tmp_path, cfg, scenario=TINY, progress=lambda d, t, label: ticks.append((d, t)))
    assert ticks[-1] == (1 + 4 + 4 + 4 + 4, 17)  # equispaced: four readings
    with RunStore(tmp_path / "runs.sqlite") as store:
        methods = {"reference", "brute-force", "equispaced", "random"}
        assert {r.method for r in store.runs()} == methods
        assert all(r.status == "finished" for r in store.runs())
    import qsatnet.runs.driver as driver

    monkeypatch.setattr(driver, "simulate_design", lambda *a: (_ for _ in ()).throw(AssertionError))
    again = run_study(tmp_path, cfg, scenario=TINY)
    assert [s.best_rate_epr_per_s for s in again] == [s.best_rate_epr_per_s for s in first]


def test_cli_study_and_report(tmp_path, capsys):
    out = tmp_path / "st"
    code = main(["study", "--out", str(out), "--stations", "population", "--orbits", "1",
                 "--methods", "random", "--budget", "2", "--quick"])
    assert code == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "index.html" in text and (out / "index.html").stat().st_size > 0
    assert (out / "summary.csv").read_text().count("\n") >= 3
    assert main(["report", str(out)]) == 0
    assert main(["report", str(tmp_path / "none")]) == 2
    capsys.readouterr()
    # The same folder without --quick: the stored 10 deg sweep refuses a 1 deg one, and the
    # message names the study's own remedies.
    code = main(["study", "--out", str(out), "--stations", "population", "--orbits", "1",
                 "--methods", "random", "--budget", "2"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("qsatnet: error: ")
    assert "--quick" in err and "another --out" in err
    assert "--run" not in err and "--store" not in err


def test_study_of_another_configuration_names_the_study_remedy(tmp_path):
    cfg = StudyConfig(stations=("population",), orbits=(1,), methods=("random",), budget=2,
                      brute_force_step_deg=10.0)
    run_study(tmp_path, cfg, scenario=TINY)
    with pytest.raises(QsatnetError) as err:
        run_study(tmp_path, dataclasses.replace(cfg, brute_force_step_deg=1.0), scenario=TINY)
    msg = str(err.value)
    assert "cell brute-force-population: a 10 deg brute-force sweep, not 1 deg" in msg
    assert "re-run with --quick" in msg and "another --out" in msg
    assert "--run" not in msg and "--store" not in msg
    with pytest.raises(QsatnetError, match=r"scenario field duration_s\);.*another --out"):
        run_study(tmp_path, cfg, scenario=TINY.replace(duration_s=1800.0))
    with pytest.raises(QsatnetError, match=r"1 point per optimiser step, not 2.*--workers 1"):
        run_study(tmp_path, dataclasses.replace(cfg, batch_size=2), scenario=TINY)


def test_concurrent_cells_same_results(tmp_path):
    from qsatnet.runs.executors import ProcessExecutor

    cfg = StudyConfig(stations=("population",), orbits=(1, 2), methods=("random", "ga"), budget=6,
                      brute_force_step_deg=60.0)
    serial = run_study(tmp_path / "a", cfg, scenario=TINY)
    ex = ProcessExecutor(2)
    try:
        both = run_study(tmp_path / "b", cfg, scenario=TINY, executor=ex, concurrent_cells=2)
    finally:
        ex.close()
    assert [(s.run, s.best_rate_epr_per_s) for s in both] == [(s.run, s.best_rate_epr_per_s) for s in serial]


def test_conflict_names_changed_station_content(tmp_path):
    from qsatnet import study
    from qsatnet.simulation import scenario_stations

    cfg = StudyConfig(stations=("population",), orbits=(1,), methods=("random",), budget=2)
    cell = Cell("population", 1, "random", 0)
    stations = scenario_stations(TINY)
    with RunStore(tmp_path / "r.sqlite") as store:
        stored = store.open_run(
            cell.run, "random", 1, "population", 0, 2,
            {"scenario": study._scenario_identity(TINY), "budget": 2, "batch_size": 1},
            stations.to_records(),
        )
    moved = [dict(r) for r in stations.to_records()]
    moved[0]["lat_deg"] += 1.0
    diffs = study._conflicts(cell, stored, moved, TINY, stations, cfg)
    assert diffs == [("the content of station set 'population'", "another --out")]
    assert study._conflicts(cell, stored, stations.to_records(), TINY, stations, cfg) == []
    err = study._study_conflict(tmp_path, cell, diffs)
    assert "give another --out DIR" in str(err) and "re-run with" not in str(err)


def _refuse(*args):
    raise AssertionError("simulated again")


def test_reference_run_is_the_reference_design_and_resumes(tmp_path, monkeypatch):
    from qsatnet import study
    from qsatnet.simulation import simulate

    with RunStore(tmp_path / "r.sqlite") as store:
        s = study.reference_run(TINY, store)
        identity = (s.run, s.method, s.orbits, s.iterations)
        assert identity == ("reference-population", "reference", 5, 1)
        assert s.best_inclinations_deg == [30.0, 60.0, 90.0, 120.0, 150.0]
        assert s.best_counts == [3, 3, 2, 2, 2]  # N = 12 split as evenly as possible
        expected = simulate(TINY.with_orbits(OrbitPlane(i, c) for i, c in
                                             zip(s.best_inclinations_deg, s.best_counts)))
        assert s.best_rate_epr_per_s == expected.rate_epr_per_s
        # Killed after the simulation was stored, before its iteration: the re-run reads the
        # simulation back and stores the iteration as the call it was.
        store._db.execute("DELETE FROM evaluations WHERE run = 'reference-population'")
        store._db.commit()
        from qsatnet.runs import driver

        monkeypatch.setattr(driver, "simulate_design", _refuse)
        again = study.reference_run(TINY, store)
        assert again.best_rate_epr_per_s == s.best_rate_epr_per_s and again.simulator_calls == 1
        assert store.iterations("reference-population")[0]["cached"] is False


TINY_FLAGS = ["--orbit", "53:12", "--duration-h", "1", "--step-s", "300"]


def test_cli_baseline_reference_is_the_studys_reference_run(tmp_path, capsys, monkeypatch):
    import json

    from qsatnet import study
    from qsatnet.runs import driver

    store = str(tmp_path / "r.sqlite")
    assert main(["baseline", "reference", "--store", store, "--json", *TINY_FLAGS]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["run"] == "reference-population"
    assert got["best"]["inclinations_deg"] == [30.0, 60.0, 90.0, 120.0, 150.0]
    assert got["best"]["counts"] == [3, 3, 2, 2, 2]
    assert [t["label"] for t in got["trials"]] == ["5 planes, 12 satellites"]
    # The study's reference run over the same scenario is that very run: read back, not run.
    monkeypatch.setattr(driver, "simulate_design", _refuse)
    with RunStore(store) as s:
        again = study.reference_run(TINY, s)
        assert [r.name for r in s.runs()] == ["reference-population"]
    assert again.best_rate_epr_per_s == got["best"]["rate_epr_per_s"] > 0
    assert (again.orbits, again.iterations, again.simulator_calls) == (5, 1, 1)


@pytest.mark.parametrize("kind, words", [
    ("brute-force", "baseline brute-force sweeps one plane, so --orbits 3 does not apply"),
    ("reference", "baseline reference is the 5-plane reference design (D = 5), not --orbits 3"),
])
def test_cli_baseline_of_its_own_d_refuses_another(tmp_path, capsys, kind, words):
    store = tmp_path / "r.sqlite"
    code = main(["baseline", kind, "--orbits", "3", "--store", str(store), *TINY_FLAGS])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("qsatnet: error: ")
    assert words in err and "drop --orbits" in err
    with RunStore(store) as s:
        assert s.runs() == []  # refused before any run was opened


def _nudged(stations, by_deg):
    """The stations with every latitude moved by ``by_deg`` (0: one ulp up)."""
    import numpy as np

    from qsatnet.stations import Stations

    lat = np.asarray(stations.lat_deg, dtype=float)
    lat = np.nextafter(lat, np.inf) if by_deg == 0 else lat + by_deg
    records = [dict(r, lat_deg=float(x)) for r, x in zip(stations.to_records(), lat)]
    return Stations.from_records(records, source=stations.source)


def test_study_resumes_on_stored_stations_an_ulp_away(tmp_path, monkeypatch):
    # A random-land draw made on another CPU can differ by an ulp in latitude (NumPy's AVX-512
    # arcsin); the study goes on with the stations its store holds, and simulates nothing twice.
    import qsatnet.runs.driver as driver
    import qsatnet.study as study
    from qsatnet.simulation import scenario_stations

    sc = TINY.replace(station_count=12)
    cfg = StudyConfig(stations=("random-land",), orbits=(1,), methods=("random",), budget=3,
                      brute_force_step_deg=60.0)

    def stop_in_random(done, total, label):
        if "random" in label.split()[-1]:
            raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(study, "scenario_stations", lambda s: _nudged(scenario_stations(s), 0))
        with pytest.raises(KeyboardInterrupt):
            run_study(tmp_path, cfg, scenario=sc, progress=stop_in_random)
    with RunStore(tmp_path / "runs.sqlite") as store:
        stored = store.station_list("reference-random-land")
        assert store.iteration_count("random-D1-random-land-seed0") == 1
    fresh = scenario_stations(sc.replace(stations="random-land")).to_records()
    assert stored != fresh and len(stored) == len(fresh) == 12
    calls = []
    real = driver.simulate_design
    monkeypatch.setattr(driver, "simulate_design", lambda *a: calls.append(a) or real(*a))
    run_study(tmp_path, cfg, scenario=sc)
    assert len(calls) == 2 and all(c[1].to_records() == stored for c in calls)
    with RunStore(tmp_path / "runs.sqlite") as store:
        assert all(store.station_list(r.name) == stored for r in store.runs())
        assert all(r.status == "finished" for r in store.runs())
    # Stations that differ by more than the match (1e-9 deg) are refused as before.
    monkeypatch.setattr(study, "scenario_stations", lambda s: _nudged(scenario_stations(s), 1e-6))
    with pytest.raises(QsatnetError, match="content of station set 'random-land'"):
        run_study(tmp_path, cfg, scenario=sc)
