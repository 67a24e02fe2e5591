"""Per-iteration overhead of Bayesian optimisation, and what the refit policy costs in quality.

Run: ``python benchmarks/bench_bo_overhead.py [--quick]``

Table 1: for bo-lcb and bo-ei in 9 dimensions, the optimiser is brought to n observations (one
bulk tell of n - 1 random points plus one scheduled fit), then timed over ``--iters`` iterations
of ``ask()`` + ``tell()`` on a cheap synthetic objective (Ackley-9), so the times are optimiser
overhead only. Scheduled refits (every ~n/10 tells near n under the default policy) fall between
the timed steps, so the refit time is measured on its own (a warm-started fit on the same data,
as the schedule does it) and reported with the amortised mean per iteration. Peak RSS is the
process's high-water mark so far.

Table 2: best gap to the known optimum with the default geometric refit policy versus refitting
at every step, on Branin (40 evaluations) and Hartmann-6 (100 evaluations), over a few seeds.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time

import numpy as np

from qsatnet.search.gp import fit_hyperparameters
from qsatnet.search.optimizers import BayesianOptimizer, make_optimizer
from qsatnet.search.testfunctions import Ackley, Branin, Hartmann6


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux reports KiB


def overhead_row(method: str, n_obs: int, iters: int, seed: int = 0) -> dict:
    f = Ackley(9)
    opt = make_optimizer(method, f.bounds, seed)
    assert isinstance(opt, BayesianOptimizer)
    rng = np.random.default_rng(seed + 1000)
    x0 = f.bounds[:, 0] + rng.random((n_obs - 1, 9)) * np.ptp(f.bounds, axis=1)
    opt.tell(x0, f(x0))  # one fit at n - 1 points; the timed tells below fall between refits
    steps = []
    for _ in range(iters):
        t0 = time.perf_counter()
        x = opt.ask()
        t1 = time.perf_counter()
        y = f(x)  # excluded from the timing
        t2 = time.perf_counter()
        opt.tell(x, y)
        steps.append((t1 - t0) + (time.perf_counter() - t2))
    ok = opt._feasible()
    y_ok = opt._y[ok]
    restarts = opt.options["n_restarts"] if ok.sum() <= opt.options["restart_max_points"] else 0
    t0 = time.perf_counter()
    fit_hyperparameters(
        opt._u[ok],
        (y_ok - y_ok.mean()) / y_ok.std(),
        np.random.default_rng(0),
        theta0=opt.theta,
        n_restarts=restarts,
        maxiter=opt.options["fit_maxiter"],
    )
    refit_s = time.perf_counter() - t0
    interval = max(1, int(np.ceil(n_obs * (opt.options["refit_growth"] - 1.0))))
    return {
        "method": method,
        "n": n_obs,
        "median": statistics.median(steps),
        "min": min(steps),
        "max": max(steps),
        "refit": refit_s,
        "interval": interval,
        "amortised": statistics.mean(steps) + refit_s / interval,
        "every_step": statistics.mean(steps) + refit_s,
        "rss": peak_rss_mb(),
    }


def quality_rows(seeds: range) -> list[dict]:
    rows = []
    for f, budget in ((Branin(), 40), (Hartmann6(), 100)):
        for method in ("bo-lcb", "bo-ei"):
            for label, growth in (("geometric 1.1", 1.1), ("every step", 1.0)):
                gaps, secs = [], []
                for seed in seeds:
                    opt = make_optimizer(method, f.bounds, seed, refit_growth=growth)
                    t0 = time.perf_counter()
                    for _ in range(budget):
                        x = opt.ask()
                        opt.tell(x, f(x))
                    secs.append(time.perf_counter() - t0)
                    gaps.append(f.optimum_value - opt.best[1])
                rows.append(
                    {
                        "function": f.name,
                        "budget": budget,
                        "method": method,
                        "policy": label,
                        "gaps": gaps,
                        "seconds": sum(secs),
                    }
                )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer sizes and seeds")
    parser.add_argument("--iters", type=int, default=7, help="timed iterations per size (>= 5)")
    args = parser.parse_args()
    sizes = (100, 500) if args.quick else (100, 500, 1000)
    seeds = range(2) if args.quick else range(4)

    defaults = BayesianOptimizer.defaults
    print(
        f"BLAS threads: OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, "
        f"cores: {os.cpu_count()}"
    )
    print(
        f"Refit policy: refit when feasible n grows by x{defaults['refit_growth']} since the last "
        f"fit; {defaults['n_restarts']} random restarts while n <= "
        f"{defaults['restart_max_points']}, warm start only above"
    )
    print()
    print("Per-iteration overhead, ask + tell, 9 dims (seconds)")
    header = (
        f"{'method':<7} {'n':>5} {'median':>7} {'min':>7} {'max':>7} {'refit':>7} "
        f"{'every':>6} {'amort.':>7} {'every-step':>10} {'peak RSS MB':>11}"
    )
    print(header)
    print("-" * len(header))
    for n_obs in sizes:
        for method in ("bo-lcb", "bo-ei"):
            r = overhead_row(method, n_obs, args.iters)
            print(
                f"{r['method']:<7} {r['n']:>5} {r['median']:>7.3f} {r['min']:>7.3f} "
                f"{r['max']:>7.3f} {r['refit']:>7.2f} {r['interval']:>6} {r['amortised']:>7.3f} "
                f"{r['every_step']:>10.2f} {r['rss']:>11.0f}",
                flush=True,
            )
    print("(refit: one warm-started hyperparameter fit at n; every: refit interval near n under")
    print(" the policy; amort.: mean step + refit / interval; every-step: mean step + refit)")
    print()
    print(f"Quality: gap to the optimum value, policy vs refit every step, seeds {list(seeds)}")
    header = (
        f"{'function':<10} {'budget':>6} {'method':<7} {'policy':<14} {'median gap':>10} "
        f"{'worst gap':>9} {'wall s':>7}"
    )
    print(header)
    print("-" * len(header))
    for r in quality_rows(seeds):
        print(
            f"{r['function']:<10} {r['budget']:>6} {r['method']:<7} {r['policy']:<14} "
            f"{np.median(r['gaps']):>10.2e} {max(r['gaps']):>9.2e} {r['seconds']:>7.1f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
