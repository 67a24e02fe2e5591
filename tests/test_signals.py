"""Stopping a run from outside: SIGKILL of the main process leaves no worker behind and closes the
run's output; SIGTERM, SIGHUP and Ctrl-C stop it cleanly (one line, exit 128 + signal), and the
run resumes to the rows of an uninterrupted one."""

import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest
from test_store_integrity import SMALL_FLAGS, stored_rows

from qsatnet.cli import main

pytestmark = pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")

INTERRUPTED = ("qsatnet: interrupted; everything finished so far is stored, re-run the same "
               "command to resume\n")


def _argv(store, budget, *extra):
    return ["optimize", "--method", "ga", "--orbits", "2", "--budget", str(budget), "--run", "r",
            "--store", str(store), *SMALL_FLAGS, *extra]


def _children(pid):
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


def _alive(pid):
    """Whether the process exists and is not a zombie waiting for its new parent to reap it."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _start(store, budget, *extra, **popen):
    """The CLI in a process of its own, once it has stored an iteration; (process, children)."""
    proc = subprocess.Popen([sys.executable, "-m", "qsatnet", *_argv(store, budget, *extra)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **popen)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        stored = 0
        if store.exists():
            try:
                db = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
                stored = db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
                db.close()
            except sqlite3.Error:
                pass
        if stored:
            return proc, _children(proc.pid)
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"no iteration stored: {proc.communicate()[1][-500:]!r}")


def _gone_within(pids, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.1)
    return False


def test_sigkill_of_the_main_process_ends_its_workers(tmp_path):
    proc, workers = _start(tmp_path / "k.sqlite", 100000, "--workers", "2")
    try:
        assert len(workers) == 2
        os.kill(proc.pid, signal.SIGKILL)
        # A caller reading the run's output sees its end: no worker holds the pipes open.
        t0 = time.monotonic()
        proc.communicate(timeout=10)
        assert time.monotonic() - t0 < 10
        assert _gone_within(workers, 10), [p for p in workers if _alive(p)]
    finally:
        for p in workers:
            if _alive(p):
                os.kill(p, signal.SIGKILL)


@pytest.mark.parametrize("signum, code, group", [
    (signal.SIGHUP, 129, False), (signal.SIGINT, 130, True),
])
def test_stop_signal_is_a_clean_stop(tmp_path, signum, code, group):
    store = tmp_path / "s.sqlite"
    # group: Ctrl-C, which the terminal sends to every process of the job
    proc, workers = _start(store, 100000, "--workers", "2", start_new_session=group)
    try:
        (os.killpg if group else os.kill)(proc.pid, signum)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == code
        assert err.decode() == INTERRUPTED
        assert _gone_within(workers, 10)
    finally:
        for p in workers:
            if _alive(p):
                os.kill(p, signal.SIGKILL)


def test_sigterm_is_a_clean_stop_and_the_run_resumes_to_the_uninterrupted_rows(tmp_path, capsys):
    stopped, fresh = tmp_path / "stopped.sqlite", tmp_path / "fresh.sqlite"
    proc, workers = _start(stopped, 60, "--workers", "2")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143 and err.decode() == INTERRUPTED
    assert _gone_within(workers, 10)
    db = sqlite3.connect(stopped)
    assert 0 < db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0] < 60
    db.close()
    assert main(_argv(stopped, 60, "--workers", "2")) == 0
    assert main(_argv(fresh, 60, "--workers", "2")) == 0
    capsys.readouterr()
    assert stored_rows(stopped, "r") == stored_rows(fresh, "r")
