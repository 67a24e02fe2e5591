"""The report's spread over seeds (median and range min-max, never the mean), from small
synthetic stores written through the store API (nothing simulates).

Reference: three seeds whose best rates are 1, 2 and 10 EPR pairs/s, and whose final bests came
at calls 1, 2 and 9: their median is 2 in both, their mean (13/3, 4) is not.
"""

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


def _run(store, name, rates, seed=0, d=1, method="ga", stations="population", **config):
    """Store an optimiser run of distinct designs with the given rates; ``config`` adds
    stored fields."""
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
