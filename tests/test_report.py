"""The study report: figure data from a synthetic store, the written files, and no simulation.

The store is filled with made-up rates through the store API, so no test here simulates.
"""

import csv
import dataclasses
import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

from qsatnet import report
from qsatnet.errors import QsatnetError
from qsatnet.runs.store import RunStore
from qsatnet.scenario import BEFORE_SKY
from qsatnet.search.objective import Outcome
from qsatnet.search.space import Design
from qsatnet.stations import population_stations, random_land_stations

N_TOTAL = 12
ALTITUDE_KM = 550.0
SETS = ("population", "random-land")
METHODS = ("bo-lcb", "ga")
SEEDS = (0, 1)
ORBITS = (1, 2)
BUDGET = 40

# A hand-made run: (inclinations, counts, feasible, rate). Calls are the feasible first sightings:
# 2.0, 1.0, 5.0, 4.0 -> best so far 2, 2, 5, 5; the best 5.0 first at call 3, iteration 5.
HAND_RUN = "ga-D2-population-seed0"
HAND_ROWS = [
    ([10.0, 20.0], [5, 5], False, None),
    ([30.0, 40.0], [6, 6], True, 2.0),
    ([30.0, 40.0], [6, 6], True, 2.0),
    ([50.0, 60.0], [4, 8], True, 1.0),
    ([70.0, 80.0], [3, 9], True, 5.0),
    ([10.0, 20.0], [1, 1], False, None),
    ([70.0, 80.0], [3, 9], True, 5.0),
    ([90.0, 100.0], [7, 5], True, 4.0),
]
HAND_BEST_SO_FAR = [2.0, 2.0, 5.0, 5.0]


def _synthetic_rate(inclinations, counts, stations, seed):
    # Smooth in the design so a repeated design repeats its rate, as a real cache would.
    base = sum(c * (1.0 + math.sin(math.radians(i))) for i, c in zip(inclinations, counts))
    return base * (1.0 + 0.1 * seed) * (1.3 if stations == "random-land" else 1.0)


def _config(kind, stations, **extra):
    scenario = {"altitude_km": ALTITUDE_KM, "stations": stations, "station_seed": 0}
    return {"kind": kind, "scenario": scenario, **extra}


def _fidelity(rate):
    # Made up, and distinct per design, so that a join on the wrong simulation shows.
    return 0.9 + 0.001 * (rate % 50.0)


def _coverage(rate):
    return 0.5 + 0.004 * (rate % 100.0)


def _store_run(store, name, method, d, stations, seed, rows, station_list, config, budget=None):
    """Store a run's rows ``(inclinations, counts, feasible, rate)``, marking repeats as cached.

    Simulations are keyed as the driver keys them, so the report can join them.
    """
    store.open_run(name, method, d, stations, seed, budget or len(rows), config, station_list)
    seen, stored = set(), []
    for k, (inc, counts, feasible, rate) in enumerate(rows):
        key = json.dumps(Design(tuple(inc), tuple(counts), feasible).cache_key())
        cached = feasible and key in seen
        if feasible and not cached:
            seen.add(key)
            outcome = Outcome(rate, _fidelity(rate), _coverage(rate), 0.01)
            store.add_simulation(name, key, inc, counts, outcome)
        stored.append(
            {
                "iteration": k,
                "x": inc,
                "label": None,
                "inclinations": inc,
                "counts": counts,
                "feasible": feasible,
                "cached": cached,
                "rate": rate,
                "score": -1.0 if rate is None else rate,
            }
        )
    store.add_iterations(name, stored, b"state")
    store.mark_finished(name)


