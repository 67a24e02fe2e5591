"""The report's spread over seeds (median and range min-max, never the mean) and the protocol
of each run, from small synthetic stores written through the store API (nothing simulates).

Reference: three seeds whose best rates are 1, 2 and 10 EPR pairs/s, and whose final bests came
at calls 1, 2 and 9: their median is 2 in both, their mean (13/3, 4) is not.
"""

import csv
import html

import pytest
from numpy.testing import assert_allclose
from test_report import TINY_STATIONS, _config, _store_run

from qsatnet import report
from qsatnet.runs.store import RunStore

N_TOTAL = 12
# Per seed, the rates of its calls, one distinct design each (no call is cached).
SEED_RATES = {0: [1.0], 1: [0.5, 2.0], 2: [0.1] * 8 + [10.0]}
# Padded with each seed's final best to 9 calls, call by call.
MEDIAN_CURVE = [0.5] + [1.0] * 7 + [2.0]
LOW_CURVE = [0.1] * 8 + [1.0]
HIGH_CURVE = [1.0] + [2.0] * 7 + [10.0]
PAPER_TEXT = "Protocol: paper, the GA and BO variants 'paper' of SPEC.md s.8"
DEFAULT_TEXT = "Protocol: default, qsatnet's variants of SPEC.md s.8"


