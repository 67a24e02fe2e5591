"""A run's stored history: frozen iteration records, their one reduction, and the exports.

The round trip runs end to end on a tiny scenario: optimise, export the best design, simulate
the exported TOML, and get the stored rate back to the last digit.
"""

import csv
import dataclasses
import io
import json
import math
import subprocess
import sys
import tomllib

import pytest

from qsatnet.cli import main
from qsatnet.errors import QsatnetError
from qsatnet.runs import history
from qsatnet.runs.driver import OptimizeConfig, optimize, summarize
from qsatnet.runs.store import RunStore
from qsatnet.scenario import OrbitPlane, Scenario
from qsatnet.search.objective import Outcome
from qsatnet.search.space import Design

# 12 satellites over the 100 population stations for 1 hour at 5 min steps: milliseconds a call.
TINY_FLAGS = ["--orbit", "53:12", "--duration-h", "1", "--step-s", "300"]
TINY = Scenario(orbits=(OrbitPlane(53.0, 12),), duration_s=3600.0, step_s=300.0)


def _qsatnet(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "qsatnet", *args], cwd=cwd, capture_output=True, text=True,
        check=False, timeout=600,
    )


# --- records and reduction ------------------------------------------------------------------------
ROWS = [
    # (inclinations, counts, feasible, cached, rate)
    ([10.0, 20.0], [5, 5], False, False, None),
    ([30.0, 40.0], [6, 6], True, False, 2.0),
    ([40.0, 30.0], [6, 6], True, True, 2.0),  # the same design, planes swapped: cached
    ([50.0, 60.0], [0, 12], True, False, 5.0),
    ([70.0, 80.0], [3, 9], True, False, 4.0),
]


def _hand_store(path):
    store = RunStore(path)
    store.open_run("hand", "ga", 2, "population", 0, len(ROWS), {"kind": "optimize"}, [])
    rows = []
    for k, (inc, counts, feasible, cached, rate) in enumerate(ROWS):
        if feasible and not cached:
            key = json.dumps(Design(tuple(inc), tuple(counts), True).cache_key())
            outcome = Outcome(rate, 0.9 + rate / 100, 0.1 * rate, 0.5 + k)
            store.add_simulation("hand", key, inc, counts, outcome)
        rows.append({"iteration": k, "x": inc, "label": None, "inclinations": inc, "counts": counts,
                     "feasible": feasible, "cached": cached, "rate": rate,
                     "score": -1.0 if rate is None else rate})
    store.add_iterations("hand", rows, b"state")
    return store


def test_iterations_are_frozen_and_joined_with_their_simulation(tmp_path):
    with _hand_store(tmp_path / "r.sqlite") as store:
        its = history.load_iterations(store, "hand")
    assert [it.call for it in its] == [None, 1, None, 2, 3]
    assert [it.number for it in its] == [0, 1, 2, 3, 4]
    # The cached iteration carries its design's figures, but no simulator time of its own.
    assert its[2].mean_fidelity == pytest.approx(0.92) and its[2].coverage == pytest.approx(0.2)
    assert its[2].sim_wall_s is None and its[1].sim_wall_s == 1.5
    assert its[0].mean_fidelity is None and its[0].rate_epr_per_s is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        its[1].rate_epr_per_s = 9.0


def test_one_reduction_for_summary_and_report(tmp_path):
    from qsatnet import report

    with _hand_store(tmp_path / "r.sqlite") as store:
        red = history.reduce_run(history.load_iterations(store, "hand"))
        summary = summarize(store, "hand")
        (result,), _ = report.load_results(store)
    assert red.best_rate_epr_per_s == 5.0 and red.first_iteration_of_best == 4
    assert red.first_call_of_best == 2 and red.best_so_far_epr_per_s == (2.0, 5.0, 5.0)
    assert (red.iterations, red.simulator_calls, red.infeasible) == (5, 3, 1)
    assert (summary.best_rate_epr_per_s, summary.first_iteration_of_best) == (5.0, 4)
    assert (summary.simulator_calls, summary.infeasible) == (3, 1)
    assert summary.best_counts == [0, 12] == result.best_counts
    assert result.best_so_far_epr_per_s == list(red.best_so_far_epr_per_s)
    assert result.best == red.best


def test_iterations_csv_has_every_iteration_exactly(tmp_path):
    with _hand_store(tmp_path / "r.sqlite") as store:
        text = history.iterations_csv(history.load_iterations(store, "hand"))
    rows = list(csv.DictReader(io.StringIO(text)))
    assert tuple(rows[0]) == history.CSV_COLUMNS and len(rows) == len(ROWS)
    assert [r["iteration"] for r in rows] == ["1", "2", "3", "4", "5"]
    assert [r["simulator_call"] for r in rows] == ["", "1", "", "2", "3"]
    assert [r["best_so_far_epr_per_s"] for r in rows] == ["", "2.0", "2.0", "5.0", "5.0"]
    assert rows[3]["inclinations_deg"] == "50.0 60.0" and rows[3]["counts"] == "0 12"
    assert rows[0]["feasible"] == "0" and rows[2]["cached"] == "1"
    assert float(rows[4]["mean_fidelity"]) == 0.9 + 4.0 / 100
    assert rows[4]["sim_wall_s"] == "4.5" and rows[2]["sim_wall_s"] == ""
    # The hand-made simulations say nothing of pairs served: empty, never 0.
    assert {r["pairs_served"] for r in rows} == {""} == {r["handovers"] for r in rows}