def _random_rows(rng, d, stations, seed):
    rows = []
    for _ in range(BUDGET):
        if rows and rng.random() < 0.2:
            rows.append(rows[rng.integers(len(rows))])
            continue
        inc = [float(v) for v in rng.integers(0, 180, d)]
        counts = [int(v) for v in rng.multinomial(N_TOTAL, [1.0 / d] * d)]
        if rng.random() < 0.15:
            counts[0] += 1  # off the budget of satellites: penalised, not simulated
        feasible = sum(counts) == N_TOTAL
        rate = _synthetic_rate(inc, counts, stations, seed) if feasible else None
        rows.append((inc, counts, feasible, rate))
    return rows


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A store with two station sets, D in {1, 2}, two methods, two seeds and the baselines.

    Returns:
        ``(out_dir, rows_by_run, station_lists)``.
    """
    out = tmp_path_factory.mktemp("study")
    lists = {
        "population": population_stations().to_records(),
        "random-land": random_land_stations(20, seed=3).to_records(),
    }
    rng = np.random.default_rng(7)
    rows_by_run = {}
    with RunStore(out / "runs.sqlite") as store:
        for stations in SETS:
            for d in ORBITS:
                for method in METHODS:
                    for seed in SEEDS:
                        name = f"{method}-D{d}-{stations}-seed{seed}"
                        rows = (
                            HAND_ROWS if name == HAND_RUN else _random_rows(rng, d, stations, seed)
                        )
                        rows_by_run[name] = rows
                        _store_run(
                            store,
                            name,
                            method,
                            d,
                            stations,
                            seed,
                            rows,
                            lists[stations],
                            _config("optimize", stations, method=method, n_planes=d),
                        )
            bf = [
                ([float(i)], [N_TOTAL], True, _synthetic_rate([i], [N_TOTAL], stations, 0))
                for i in range(180)
            ]
            name = f"brute-force-{stations}"
            rows_by_run[name] = bf
            _store_run(
                store,
                name,
                "brute-force",
                1,
                stations,
                0,
                bf,
                lists[stations],
                _config("brute-force", stations, n_total=N_TOTAL, step_deg=1.0),
            )
            eq = [
                ([0.0, 180.0], [6, 6], True, 3.0),
                ([60.0, 120.0], [6, 6], True, 7.0),
                ([45.0, 135.0], [6, 6], True, 6.0),
            ]
            name = f"equispaced-D2-{stations}"
            rows_by_run[name] = eq
            _store_run(
                store,
                name,
                "equispaced",
                2,
                stations,
                0,
                eq,
                lists[stations],
                _config("equispaced", stations, n_total=N_TOTAL, n_planes=2),
            )
        # Label the equispaced trials as the driver does.
        store._db.execute(
            "UPDATE evaluations SET label = CASE iteration WHEN 0 THEN 'endpoints' "
            "WHEN 1 THEN 'interior' ELSE 'mid' END WHERE run LIKE 'equispaced%'"
        )
        store._db.commit()
    return out, rows_by_run, lists


@pytest.fixture(scope="module")
def results(study):
    out, _, _ = study
    with RunStore(out / "runs.sqlite") as store:
        return report.load_results(store)


def _refuse(*args, **kwargs):
    raise AssertionError("the report must not simulate")


@pytest.fixture(scope="module")
def written(study):
    """The synthetic store's report, written while the simulator and the scheduler refuse to run."""
    import qsatnet.schedule
    import qsatnet.simulation

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(qsatnet.simulation, "simulate", _refuse)
        mp.setattr(qsatnet.schedule, "schedule", _refuse, raising=False)
        return report.write_report(study[0])


def _best(rows):
    rates = [r for _, _, _, r in rows if r is not None]
    return max(rates) if rates else None


# --- stored results ---------------------------------------------------------------------------------
def test_reduce_matches_hand_computation(results):
    runs, _ = results
    r = next(r for r in runs if r.name == HAND_RUN)
    assert r.best_so_far_epr_per_s == HAND_BEST_SO_FAR
    assert r.simulator_calls == 4 and r.iterations == 8
    assert r.first_call_of_best == 3 and r.first_iteration_of_best == 5
    assert r.best_rate_epr_per_s == 5.0
    assert r.best_inclinations_deg == [70.0, 80.0] and r.best_counts == [3, 9]


def test_reduce_agrees_with_driver_summary(study, results):
    from qsatnet.runs.driver import summarize

    runs, _ = results
    with RunStore(study[0] / "runs.sqlite") as store:
        for r in runs:
            s = summarize(store, r.name)
            assert r.best_rate_epr_per_s == s.best_rate_epr_per_s
            assert r.best_inclinations_deg == s.best_inclinations_deg
            assert r.simulator_calls == s.simulator_calls
            assert r.first_iteration_of_best == s.first_iteration_of_best
            assert r.iterations == s.iterations


