"""Search benchmark: full optimiser runs through the command line, and best rate against budget.

Two parts, each resumable (every run keeps its own store under ``--out``; a finished run is
summarised from its store without recomputing, so its wall time is then the original one):

``d3``       1200-call runs of ``ga`` and ``bo-lcb`` on ``population``, D = 3, serial and with
             ``--workers 2``, next to the equispaced baseline (D = 3) and the brute-force
             single-orbit sweep. Prints wall time, best rate, and where the best was found.
``budgets``  every method at D = 2, seeds 0..N-1, one run of the largest budget each; the best
             rate after the first 100, 300 and 1200 iterations is read from the store. That is
             the best rate of a run with that budget, because no optimiser looks at its budget
             (``--check-prefix`` reruns one short run to show it). ``--jobs`` runs that many
             optimiser runs at once, each simulating on one thread.

Usage::

    python benchmarks/bench_search.py d3 [--out bench_runs] [--budget 1200]
    python benchmarks/bench_search.py budgets [--out bench_runs] [--step-s 30] [--seeds 3] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
import os
import sqlite3
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

METHODS = ("bo-lcb", "bo-ei", "ga", "random")


def qsatnet(args: list[str], env: dict | None = None) -> tuple[dict, float]:
    """Run ``qsatnet ARGS --json`` in a fresh interpreter: (its JSON, wall time of the process)."""
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "qsatnet", *args, "--json"],
        capture_output=True, text=True, env={**os.environ, **(env or {})}, check=False,
    )
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        sys.exit(f"qsatnet {' '.join(args)} failed: {out.stderr.strip()}")
    return json.loads(out.stdout), wall


def cached(path: Path, make) -> dict:
    """The JSON record at ``path``, made (and saved) by ``make()`` if it is not there yet."""
    if path.exists():
        return json.loads(path.read_text())
    rec = make()
    path.write_text(json.dumps(rec))
    return rec


def part_d3(out: Path, budget: int) -> None:
    rows = []
    print("| run | workers | wall min | best rate EPR/s | inclinations deg | counts | calls | "
          "first iteration of best |", flush=True)
    print("|---|---|---|---|---|---|---|---|", flush=True)
    for method in ("ga", "bo-lcb"):
        for workers in (1, 2):
            name = f"d3-{method}-w{workers}"

            def make(method=method, workers=workers, name=name):
                res, wall = qsatnet([
                    "optimize", "--method", method, "--orbits", "3", "--budget", str(budget),
                    "--seed", "0", "--workers", str(workers), "--store", str(out / f"{name}.sqlite"),
                    "--run", name,
                ])
                return {**res, "process_wall_s": wall, "workers": workers}

            r = cached(out / f"{name}.json", make)
            rows.append(r)
            print(f"| {method} | {workers} | {r['process_wall_s'] / 60:.1f} | "
                  f"{r['best_rate_epr_per_s']:.4e} | "
                  f"{', '.join(f'{x:.1f}' for x in r['best_inclinations_deg'])} | "
                  f"{r['best_counts']} | {r['simulator_calls']} | {r['first_iteration_of_best']} |",
                  flush=True)
    for kind, args in (("equispaced", ["--orbits", "3"]), ("brute-force", ["--step-deg", "1"])):
        def make(kind=kind, args=args):
            res, wall = qsatnet(["baseline", kind, *args])
            return {**res, "process_wall_s": wall}

        r = cached(out / f"d3-{kind}.json", make)
        b = r["best"]
        print(f"| {kind} (best trial) | 1 | {r['process_wall_s'] / 60:.1f} | "
              f"{b['rate_epr_per_s']:.4e} | "
              f"{', '.join(f'{x:.1f}' for x in b['inclinations_deg'])} | {b['counts']} | "
              f"{len(r['trials'])} | - |", flush=True)


def best_within(store: Path, run: str, k: int) -> float | None:
    """Best rate among the first ``k`` iterations of a run."""
    with sqlite3.connect(store) as db:
        row = db.execute(
            "SELECT MAX(rate) FROM evaluations WHERE run = ? AND iteration < ?", (run, k)
        ).fetchone()
    return row[0]


def part_budgets(out: Path, budgets: list[int], seeds: int, jobs: int, step_s: float,
                 check_prefix: bool) -> None:
    top = max(budgets)
    scen = ["--step-s", str(step_s)]
    one_thread = {"QSATNET_THREADS": "1"}

    def run(method: str, seed: int, budget: int, tag: str) -> tuple[str, Path, dict]:
        name = f"d2-{method}-s{seed}-b{budget}{tag}"
        store = out / f"{name}.sqlite"

        def make():
            res, wall = qsatnet([
                "optimize", "--method", method, "--orbits", "2", "--budget", str(budget),
                "--seed", str(seed), "--store", str(store), "--run", name, *scen,
            ], env=one_thread)
            return {**res, "process_wall_s": wall}

        return name, store, cached(out / f"{name}.json", make)

    grid = [(m, s) for s in range(seeds) for m in METHODS]
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        done = list(pool.map(lambda ms: (ms, run(ms[0], ms[1], top, "")), grid))
    table = {}
    for (method, seed), (name, store, rec) in done:
        for b in budgets:
            table.setdefault((method, b), []).append(best_within(store, name, b))
    print(f"\nD = 2, population, {step_s:g} s samples, seeds 0..{seeds - 1}: best rate (EPR/s) "
          "after the first B iterations")
    print("| method | budget | " + " | ".join(f"seed {s}" for s in range(seeds)) + " | mean |")
    print("|---|---|" + "---|" * seeds + "---|")
    for method in METHODS:
        for b in budgets:
            vals = table[(method, b)]
            cells = " | ".join(f"{v:.4e}" for v in vals)
            print(f"| {method} | {b} | {cells} | {statistics.mean(vals):.4e} |")
    walls = {m: [rec["process_wall_s"] for (mm, _), (_, _, rec) in done if mm == m] for m in METHODS}
    print("\nwall min per run (median over seeds): " + ", ".join(
        f"{m} {statistics.median(w) / 60:.1f}" for m, w in walls.items()))
    if check_prefix:
        small = min(budgets)
        _, store, rec = run("ga", 0, small, "-prefix-check")
        full = best_within(out / f"d2-ga-s0-b{top}.sqlite", f"d2-ga-s0-b{top}", small)
        same = rec["best_rate_epr_per_s"] == full
        print(f"\nprefix check: ga seed 0 budget {small} run best {rec['best_rate_epr_per_s']:.6e}, "
              f"first {small} iterations of the budget-{top} run {full:.6e}: "
              f"{'identical' if same else 'DIFFERENT'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", choices=("d3", "budgets"))
    ap.add_argument("--out", default="bench_runs", help="directory of stores and records")
    ap.add_argument("--budget", type=int, default=1200, help="d3: iterations per run")
    ap.add_argument("--budgets", default="100,300,1200", help="budgets: comma-separated")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2, help="budgets: runs at once")
    ap.add_argument("--step-s", type=float, default=30.0, help="budgets: sample spacing")
    ap.add_argument("--check-prefix", action="store_true")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.part == "d3":
        part_d3(out, a.budget)
    else:
        part_budgets(out, sorted(int(b) for b in a.budgets.split(",")), a.seeds, a.jobs, a.step_s,
                     a.check_prefix)


if __name__ == "__main__":
    main()
