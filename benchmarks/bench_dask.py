"""Dask executor benchmark: what going through Dask costs per call, and what it buys on a study.

(a) Overhead: a trivial function (``operator.add``) over ``--items`` items through the serial
    executor and a ``local:2`` Dask cluster; median over ``--repeat`` maps of the wall time per
    call. This is the fixed price of one task: submit, schedule, run, return.
(b) Workload: ``--evals`` calls of ``simulate_design`` on the reference scenario with distinct
    100-satellite, 5-plane designs, serial vs ``local:2`` vs ``ProcessExecutor(2)``; wall time
    (median over ``--study-repeat`` rounds) and speed-up over serial. Every executor is warmed up
    first (worker start, JIT caches), as the driver's executor is before a long run.

(c) The quick study (``qsatnet study --quick``) end to end in a fresh interpreter and a fresh
    output directory: serial, ``--dask local:2`` and ``--workers 2``; wall time and speed-up
    over serial. Only with ``--study``.

Also prints the pickled size of one task's arguments: scenario and stations travel with every
task, and this shows whether scattering them once would be worth it.

Usage: python benchmarks/bench_dask.py [--items 200] [--repeat 5] [--evals 200] [--study-repeat 1]
       [--study]
"""

from __future__ import annotations

import argparse
import operator
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from qsatnet.runs.dask_executor import make_dask_executor
from qsatnet.runs.executors import ProcessExecutor, SerialExecutor
from qsatnet.scenario import Scenario
from qsatnet.search.objective import simulate_design
from qsatnet.search.space import Design
from qsatnet.simulation import scenario_stations


def drain(executor, fn, items) -> float:
    """Wall time, s, to get every result of ``fn`` over ``items``."""
    t0 = time.perf_counter()
    n = sum(1 for _ in executor.map_unordered(fn, items))
    assert n == len(items)
    return time.perf_counter() - t0


def designs(n: int, seed: int = 0) -> list[Design]:
    """``n`` distinct feasible designs: 5 planes of 20 satellites at random inclinations."""
    rng = np.random.default_rng(seed)
    inc = np.round(rng.uniform(0.0, 180.0, size=(n, 5)), 3)
    return [Design(tuple(map(float, row)), (20,) * 5, True) for row in inc]


def quick_study(extra: list[str]) -> float:
    """Wall time, s, of ``qsatnet study --quick`` with ``extra`` flags in a fresh directory."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "study"
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "qsatnet", "study", "--quick", "--out", str(out),
                        *extra], check=True, capture_output=True)
        wall = time.perf_counter() - t0
        if not (out / "index.html").exists():
            raise SystemExit(f"study {extra} wrote no report")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--items", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--evals", type=int, default=200)
    ap.add_argument("--study-repeat", type=int, default=1)
    ap.add_argument("--dask", default="local:2", help="local:N or a scheduler address")
    ap.add_argument("--study", action="store_true", help="also time the quick study (c)")
    args = ap.parse_args()

    scenario = Scenario()
    stations = scenario_stations(scenario)
    study = [(scenario, stations, d) for d in designs(args.evals)]
    trivial = [(i, i) for i in range(args.items)]
    print(f"task arguments: {len(pickle.dumps(study[0])) / 1024:.1f} KiB pickled "
          f"(scenario + {len(stations.to_records())} stations + design)\n")

    # The process pool forks its workers at its first call; fork only from a parent that has not
    # run compiled parallel code yet (an OpenMP runtime does not survive fork), so warm it first.
    procs = ProcessExecutor(2)
    drain(procs, simulate_design, study[:2] * 2)
    serial = SerialExecutor()
    dask = make_dask_executor(args.dask)
    try:
        print("| (a) overhead | runs | median us / call |")
        print("|---|---|---|")
        for name, ex in (("serial", serial), (f"dask {args.dask}", dask)):
            drain(ex, operator.add, trivial[:10])
            t = [drain(ex, operator.add, trivial) / len(trivial) for _ in range(args.repeat)]
            print(f"| {name}, {args.items} items | {len(t)} | {statistics.median(t) * 1e6:.1f} |",
                  flush=True)

        print(f"\n| (b) {args.evals} x simulate_design, reference scenario | runs | wall s "
              "| s / call | speed-up |")
        print("|---|---|---|---|---|")
        base = None
        for name, ex in (("serial", serial), (f"dask {args.dask}", dask),
                         ("ProcessExecutor(2)", procs)):
            drain(ex, simulate_design, study[:2] * 2)  # warm-up: every worker loads its JIT code
            t = statistics.median(
                drain(ex, simulate_design, study) for _ in range(args.study_repeat)
            )
            base = base or t
            print(f"| {name} | {args.study_repeat} | {t:.1f} | {t / len(study):.3f} "
                  f"| {base / t:.2f} |", flush=True)
    finally:
        dask.close()
        procs.close()
    if args.study:
        print("\n| (c) qsatnet study --quick | wall s | speed-up |")
        print("|---|---|---|")
        base = None
        for name, extra in (("serial", []), (f"--dask {args.dask}", ["--dask", args.dask]),
                            ("--workers 2", ["--workers", "2"])):
            t = quick_study(extra)
            base = base or t
            print(f"| {name} | {t:.1f} | {base / t:.2f} |", flush=True)


if __name__ == "__main__":
    main()