def test_best_so_far_is_monotone_and_ends_at_best(results):
    for r in results[0]:
        curve = np.array(r.best_so_far_epr_per_s)
        assert len(curve) == r.simulator_calls
        assert np.all(np.diff(curve) >= 0)
        assert curve[-1] == r.best_rate_epr_per_s
        # The call that first reached the best is where the curve first attains it.
        assert int(np.argmax(curve == curve[-1])) + 1 == r.first_call_of_best


# --- figure data ------------------------------------------------------------------------------------
def test_rate_by_method_median_min_max(study, results):
    _, rows_by_run, _ = study
    charts = report.rate_by_method(results[0])
    assert sorted(charts) == list(SETS)
    for stations, chart in charts.items():
        assert chart.groups == ["D = 1", "D = 2"]
        assert chart.xlabel == "orbital planes D" and "EPR pairs/s" in chart.ylabel
        assert stations in chart.title
        labels = [s.label for s in chart.series]
        assert labels == ["bo-lcb (median of 2 seeds, range min-max)",
                          "ga (median of 2 seeds, range min-max)",
                          "equispaced (baseline)", "brute-force (baseline)"]
        assert chart.caption.startswith("bar: median of the seeds, whiskers: range min-max")
        for s, method in zip(chart.series[:2], METHODS):
            for g, d in enumerate(ORBITS):
                bests = [
                    _best(rows_by_run[f"{method}-D{d}-{stations}-seed{seed}"]) for seed in SEEDS
                ]
                assert_allclose(s.values[g], np.median(bests), rtol=1e-12)
                assert (s.low[g], s.high[g]) == (min(bests), max(bests))
                assert sorted(s.points[g]) == sorted(bests)
        equi, brute = chart.series[2], chart.series[3]
        assert equi.values == [None, 7.0]
        # One run per bar: no whisker.
        assert equi.low == [None, None] and equi.high == [None, None]
        assert brute.values[1] is None
        assert brute.values[0] == _best(rows_by_run[f"brute-force-{stations}"])


def test_convergence_lines_median_and_band(study, results):
    charts = report.convergence(results[0])
    assert sorted(charts) == sorted((d, s) for d in ORBITS for s in SETS)
    chart = charts[(2, "population")]
    assert chart.xlabel == "simulator calls" and "best-so-far" in chart.ylabel
    assert "D = 2" in chart.title and "population" in chart.title
    assert [line.label for line in chart.lines] == [
        "bo-lcb (median of 2 seeds, range min-max)",
        "ga (median of 2 seeds, range min-max)",
    ]
    assert chart.references == [("equispaced (baseline)", 7.0)]
    by_run = {r.name: r.best_so_far_epr_per_s for r in results[0]}
    other = by_run["ga-D2-population-seed1"]
    ga = chart.lines[1]
    n = max(len(other), len(HAND_BEST_SO_FAR))
    assert ga.x == list(range(1, n + 1))
    # The shorter run holds its final best after its last call.
    pad = [c + [c[-1]] * (n - len(c)) for c in (HAND_BEST_SO_FAR, other)]
    assert_allclose(ga.y, np.median(pad, axis=0), rtol=1e-12)
    assert_allclose(ga.low, np.min(pad, axis=0), rtol=0)
    assert_allclose(ga.high, np.max(pad, axis=0), rtol=0)
    for line in chart.lines:
        assert np.all(np.diff(line.y) >= 0)


def test_convergence_single_seed_has_no_band(results):
    one = [r for r in results[0] if r.seed == 0]
    line = report.convergence(one)[(1, "population")].lines[0]
    assert line.label == "bo-lcb (1 seed)" and line.low is None and line.high is None
    assert report.convergence(one)[(1, "population")].caption == ""


def test_five_orbit_comparison_falls_back_to_largest_d(results):
    chart = report.five_orbit_comparison(results[0])
    assert chart.groups == list(SETS)
    assert "D = 2" in chart.title and "no D = 5" in chart.title
    assert [s.label for s in chart.series] == [
        "bo-lcb (median of 2 seeds, range min-max)", "ga (median of 2 seeds, range min-max)",
        "equispaced (baseline)"]
    assert chart.series[2].values == [7.0, 7.0]


