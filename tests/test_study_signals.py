"""Ctrl-C or SIGTERM stops a study with concurrent cells at once (not after its running cells), and
the re-run stores exactly what an uninterrupted study stores, row for row."""

import signal
import sqlite3
import subprocess
import sys
import time

import pytest

# `qsatnet study` over a small scenario (the CLI's study has no scenario flags): 24 satellites
# over the 100 population stations for 3 hours at 1 min steps, some 0.05 s a simulation. The
# report the study draws at its end is left out (tests/test_study.py draws it): it is not what
# is tested here, and takes longer than the study.
SCRIPT = """
import sys
import types
import qsatnet.report as report
import qsatnet.study as study
from qsatnet.cli import main
from qsatnet.scenario import OrbitPlane, Scenario

small = Scenario(orbits=(OrbitPlane(53.0, 24),), duration_s=3 * 3600.0, step_s=60.0)
whole = study.run_study
study.run_study = lambda out, config, **kw: whole(out, config, scenario=small, **kw)
report.write_report = lambda out: types.SimpleNamespace(index_html="-", paths=[])
sys.exit(main(sys.argv[1:]))
"""
BUDGET = 30
CELLS = ("random-D2-population-seed0", "random-D2-population-seed1")
LINE = ("qsatnet: interrupted; everything finished so far is stored, re-run the same command "
        "to resume")


def _start(out):
    argv = [sys.executable, "-c", SCRIPT, "study", "--out", str(out), "--stations", "population",
            "--orbits", "2", "--methods", "random", "--seeds", "2", "--budget", str(BUDGET),
            "--workers", "2"]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _finish(proc, timeout):
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise
    return proc.returncode, out, err


def _count(db, run):
    return db.execute("SELECT COUNT(*) FROM evaluations WHERE run = ?", (run,)).fetchone()[0]


def _rows(path):
    """Everything a study stores but times, by table."""
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return {
            "runs": db.execute(
                "SELECT name, method, orbits, stations, seed, budget, config, station_list, "
                "status FROM runs ORDER BY name").fetchall(),
            "simulations": db.execute(
                "SELECT run, key, inclinations, counts, rate, fidelity, coverage, seq, "
                "pairs_served, handovers FROM simulations ORDER BY run, key").fetchall(),
            "evaluations": db.execute(
                "SELECT * FROM evaluations ORDER BY run, iteration").fetchall(),
            # The optimiser's pickled state is not compared: equal states may pickle to other
            # bytes; what the state decides is in the evaluations.
            "optimizer_state": db.execute(
                "SELECT run, iteration FROM optimizer_state ORDER BY run").fetchall(),
        }
    finally:
        db.close()


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("whole")
    code, _, err = _finish(_start(out), 600)
    assert code == 0, err
    return _rows(out / "runs.sqlite")


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_stopped_study_exits_at_once_and_resumes_row_for_row(tmp_path, uninterrupted,
                                                               signum, code):
    store = tmp_path / "runs.sqlite"
    proc = _start(tmp_path)
    deadline = time.monotonic() + 300
    while True:  # until both concurrent cells have stored a few iterations
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the study never reached its concurrent cells"
        if store.exists():
            db = sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=5)
            try:
                counts = [_count(db, run) for run in CELLS]
            except sqlite3.Error:
                counts = [0, 0]
            finally:
                db.close()
            if min(counts) >= 2:
                break
        time.sleep(0.05)
    proc.send_signal(signum)
    sent = time.monotonic()
    got, out, err = _finish(proc, 60)
    elapsed = time.monotonic() - sent
    assert got == code, err
    assert [line for line in err.splitlines() if line.strip()] == [LINE]
    assert out == ""
    assert elapsed < 10, f"took {elapsed:.1f} s to stop"
    # The running cells were left where they were, not driven to the end of their budget.
    stopped = _rows(store)
    assert all(status == "running" for name, *_, status in stopped["runs"] if name in CELLS)
    assert all(len([r for r in stopped["evaluations"] if r[0] == run]) < BUDGET for run in CELLS)

    got, _, err = _finish(_start(tmp_path), 600)
    assert got == 0, err
    assert _rows(store) == uninterrupted