# --- TOML -----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text", ['plain', 'quote " and \\ back', "tab\tnewline\ncontrol\x01del\x7f", "é ✓ 😀"]
)
def test_toml_strings_round_trip(text):
    assert tomllib.loads(f"k = {history._toml_value('k', text)}")["k"] == text


@pytest.mark.parametrize(
    "value", [0.1 + 0.2, 1e-300, 5e-324, 1.7976931348623157e308, 737.0, 3, True]
)
def test_toml_numbers_round_trip_exactly(value):
    back = tomllib.loads(f"k = {history._toml_value('k', value)}")["k"]
    assert back == value and type(back) is type(value)


def test_design_toml_reads_back_to_the_same_scenario():
    sc = TINY.replace(stations='my "odd" stations.csv', j2=True, altitude_km=550.0 + 1e-9)
    data = sc.to_dict()
    design = Design((0.1 + 0.2, 97.123456789012345, 40.0), (0, 5, 7), True)
    text = history.design_toml(data, design, ("a comment",))
    assert text.startswith("# a comment\n")
    back = Scenario.from_dict(tomllib.loads(text))
    assert back == sc.with_orbits([OrbitPlane(97.123456789012345, 5), OrbitPlane(40.0, 7)])
    with pytest.raises(QsatnetError, match="infeasible"):
        history.design_toml(data, Design((1.0,), (3,), False))
    with pytest.raises(QsatnetError, match="not finite"):
        history.design_toml({**data, "altitude_km": math.inf}, design)


# --- end to end -----------------------------------------------------------------------------------
def test_export_round_trip_and_csv_end_to_end(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    store = str(tmp_path / "s.sqlite")
    assert main(["optimize", "--method", "random", "--orbits", "2", "--budget", "3",
                 "--seed", "4", "--store", store, "--json", *TINY_FLAGS]) == 0
    run = json.loads(capsys.readouterr().out)["run"]
    assert main(["runs", "--store", store, "--run", run, "--export", "best.toml",
                 "--csv", "it.csv"]) == 0
    out = capsys.readouterr()
    assert out.err == ""
    with RunStore(store) as s:
        best = history.reduce_run(history.load_iterations(s, run)).best
    assert best.rate_epr_per_s > 0
    assert f"best rate (exact) {best.rate_epr_per_s!r} EPR pairs/s" in out.out

    # A fresh process that knows nothing but the file.
    sim = _qsatnet("simulate", "--config", "best.toml", "--json", cwd=tmp_path)
    assert sim.returncode == 0, sim.stderr
    got = json.loads(sim.stdout)
    assert got["rate_epr_per_s"] == best.rate_epr_per_s  # every digit
    assert got["mean_fidelity"] == best.mean_fidelity and got["coverage"] == best.coverage
    assert main(["simulate", "--config", "best.toml"]) == 0
    text = capsys.readouterr().out
    assert f"rate          {best.rate_epr_per_s:.1f} EPR pairs/s" in text

    with open(tmp_path / "it.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3
    with RunStore(store) as s:
        stored = s.iterations(run)
    assert [float(r["rate_epr_per_s"]) for r in rows] == [r["rate"] for r in stored]
    assert [r["inclinations_deg"] for r in rows] == [
        " ".join(repr(v) for v in r["inclinations"]) for r in stored
    ]
    assert all(float(r["sim_wall_s"]) > 0 for r in rows if r["simulator_call"])


def test_export_warns_when_the_station_file_changed(tmp_path):
    csv_path = tmp_path / "st.csv"
    csv_path.write_text("name,lat_deg,lon_deg\nParis,48.85,2.35\nLondon,51.5,-0.12\n")
    sc = TINY.replace(stations=str(csv_path))
    with RunStore(tmp_path / "s.sqlite") as store:
        s = optimize(sc, OptimizeConfig("random", 1, budget=1), store, run="r")
        assert history.export_design(store, "r")[1] is None
        csv_path.write_text("name,lat_deg,lon_deg\nParis,48.85,2.35\nRome,41.9,12.5\n")
        text, warning = history.export_design(store, "r")
    assert "no longer holds the stations the run was scored on" in warning
    assert f"stored rate {s.best_rate_epr_per_s!r}" in text


def test_runs_export_errors_are_one_line(tmp_path, capsys):
    store = tmp_path / "s.sqlite"
    with RunStore(store) as s:
        s.open_run("empty", "ga", 1, "population", 0, 5, {"kind": "optimize"}, [])
    cases = [
        (["--export", "x.toml"], "--export needs the run to write: add --run NAME"),
        (["--csv", "x.csv"], "--csv needs the run to write: add --run NAME"),
        (["--run", "nope", "--export", "x.toml"], "no run named 'nope'"),
        (["--run", "empty", "--export", "x.toml"], "holds no feasible design yet"),
        (["--run", "empty", "--csv", str(tmp_path / "no" / "dir.csv")], "cannot write"),
    ]
    for extra, message in cases:
        assert main(["runs", "--store", str(store), *extra]) == 2
        err = capsys.readouterr().err
        assert err.startswith("qsatnet: error: ") and err.count("\n") == 1 and message in err


def test_runs_run_json_names_what_it_wrote(tmp_path, capsys):
    store = tmp_path / "s.sqlite"
    with _hand_store(store):
        pass
    assert main(["runs", "--store", str(store), "--run", "hand", "--csv", str(tmp_path / "i.csv"),
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["written"] == {"iterations": str(tmp_path / "i.csv")}
    assert data["best_rate_epr_per_s"] == 5.0 and data["simulator_calls"] == 3
    assert (tmp_path / "i.csv").read_text().count("\n") == 1 + len(ROWS)