def test_five_orbit_comparison_at_five(results):
    runs = [r for r in results[0] if r.orbits == 2]
    runs = [dataclasses.replace(r, orbits=5) for r in runs]
    chart = report.five_orbit_comparison(runs)
    assert "D = 5" in chart.title and "largest" not in chart.title


def test_first_call_of_best(results):
    charts = report.first_call_of_best(results[0])
    chart = charts["population"]
    assert chart.groups == ["D = 1", "D = 2"] and chart.ylabel == "first call of the final best"
    ga = next(s for s in chart.series if s.label.startswith("ga "))
    calls = {r.name: r.first_call_of_best for r in results[0]}
    pair = [calls[HAND_RUN], calls["ga-D2-population-seed1"]]
    assert 3 in ga.points[1] and sorted(ga.points[1]) == sorted(pair)
    assert ga.values[1] == np.median(pair) and (ga.low[1], ga.high[1]) == (min(pair), max(pair))
    assert [s.label for s in chart.series] == [
        f"{m} (median of 2 seeds, range min-max)" for m in METHODS]


def test_station_maps(study):
    maps = report.station_maps(study[2])
    assert sorted(maps) == list(SETS)
    assert len(maps["population"].station_lat_deg) == 100
    assert len(maps["random-land"].station_lon_deg) == 20
    assert "random-land" in maps["random-land"].title and maps["population"].tracks == []


def test_track_maps_use_best_optimizer_design(study, results):
    _, rows_by_run, _ = study
    maps = report.track_maps(results[0], study[2])
    assert sorted(maps) == sorted((s, d) for s in SETS for d in ORBITS)
    for (stations, d), m in maps.items():
        names = [f"{meth}-D{d}-{stations}-seed{seed}" for meth in METHODS for seed in SEEDS]
        best = max(_best(rows_by_run[n]) for n in names)
        run = next(r for r in results[0] if r.name in names and r.best_rate_epr_per_s == best)
        planes = [(i, c) for i, c in zip(run.best_inclinations_deg, run.best_counts) if c > 0]
        assert [t.label for t in m.tracks] == [f"{i:.1f} deg, {c} sats" for i, c in planes]
        for t, (inc, count) in zip(m.tracks, planes):
            assert len(t.sat_lat_deg) == count
            lat = np.array(t.lat_deg)
            # A circular orbit's ground track reaches latitude min(i, 180 - i); 30 s steps land
            # within a fraction of a degree of the peak.
            assert_allclose(np.nanmax(np.abs(lat)), min(inc, 180.0 - inc), atol=0.5)
            lon = np.array(t.lon_deg)
            ok = ~np.isnan(lon)
            assert np.all(np.abs(np.diff(lon)[ok[1:] & ok[:-1]]) < 180.0)


def test_ground_track_breaks_at_antimeridian():
    tracks = report.ground_tracks([53.0], [4], ALTITUDE_KM)
    (t,) = tracks
    lon = np.array(t.lon_deg)
    assert np.isnan(lon).sum() >= 3  # three periods cross the antimeridian at least three times
    assert t.label == "53.0 deg, 4 sats" and len(t.sat_lon_deg) == 4
    # At t = 0 the first satellite sits on the ascending node at RAAN 0: lon 0, lat 0.
    assert_allclose([t.sat_lat_deg[0], t.sat_lon_deg[0]], [0.0, 0.0], atol=1e-9)
    assert report.ground_tracks([30.0, 60.0], [5, 0], ALTITUDE_KM)[0].label == "30.0 deg, 5 sats"


# --- files ------------------------------------------------------------------------------------------
def test_every_file_written_and_nonempty(study, written):
    out = study[0]
    names = {p.name for p in written.paths}
    expected = {"five_orbits.png", "summary.csv", "report.md", "index.html"}
    for s in SETS:
        expected |= {f"rate_by_method_{s}.png", f"first_call_of_best_{s}.png", f"stations_{s}.png"}
        expected |= {f"convergence_D{d}_{s}.png" for d in ORBITS}
        expected |= {f"tracks_D{d}_{s}.png" for d in ORBITS}
    assert names == expected
    for p in written.paths:
        assert p.parent == out and p.stat().st_size > 0
    for _, png in written.figures:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_index_html_links_every_png_and_is_self_contained(study, written):
    page = written.index_html.read_text(encoding="utf-8")
    srcs = re.findall(r'<img src="([^"]+)"', page)
    assert sorted(srcs) == sorted(p.name for _, p in written.figures)
    assert all((study[0] / s).is_file() for s in srcs)
    assert "<script" not in page and "http" not in page
    # One table per scenario group, each with its header row.
    assert page.count("<tr>") == len(SETS) + len(written_rows(written))