def _run(store, name, rates, seed=0, d=1, method="ga", stations="population", **config):
    """Store an optimiser run of distinct designs with the given rates; ``config`` adds
    stored fields (``protocol``, ``budget_unit``); leaving them out stores a run as older
    stores have it."""
    rows = [([10.0 * (k + 1)] * d, [N_TOTAL // d] * d, True, r) for k, r in enumerate(rates)]
    full = _config("optimize", stations, method=method, n_planes=d, **config)
    _store_run(store, name, method, d, stations, seed, rows, TINY_STATIONS, full)


@pytest.fixture(scope="module")
def three_seeds(tmp_path_factory):
    """ga at D = 1 over three seeds, beside a one-seed bo-lcb."""
    out = tmp_path_factory.mktemp("spread")
    with RunStore(out / "runs.sqlite") as store:
        for seed, rates in SEED_RATES.items():
            _run(store, f"ga-D1-population-seed{seed}", rates, seed=seed)
        _run(store, "bo-lcb-D1-population-seed0", [3.0, 4.0], method="bo-lcb")
        results, _ = report.load_results(store)
    return out, results


def _series(chart, method):
    return next(s for s in chart.series if s.label.startswith(f"{method} "))


def test_rate_bar_is_the_median_of_three_seeds(three_seeds):
    _, results = three_seeds
    chart = report.rate_by_method(results)["population"]
    ga = _series(chart, "ga")
    assert ga.label == "ga (median of 3 seeds, range min-max)"
    assert_allclose(ga.values, [2.0], rtol=0)  # the mean would be 13/3
    assert (ga.low, ga.high) == ([1.0], [10.0])
    assert sorted(ga.points[0]) == [1.0, 2.0, 10.0]
    assert "median" in chart.caption and "range min-max" in chart.caption
    five = report.five_orbit_comparison(results)  # falls back to D = 1, the largest present
    assert_allclose(_series(five, "ga").values, [2.0], rtol=0)


def test_first_call_of_best_is_the_median_of_three_seeds(three_seeds):
    _, results = three_seeds
    assert sorted(r.first_call_of_best for r in results if r.method == "ga") == [1, 2, 9]
    ga = _series(report.first_call_of_best(results)["population"], "ga")
    assert_allclose(ga.values, [2.0], rtol=0)  # the mean would be 4
    assert (ga.low, ga.high) == ([1.0], [9.0])


def test_convergence_median_over_curves_of_unequal_length(three_seeds):
    _, results = three_seeds
    chart = report.convergence(results)[(1, "population")]
    ga = next(line for line in chart.lines if line.label.startswith("ga "))
    assert ga.label == "ga (median of 3 seeds, range min-max)"
    assert ga.x == list(range(1, 10))
    assert_allclose(ga.y, MEDIAN_CURVE, rtol=0)
    assert_allclose(ga.low, LOW_CURVE, rtol=0)
    assert_allclose(ga.high, HIGH_CURVE, rtol=0)
    assert "median" in chart.caption and "range min-max" in chart.caption


def test_one_seed_has_no_whisker_or_band(three_seeds):
    _, results = three_seeds
    bo = _series(report.rate_by_method(results)["population"], "bo-lcb")
    assert bo.label == "bo-lcb (1 seed)"
    assert bo.values == [4.0] and bo.low == [None] and bo.high == [None]
    line = next(li for li in report.convergence(results)[(1, "population")].lines
                if li.label.startswith("bo-lcb"))
    assert line.label == "bo-lcb (1 seed)" and line.low is None and line.high is None
    alone = [r for r in results if r.method == "bo-lcb"]
    assert report.rate_by_method(alone)["population"].caption == ""
    assert report.convergence(alone)[(1, "population")].caption == ""


def test_median_of_two_seeds_of_a_cell_and_labels_of_unequal_cells():
    assert report._spread([3.0, 1.0]) == (2.0, 1.0, 3.0)
    assert report._spread([5.0]) == (5.0, None, None)
    assert report._spread([]) == (None, None, None)
    assert report.spread_label("ga", [3, 2, 0]) == "ga (median of 2 to 3 seeds, range min-max)"
    assert report.spread_label("ga", [1, 1]) == "ga (1 seed)"
    assert report.spread_label("equispaced (baseline)", [1], baseline=True) == (
        "equispaced (baseline)")


def test_page_says_what_bars_and_bands_are(three_seeds):
    out, _ = three_seeds
    text = report.write_report(out).report_md.read_text(encoding="utf-8")
    assert "Bar: median of the seeds, whiskers: range min-max, dot: each seed." in text
    assert "Line: median of the seeds, band: range min-max" in text
    assert "mean of" not in text


# --- protocols ------------------------------------------------------------------------------------
def _rows(files):
    with open(files.summary_csv, newline="", encoding="utf-8") as f:
        return {r["run"]: r for r in csv.DictReader(f)}


def _table_protocols(md: str) -> dict[str, str]:
    """``{run: protocol}`` from the Markdown run tables."""
    lines = [ln for ln in md.splitlines() if ln.startswith("| ")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    out = {}
    for ln in lines[1:]:
        cells = dict(zip(head, (c.strip() for c in ln.strip("|").split("|"))))
        if cells.get("run") and cells["run"] != "run":
            out[cells["run"]] = cells["protocol"]
    return out


@pytest.mark.parametrize(
    "stored, protocol, text",
    [({}, "default", DEFAULT_TEXT),  # an old store: no key
     ({"protocol": "default"}, "default", DEFAULT_TEXT),
     ({"protocol": "paper"}, "paper", PAPER_TEXT)],
)
def test_protocol_column_and_text(tmp_path, stored, protocol, text):
    with RunStore(tmp_path / "runs.sqlite") as store:
        _run(store, "ga-seed0", [1.0, 2.0], **stored)
        _run(store, "ga-seed1", [3.0], seed=1, **stored)
    files = report.write_report(tmp_path)
    md = files.report_md.read_text(encoding="utf-8")
    with RunStore(tmp_path / "runs.sqlite", create=False) as store:
        results, _ = report.load_results(store)
    assert {r.protocol for r in results} == {protocol}
    assert {r.budget_unit for r in results} == {"iterations"}
    assert {r["protocol"] for r in _rows(files).values()} == {protocol}
    assert _table_protocols(md) == {"ga-seed0": protocol, "ga-seed1": protocol}
    assert f"\n{text}" in md and "Protocols differ" not in md
    assert "Budget counted in simulator calls" not in md
    assert not any("protocols" in c for c in report.recommendations(results)[0].caveats)


def test_mixed_protocols_are_listed_per_group_and_a_caveat(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as store:
        _run(store, "ga-old", [1.0])
        _run(store, "ga-paper", [2.0], seed=1, protocol="paper")
        _run(store, "ga-paper-land", [2.0], stations="random-land", protocol="paper")
        results, _ = report.load_results(store)
    assert report.protocol_text(results) == (
        "Protocols differ between runs. population: default (1 run), paper (1 run); "
        "random-land: paper (1 run). Protocol default, " + report.PROTOCOL_TEXT["default"]
        + ". Protocol paper, " + report.PROTOCOL_TEXT["paper"] + ".")
    by_group = {rec.group: rec.caveats for rec in report.recommendations(results)}
    mixed = ("the searches of this scenario followed different protocols (default: 1 run; "
             "paper: 1 run): a method's median over seeds pools them")
    assert mixed in by_group["population"]
    assert not any("protocols" in c for c in by_group["random-land"])
    md = report.write_report(tmp_path).report_md.read_text(encoding="utf-8")
    assert "Protocols differ between runs. population: default (1 run), paper (1 run)" in md


def test_budget_in_calls_is_said(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as store:
        _run(store, "ga-calls", [1.0], protocol="paper", budget_unit="calls")
        _run(store, "ga-iterations", [2.0], seed=1, protocol="paper")
    files = report.write_report(tmp_path)
    rows = _rows(files)
    assert rows["ga-calls"]["budget_unit"] == "calls"
    assert rows["ga-iterations"]["budget_unit"] == "iterations"
    md = files.report_md.read_text(encoding="utf-8")
    assert ("Budget counted in simulator calls, not iterations, by 1 of 2 search runs "
            "(column 'budget counts')") in md
    assert "| budget counts |" in md
    with RunStore(tmp_path / "runs.sqlite", create=False) as store:
        results, _ = report.load_results(store)
    only = [r for r in results if r.name == "ga-calls"]
    assert report.budget_text(only).startswith(
        "Budget counted in simulator calls, not iterations, by every search run (1)")


# --- unfinished runs ------------------------------------------------------------------------------
# ga over two finished seeds (best 1 at call 1, best 3 at call 2: median 2, first calls 1 and 2)
# and one unfinished seed whose best so far, 50 at call 3, would lift the median to 3 and the
# first-call median to 2 with a range to 3; bo-lcb has only an unfinished run, its budget in
# simulator calls (3 iterations, one cached: 2 calls).
FINISHED_GA = {0: [1.0], 1: [0.5, 3.0]}
UNFINISHED_GA = [0.1, 0.2, 50.0]
GA_LEFT = "ga-D1-population-seed2"
BO_LEFT = "bo-lcb-D1-population-seed0"
GA_PROGRESS = "running: 3 of 1200 iterations"
BO_PROGRESS = "running: 2 of 600 simulator calls"


def _unfinish(store, name, budget):
    """A stored run given a larger budget: running again, as the driver leaves it."""
    store.set_budget(name, budget)


@pytest.fixture(scope="module")
def partial(tmp_path_factory):
    out = tmp_path_factory.mktemp("partial")
    with RunStore(out / "runs.sqlite") as store:
        for seed, rates in FINISHED_GA.items():
            _run(store, f"ga-D1-population-seed{seed}", rates, seed=seed)
        _run(store, GA_LEFT, UNFINISHED_GA, seed=2)
        _unfinish(store, GA_LEFT, 1200)
        rows = [([10.0], [N_TOTAL], True, 4.0), ([10.0], [N_TOTAL], True, 4.0),
                ([20.0], [N_TOTAL], True, 5.0)]
        _store_run(store, BO_LEFT, "bo-lcb", 1, "population", 0, rows, TINY_STATIONS,
                   _config("optimize", "population", method="bo-lcb", n_planes=1,
                           budget_unit="calls"))
        _unfinish(store, BO_LEFT, 600)
        results, _ = report.load_results(store)
    return out, results


def _table_column(md: str, heading: str) -> dict[str, str]:
    """``{run: cell}`` of one column of the Markdown run tables."""
    lines = [ln for ln in md.splitlines() if ln.startswith("| ")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    out = {}
    for ln in lines[1:]:
        cells = dict(zip(head, (c.strip() for c in ln.strip("|").split("|"))))
        if cells.get("run") and cells["run"] != "run":
            out[cells["run"]] = cells[heading]
    return out


def test_unfinished_runs_read_from_the_store(partial):
    _, results = partial
    by_name = {r.name: r for r in results}
    assert [n for n, r in by_name.items() if not r.finished] == [BO_LEFT, GA_LEFT]
    assert by_name[GA_LEFT].status == "running" and by_name[GA_LEFT].progress == GA_PROGRESS
    bo = by_name[BO_LEFT]
    assert (bo.iterations, bo.simulator_calls, bo.spent) == (3, 2, 2)
    assert bo.progress == BO_PROGRESS
    assert by_name["ga-D1-population-seed0"].progress == "finished"


def test_unfinished_status_in_tables_csv_and_page(partial):
    out, _ = partial
    files = report.write_report(out)
    # The fixture's store is closed now, so no process holds the unfinished runs: stopped.
    stopped = {run: text.replace("running:", "stopped:") for run, text in
               ((GA_LEFT, GA_PROGRESS), (BO_LEFT, BO_PROGRESS))}
    expected = {"ga-D1-population-seed0": "finished", "ga-D1-population-seed1": "finished",
                **stopped}
    assert {run: row["status"] for run, row in _rows(files).items()} == expected
    md = files.report_md.read_text(encoding="utf-8")
    assert _table_column(md, "status") == expected
    page = files.index_html.read_text(encoding="utf-8")
    assert f"<td>{stopped[GA_LEFT]}</td>" in page and "<th>status</th>" in page
    # The rule is stated once, with the count.
    assert md.count(report.UNFINISHED_RULE) == 1
    assert page.count(html.escape(report.UNFINISHED_RULE)) == 1
    assert "2 of 4 runs are unfinished (column 'status'" in md


def test_unfinished_runs_are_hollow_circles_beside_the_bars(partial):
    _, results = partial
    for chart in (report.rate_by_method(results)["population"],
                  report.five_orbit_comparison(results)):
        ga = _series(chart, "ga")
        assert ga.label == "ga (median of 2 seeds, range min-max)"
        assert_allclose(ga.values, [2.0], rtol=0)  # with the unfinished 50 it would be 3
        assert (ga.low, ga.high) == ([1.0], [3.0])
        assert sorted(ga.points[0]) == [1.0, 3.0]
        assert ga.unfinished == [[50.0]]
        (bo,) = [s for s in chart.series if s.label.startswith("bo-lcb")]
        assert bo.values == [None] and bo.unfinished == [[5.0]]
        assert "hollow circle: an unfinished run's best so far, in no median (2 unfinished " \
               "runs, listed in the table)" in chart.caption


def test_unfinished_curves_are_dashed_and_not_in_the_median(partial):
    _, results = partial
    chart = report.convergence(results)[(1, "population")]
    solid = [line for line in chart.lines if not line.unfinished]
    dashed = {line.label: line for line in chart.lines if line.unfinished}
    (ga,) = solid
    assert ga.label == "ga (median of 2 seeds, range min-max)"
    # [1] held at 1 beside [0.5, 3]: the median of the two finished seeds only.
    assert_allclose(ga.y, [0.75, 2.0], rtol=0)
    assert_allclose(ga.high, [1.0, 3.0], rtol=0)
    assert sorted(dashed) == [f"bo-lcb seed 0, best so far ({BO_PROGRESS})",
                              f"ga seed 2, best so far ({GA_PROGRESS})"]
    left = dashed[f"ga seed 2, best so far ({GA_PROGRESS})"]
    assert left.method == "ga" and left.y == [0.1, 0.2, 50.0] and left.x == [1, 2, 3]
    assert "dashed line: an unfinished run's best so far, in no median (2 unfinished runs" \
           in chart.caption


def test_first_call_of_best_leaves_unfinished_runs_out(partial):
    _, results = partial
    chart = report.first_call_of_best(results)["population"]
    assert [s.label for s in chart.series] == ["ga (median of 2 seeds, range min-max)"]
    (ga,) = chart.series
    assert sorted(ga.points[0]) == [1.0, 2.0]  # seed 2's call 3 is not a final best
    assert (ga.low, ga.high) == ([1.0], [2.0]) and ga.unfinished is None
    assert "2 unfinished runs left out (listed in the table)" in chart.caption


def test_unfinished_best_is_said_in_the_recommendation(partial):
    _, results = partial
    (rec,) = report.recommendations(results)
    assert rec.best.name == GA_LEFT
    items = dict(report.recommendation_items(rec))
    assert items["found by"].endswith(
        f"of run {GA_LEFT}, an unfinished run ({GA_PROGRESS}): a best so far")
    assert any(c.startswith("2 of the 4 runs of this scenario are unfinished") for c in rec.caveats)


def test_finished_only_store_is_unchanged(three_seeds):
    out, results = three_seeds
    assert all(r.finished and r.progress == "finished" for r in results)
    bars = report.rate_by_method(results)["population"]
    assert all(s.unfinished is None for s in bars.series)
    assert bars.caption == report._BAR_CAPTION
    lines = report.convergence(results)[(1, "population")]
    assert not any(line.unfinished for line in lines.lines)
    assert lines.caption == report._LINE_CAPTION and lines.unfinished_references == []
    assert report.first_call_of_best(results)["population"].caption == report._BAR_CAPTION
    assert report.unfinished_text(results) == ""
    (rec,) = report.recommendations(results)
    assert not any("unfinished" in c for c in rec.caveats)
    files = report.write_report(out)
    assert {row["status"] for row in _rows(files).values()} == {"finished"}
    md = files.report_md.read_text(encoding="utf-8")
    assert "unfinished" not in md and "best so far" not in md


def test_budget_caveat_compares_like_with_like(tmp_path, monkeypatch):
    monkeypatch.setattr(report, "PUBLISHED_BUDGET", 4)
    with RunStore(tmp_path / "runs.sqlite") as store:
        # 5 iterations (two repeats, cached) but 3 calls of a budget of 3 calls: below 4 calls.
        rows = [([10.0], [N_TOTAL], True, 1.0), ([10.0], [N_TOTAL], True, 1.0),
                ([10.0], [N_TOTAL], True, 1.0), ([20.0], [N_TOTAL], True, 2.0),
                ([30.0], [N_TOTAL], True, 3.0)]
        _store_run(store, "calls", "ga", 1, "population", 0, rows, TINY_STATIONS,
                   _config("optimize", "population", method="ga", n_planes=1,
                           budget_unit="calls"), budget=3)
        # 4 calls of a budget of 4: not below, whatever its iterations.
        _store_run(store, "calls-full", "ga", 1, "population", 1,
                   rows + [([40.0], [N_TOTAL], True, 4.0)], TINY_STATIONS,
                   _config("optimize", "population", method="ga", n_planes=1,
                           budget_unit="calls"), budget=4)
        _run(store, "iterations", [1.0, 2.0, 3.0], seed=2)
        # 2 iterations stored of a budget of 5, not done: its budget is not below 4.
        _run(store, "unfinished", [1.0, 2.0], seed=3)
        _unfinish(store, "unfinished", 5)
        results, _ = report.load_results(store)
    assert {r.name: r.spent for r in results} == {"calls": 3, "calls-full": 4, "iterations": 3,
                                                  "unfinished": 2}
    (rec,) = report.recommendations(results)
    budget = [c for c in rec.caveats if c.startswith("budget below")]
    assert budget == ["budget below the published 4: searches ran 3 iterations and 3 simulator "
                      "calls (budget counted in calls)"]
