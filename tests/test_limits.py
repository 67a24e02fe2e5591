"""Library side of the edges: stated limits, the progress callback, the compile notice and the
meaning of ``--workers N`` for each optimiser."""

import os
import subprocess
import sys

import numpy as np
import pytest

from qsatnet import cli
from qsatnet.errors import QsatnetError, shorten
from qsatnet.scenario import FIELD_RANGES, MAX_SAMPLES, OrbitPlane, Scenario
from qsatnet.search.optimizers import make_optimizer
from qsatnet.simulation import MAX_SATELLITE_STATIONS, check_size, simulate
from qsatnet.stations import Stations

TINY = Scenario(orbits=[OrbitPlane(53.0, 4)], duration_s=1800.0, step_s=60.0)


def test_shorten_keeps_short_values_and_cuts_long_ones():
    assert shorten("53:x") == "'53:x'"
    long = shorten("x" * 10_000_000)
    assert len(long) < 260 and long.endswith("(10000000 characters)")
    assert "\n" not in shorten("a\nb") and "\\udcff" in shorten("\udcff")


@pytest.mark.parametrize("name", sorted(FIELD_RANGES))
def test_every_range_edge_simulates_to_finite_numbers(name):
    # The ranges exist so that nothing overflows: both ends give a finite day, or a clean error
    # of the model itself (e.g. a background click probability >= 1).
    low, high, inclusive = FIELD_RANGES[name]
    edges = [{name: float(low if inclusive else np.nextafter(low, np.inf))}, {name: float(high)}]
    if name == "min_elevation_deg":
        edges[1] = {name: float(np.nextafter(90.0, 0.0))}  # 90 deg itself is excluded
    if name == "step_s":
        edges = [{"step_s": low, "duration_s": 1.0}, {"step_s": high, "duration_s": high}]
    if name == "duration_s":  # the step may not exceed the duration
        edges = [{"duration_s": 1e-3, "step_s": 1e-3}, {"duration_s": high, "step_s": high / 1000}]
    if name in ("step_s", "duration_s"):  # runs far beyond the ephemeris: no Sun
        edges = [{**e, "epoch": "none", "sky": "night-all-day"} for e in edges]
    for changes in edges:
        scenario = TINY.replace(**changes)
        try:
            result = simulate(scenario)
        except QsatnetError:
            continue
        assert np.isfinite(result.rate_epr_per_s) and result.rate_epr_per_s >= 0, (name, changes)


def test_values_beyond_the_ranges_are_refused():
    for name, (low, high, _) in FIELD_RANGES.items():
        with pytest.raises(QsatnetError, match=name):
            TINY.replace(**{name: high * 2 + 1})
        with pytest.raises(QsatnetError, match=name):
            TINY.replace(**{name: float("nan")})


def test_sample_and_size_limits():
    with pytest.raises(QsatnetError, match=f"limit of {MAX_SAMPLES} samples"):
        TINY.replace(duration_s=3.6e9)
    TINY.replace(duration_s=150 * 86400.0)  # a 150-day run is allowed
    with pytest.raises(QsatnetError, match="satellites x stations"):
        check_size(MAX_SATELLITE_STATIONS // 100 + 1, 100)
    check_size(MAX_SATELLITE_STATIONS // 100, 100)


def test_station_altitude_range():
    for bad in (-6371000.0, -501.0, 9000.5):
        with pytest.raises(QsatnetError, match=r"altitude_m .* outside \[-500, 9000\]"):
            Stations(("a", "b"), [0.0, 1.0], [0.0, 1.0], [0.0, bad])
    Stations(("a", "b"), [0.0, 1.0], [0.0, 1.0], [-500.0, 9000.0])


def test_progress_callback_changes_nothing():
    calls = []
    plain = simulate(TINY, threads=2)
    seen = simulate(TINY, threads=2, progress=lambda done, total: calls.append((done, total)))
    for field in ("rate_epr_per_s", "mean_fidelity", "coverage", "pairs_served", "handovers"):
        np.testing.assert_equal(getattr(plain, field), getattr(seen, field))
    np.testing.assert_array_equal(plain.pair_rate_epr_per_s, seen.pair_rate_epr_per_s)
    dones = [d for d, _ in calls]
    assert dones == sorted(dones) and dones[-1] == TINY.n_samples
    assert {t for _, t in calls} == {TINY.n_samples} and len(calls) > 1


def test_cold_cache_is_detected(tmp_path):
    # An empty NUMBA_CACHE_DIR is a cold cache for every kernel; nothing is compiled to find out.
    code = "import qsatnet.cli as c; print(c._kernels_cold())"
    cold = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)})
    assert cold.stdout.strip() == "True", cold.stderr
    simulate(TINY)  # compiles (or loads) the kernels of the default path into the cache
    assert cli._kernels_cold() is False


def test_compile_notice_is_one_line_once(monkeypatch, capsys):
    monkeypatch.setattr(cli, "_kernels_cold", lambda: True)
    monkeypatch.setattr(cli, "_NOTICE_SHOWN", False)
    assert cli.main(["simulate", "--orbit", "53:4", "--duration-h", "0.5"]) == 0
    assert cli.main(["simulate", "--orbit", "53:4", "--duration-h", "0.5"]) == 0
    err = capsys.readouterr().err
    assert err.count("compiling kernels once, about") == 1 and err.count("\n") == 1


# -- what --workers N means for each optimiser --------------------------------------------------

BOX = np.array([[0.0, 180.0], [0.0, 180.0], [-5.0, 5.0]])


def _drive(method, batch, budget=100, seed=3):
    opt = make_optimizer(method, BOX, seed=seed)
    asked = []
    while len(asked) < budget:
        # As the run driver does: a step never runs past the optimiser's ask limit.
        x = opt.ask(min(batch, budget - len(asked), opt.ask_limit() or batch))
        opt.tell(x, -np.sum((x - [40.0, 100.0, 1.0]) ** 2 / np.array([180.0, 180.0, 10.0]) ** 2, axis=1))
        asked.extend(x)
    return np.array(asked)


@pytest.mark.parametrize("batch", [2, 5, 7, 25, 40])
def test_ga_run_is_the_same_for_any_batch(batch):
    np.testing.assert_array_equal(_drive("ga", 1), _drive("ga", batch))


def test_ga_without_the_ask_limit_would_depend_on_the_batch():
    # The reason for the limit: a batch of 7 straddling generations breeds the next one before
    # the current one is scored.
    opt = make_optimizer("ga", BOX, seed=3)
    asked = []
    while len(asked) < 100:
        x = opt.ask(min(7, 100 - len(asked)))
        opt.tell(x, -np.sum((x - [40.0, 100.0, 1.0]) ** 2, axis=1))
        asked.extend(x)
    ref = make_optimizer("ga", BOX, seed=3)
    one = []
    while len(one) < 100:
        x = ref.ask(1)
        ref.tell(x, -np.sum((x - [40.0, 100.0, 1.0]) ** 2, axis=1))
        one.extend(x)
    assert not np.array_equal(np.array(asked), np.array(one))


@pytest.mark.parametrize("batch", [2, 7])
def test_random_search_run_is_the_same_for_any_batch(batch):
    np.testing.assert_array_equal(_drive("random", 1), _drive("random", batch))