def written_rows(written):
    with open(written.summary_csv, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_summary_csv_one_row_per_cell(study, written):
    rows = written_rows(written)
    assert len(rows) == len(study[1])
    assert {r["run"] for r in rows} == set(study[1])
    hand = next(r for r in rows if r["run"] == HAND_RUN)
    assert hand["method"] == "ga" and hand["stations"] == "population" and hand["D"] == "2"
    assert float(hand["best_rate_epr_per_s"]) == 5.0
    assert hand["inclinations_deg"] == "70.00 80.00" and hand["counts"] == "3 9"
    assert (hand["iterations"], hand["simulator_calls"]) == ("8", "4")
    assert (hand["first_call_of_best"], hand["first_iteration_of_best"]) == ("3", "5")


def test_report_md_has_table_and_figures(written):
    text = written.report_md.read_text(encoding="utf-8")
    for _, p in written.figures:
        assert f"]({p.name})" in text
    assert "first call of best" in text and HAND_RUN in text
    assert "endpoints 3, interior 7, mid 6" in text


# --- no simulation ----------------------------------------------------------------------------------
def test_report_does_not_simulate(written):
    # The fixture wrote the whole report with simulate() and schedule() patched to raise.
    assert all(p.stat().st_size > 0 for p in written.paths)


def test_report_module_never_imports_the_simulator(study, tmp_path):
    (tmp_path / "runs.sqlite").write_bytes((study[0] / "runs.sqlite").read_bytes())
    code = (
        "import sys; from qsatnet.report import write_report; write_report(sys.argv[1]); "
        "bad = [m for m in ('qsatnet.simulation', 'qsatnet.schedule', 'matplotlib.pyplot') "
        "if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)], check=False, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


# --- errors -----------------------------------------------------------------------------------------
def test_missing_store_names_path_and_fix(tmp_path):
    with pytest.raises(QsatnetError, match=r"runs\.sqlite.*qsatnet study --out"):
        report.write_report(tmp_path)
    assert not (tmp_path / "runs.sqlite").exists()


def test_empty_store_is_an_error(tmp_path):
    RunStore(tmp_path / "runs.sqlite").close()
    with pytest.raises(QsatnetError, match="holds no runs"):
        report.write_report(tmp_path)


def test_not_a_store_is_an_error(tmp_path):
    (tmp_path / "runs.sqlite").write_text("not a database")
    with pytest.raises(QsatnetError, match="not a qsatnet run store"):
        report.write_report(tmp_path)


# --- scenario groups ------------------------------------------------------------------------------
TINY_STATIONS = [
    {"name": "a", "lat_deg": 10.0, "lon_deg": 20.0, "altitude_m": 0.0},
    {"name": "b", "lat_deg": -30.0, "lon_deg": 100.0, "altitude_m": 0.0},
    {"name": "c", "lat_deg": 50.0, "lon_deg": -70.0, "altitude_m": 0.0},
]


def _one_run(store, name, rates, station_list=TINY_STATIONS, method="ga", d=1, seed=0, **fields):
    rows = [([10.0 * (k + 1)] * d, [N_TOTAL // d] * d, True, r) for k, r in enumerate(rates)]
    config = {"kind": "optimize", "scenario": {"stations": "population", **fields},
              "method": method, "n_planes": d}
    _store_run(store, name, method, d, "population", seed, rows, station_list, config)


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """One station set, four scenarios: 24 h (stored bare and stored with every default field,
    the same scenario), 2 h, another station list under the same name, another sky."""
    out = tmp_path_factory.mktemp("mixed")
    moved = [dict(TINY_STATIONS[0], lat_deg=11.0), *TINY_STATIONS[1:]]
    # a scenario stored before the sky fields is the model without a Sun: the same scenario as
    # every default field with the sky fields of that model
    full = {**report._default_scenario(), **BEFORE_SKY}
    with RunStore(out / "runs.sqlite") as store:
        _one_run(store, "day", [3.0, 5.0])
        _one_run(store, "day-all-fields", [4.0], **{**full, "stations": "population"})
        _one_run(store, "two-hours", [9.0], duration_s=7200.0)
        _one_run(store, "moved", [7.0], station_list=moved)
        _one_run(store, "sky", [8.0], sky_radiance_uw_per_cm2_sr_nm=0.01)
    with RunStore(out / "runs.sqlite") as store:
        results, lists = report.load_results(store)
    return out, results, lists


def _group_of(results, name):
    return next(r.group for r in results if r.name == name)


def test_runs_are_grouped_by_whole_scenario(mixed):
    _, results, lists = mixed
    groups = {r.name: r.group for r in results}
    assert groups["day"] == groups["day-all-fields"]
    assert len({groups[n] for n in ("day", "two-hours", "moved", "sky")}) == 4
    assert all(g.startswith("population-") for g in groups.values())
    assert sorted(lists) == sorted(set(groups.values()))
    assert lists[groups["moved"]][0]["lat_deg"] == 11.0


def test_a_run_without_feasible_design_joins_its_scenario(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as store:
        _one_run(store, "fine", [3.0])
        rows = [([10.0], [N_TOTAL + 1], False, None)]  # off the budget: N does not show
        config = {"kind": "optimize", "scenario": {"stations": "population"}, "method": "ga"}
        _store_run(store, "penalised", "ga", 1, "population", 1, rows, TINY_STATIONS, config)
        results, _ = report.load_results(store)
    assert {r.name: r.group for r in results} == {"fine": "population", "penalised": "population"}
    assert {r.n_satellites for r in results} == {N_TOTAL}


def test_runs_of_different_scenarios_are_never_ranked_together(mixed):
    _, results, _ = mixed
    recs = {rec.group: rec for rec in report.recommendations(results)}
    assert len(recs) == 4
    # The 2-hour run's higher rate does not crown the day group.
    assert recs[_group_of(results, "day")].best.name == "day"
    assert recs[_group_of(results, "day")].best.best_rate_epr_per_s == 5.0
    for name in ("two-hours", "moved", "sky"):
        assert recs[_group_of(results, name)].best.name == name
    charts = report.rate_by_method(results)
    assert sorted(charts) == sorted(recs)
    for g, chart in charts.items():
        (ga,) = chart.series
        bests = [r.best_rate_epr_per_s for r in results if r.group == g]
        assert ga.values == [float(np.median(bests))]


def test_only_a_full_day_is_called_day_average(mixed):
    _, results, _ = mixed
    charts = report.rate_by_method(results)
    short = charts[_group_of(results, "two-hours")]
    assert "day-average" not in short.title and "mean rate over 2 h" in short.title
    assert "day-average" in charts[_group_of(results, "day")].title
    conv = report.convergence(results)[(1, _group_of(results, "two-hours"))]
    assert "day-average" not in conv.ylabel and "mean rate over 2 h" in conv.ylabel
    rec = next(
        r for r in report.recommendations(results) if r.group == _group_of(results, "two-hours")
    )
    items = dict(report.recommendation_items(rec))
    assert items["rate"] == "9 EPR pairs/s (mean rate over 2 h)"
    assert "2 h at 30 s steps" in items["scored on"]
    assert any("not a full day" in c for c in rec.caveats)


def test_report_prints_each_groups_scenario_and_never_mixes(mixed):
    out, results, _ = mixed
    files = report.write_report(out)
    text = files.report_md.read_text(encoding="utf-8")
    short = _group_of(results, "two-hours")
    for line in text.splitlines():
        if "day-average" in line:
            assert short not in line and "2 h at" not in line
    sky = next(r for r in results if r.name == "sky")
    assert f"Scenario: {report.group_title(sky)}" in text
    assert "sky_radiance_uw_per_cm2_sr_nm = 0.01" in text
    rows = written_rows(files)
    assert {r["run"]: r["scenario"] for r in rows} == {r.name: r.group for r in results}
    assert text.index("## Recommended constellation") < text.index("## Scenario:")


# --- the recommendation ---------------------------------------------------------------------------
def _eq_rows(rates):
    incs = ([0.0, 180.0], [60.0, 120.0], [45.0, 135.0])
    return [(inc, [6, 6], True, r) for inc, r in zip(incs, rates)]


def _fill_group(store, *, seeds, budget_rows, step_deg, best_counts, d2_best):
    """A one-scenario store with the reference, both naive baselines and ga at D = 1, 2, 3."""
    lists = TINY_STATIONS
    ref = [([30.0, 60.0, 90.0, 120.0, 150.0], [3, 3, 2, 2, 2], True, 4.0)]
    _store_run(store, "reference-population", "reference", 5, "population", 0, ref, lists,
               _config("reference", "population", n_total=N_TOTAL))
    bf = [([float(i)], [N_TOTAL], True, 6.0 if i == 90 else 1.0)
          for i in np.arange(0.0, 180.0, step_deg)]
    _store_run(store, "brute-force-population", "brute-force", 1, "population", 0, bf, lists,
               _config("brute-force", "population", n_total=N_TOTAL, step_deg=step_deg))
    _store_run(store, "equispaced-D2-population", "equispaced", 2, "population", 0,
               _eq_rows([3.0, 6.2, 5.0]), lists,
               _config("equispaced", "population", n_total=N_TOTAL, n_planes=2))
    for seed in seeds:
        for d, best, counts in ((1, 6.5, [N_TOTAL]), (2, d2_best, [6, 6]), (3, 10.0, best_counts)):
            filler = [([5.0 + k % 170] * d, [N_TOTAL // d] * d, True, 1.0 + 1e-3 * k)
                      for k in range(budget_rows - 3)]
            rows = [([10.0] * d, [N_TOTAL // d] * d, True, 2.0),
                    ([10.0] * d, [N_TOTAL // d] * d, True, 2.0),
                    ([40.0 + 10.0 * k for k in range(d)], counts, True, best - 0.1 * seed),
                    *filler]
            _store_run(store, f"ga-D{d}-population-seed{seed}", "ga", d, "population", seed,
                       rows, lists, _config("optimize", "population", method="ga", n_planes=d),
                       budget=budget_rows)


def _recommendation(tmp_path, **kwargs):
    with RunStore(tmp_path / "runs.sqlite") as store:
        _fill_group(store, **kwargs)
        results, lists = report.load_results(store)
    (rec,) = report.recommendations(results, lists)
    return rec, results


def test_recommendation_with_every_caveat(tmp_path):
    rec, results = _recommendation(tmp_path, seeds=(0,), budget_rows=8, step_deg=10.0,
                                   best_counts=[0, 1, 11], d2_best=6.0)
    assert rec.best.name == "ga-D3-population-seed0" and rec.best.best_counts == [0, 1, 11]
    assert rec.reference.name == "reference-population"
    assert rec.best_baseline.name == "equispaced-D2-population"
    assert_allclose(rec.gain_over_reference, 10.0 / 4.0 - 1.0, rtol=1e-15)
    assert_allclose(rec.gain_over_best_baseline, 10.0 / 6.2 - 1.0, rtol=1e-15)
    items = dict(report.recommendation_items(rec))
    assert items["design"] == "D = 3: 40.00 deg x 0, 50.00 deg x 1, 60.00 deg x 11 (RAAN 0)"
    assert items["rate"] == "10 EPR pairs/s (day-average rate)"
    # Fidelity and coverage come from the simulation of that very design.
    assert items["mean fidelity"] == f"{_fidelity(10.0):.5f}"
    assert items["coverage"] == f"{100 * _coverage(10.0):.1f}% of samples"
    assert items["pairs served"].startswith("not stored")
    assert items["gain over the reference"].startswith("+150.0% over the reference design")
    assert "5 planes, 12 satellites" in items["gain over the reference"]
    assert items["gain over the best baseline"].startswith("+61.3% over equispaced")
    # Rows 1-2 repeat one design (one call), the best is row 3: iteration 3, call 2.
    found = "ga, seed 0, iteration 3 (simulator call 2) of run ga-D3-population-seed0"
    assert items["found by"] == found
    assert "3 stations 'population'" in items["scored on"]
    assert "--run ga-D3-population-seed0 --export best.toml" in items["export"]
    caveats = "\n".join(rec.caveats)
    assert "one seed only" in caveats
    assert "budget below the published 1200: searches ran 8 iterations" in caveats
    assert "10 deg grid, coarser than the published 1 deg" in caveats
    assert "it is really a D = 2 design, a D = 1 constellation with 1 lone satellite" in caveats
    below = "the best at D = 2 (6.2 EPR pairs/s, equispaced) is below the best at D = 1 (6.5, ga)"
    assert below in caveats
    assert len(rec.caveats) == 5
    chart = report.rate_by_method(results)["population"]
    assert "10 deg grid" in chart.note
    assert "brute-force (baseline, 10 deg grid)" in [s.label for s in chart.series]
    assert "reference design (baseline)" in [s.label for s in chart.series]


def test_higher_d_below_lower_d_only_where_planes_may_be_empty(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as store:
        _one_run(store, "ga-D1", [6.0])
        _one_run(store, "ga-D2", [5.0], d=2)
        (rec,) = report.recommendations(report.load_results(store)[0])
        assert any("the best at D = 2 (5 EPR pairs/s, ga) is below" in c for c in rec.caveats)
        store._db.execute(
            "UPDATE runs SET config = json_set(config, '$.min_sats', 1) WHERE name = 'ga-D2'"
        )
        store._db.commit()
        (rec,) = report.recommendations(report.load_results(store)[0])
        assert not any("is below" in c for c in rec.caveats)


def test_recommendation_without_caveats(tmp_path):
    rec, results = _recommendation(tmp_path, seeds=(0, 1), budget_rows=1200, step_deg=1.0,
                                   best_counts=[2, 5, 5], d2_best=7.0)
    assert rec.caveats == []
    assert rec.best.name == "ga-D3-population-seed0" and rec.best.seed == 0
    chart = report.rate_by_method(results)["population"]
    assert chart.note == "" and "brute-force (baseline)" in [s.label for s in chart.series]


def test_recommendation_says_when_the_reference_is_not_stored(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as store:
        _one_run(store, "ga-D1-population-seed0", [3.0])
        results, _ = report.load_results(store)
    (rec,) = report.recommendations(results)
    items = dict(report.recommendation_items(rec))
    assert rec.reference is None and rec.gain_over_reference is None
    assert items["gain over the reference"].startswith("not available: the store holds no run")
    assert items["gain over the best baseline"] == "no equispaced or brute-force run stored"


def test_recommended_section_opens_both_pages(tmp_path):
    _recommendation(tmp_path, seeds=(0,), budget_rows=8, step_deg=10.0, best_counts=[0, 1, 11],
                    d2_best=6.0)
    files = report.write_report(tmp_path)
    md = files.report_md.read_text(encoding="utf-8")
    page = files.index_html.read_text(encoding="utf-8")
    first_section = next(ln for ln in md.splitlines() if ln.startswith("## "))
    assert first_section == "## Recommended constellation"
    assert page.index("<h2>Recommended constellation</h2>") < page.index("<img")
    for text in (md, page):
        assert "+150.0% over the reference design" in text and "one seed only" in text
        assert "Note: brute force swept a 10 deg grid" in text


@pytest.mark.parametrize(
    "counts, expected",
    [
        ([6, 6], ""),
        ([0, 12], "degenerate design: of its D = 2 planes, 1 is empty; it is really a D = 1 design"),
        (
            [1, 11],
            (
                "degenerate design: of its D = 2 planes, 1 holds a single satellite; "
                "a D = 1 constellation with 1 lone satellite"
            ),
        ),
        (
            [0, 1, 50, 49, 0],
            (
                "degenerate design: of its D = 5 planes, 2 are empty and 1 holds a single satellite; "
                "it is really a D = 3 design, a D = 2 constellation with 1 lone satellite"
            ),
        ),
        (
            [1, 1],
            (
                "degenerate design: of its D = 2 planes, 2 hold a single satellite; "
                "it has no plane of two or more satellites"
            ),
        ),
    ],
)
def test_degenerate_caveat(counts, expected):
    assert report.degenerate_caveat(counts) == expected
