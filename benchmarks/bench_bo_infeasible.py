"""BO on the published design space: how many asks are infeasible, capped stand-in or not.

With the published ``penalty`` allocation, a point whose rounded counts do not sum to N is
infeasible (36% of the box at D = 5, 23% at D = 3, none at D = 2). The default BO keeps such
points out of its fit and enters them in the posterior at a stand-in target. This script runs
the BO with each stand-in (``capped``: the posterior mean capped at the best feasible score,
the default for BO-EI; ``mean``: the plain believer, BO-LCB's default) and counts, per run,
the asks that were infeasible, the asks that repeated a design already scored, and the best
score.

Objectives:

``synthetic``  a cheap stand-in for the rate, on the real decoding: each non-empty plane of
               c satellites at inclination i adds sqrt(c / N) (exp(-((i - 40) / 15)^2) +
               0.9 exp(-((i - 140) / 15)^2)): two good inclinations, diminishing returns.
``simulated``  the real day rate over the 100 most populous cities (``--step-s`` samples).

Each run is one process-local ask/tell loop, one point per step, on one BLAS thread.

Usage::

    python benchmarks/bench_bo_infeasible.py [--objective synthetic] [--planes 3,5]
        [--methods bo-ei,bo-lcb] [--seeds 5] [--iterations 300] [--step-s 120]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import numpy as np

from qsatnet.search.objective import DEFAULT_PENALTY
from qsatnet.search.optimizers import make_optimizer
from qsatnet.search.space import DesignSpace

TARGETS = ("capped", "mean")


def synthetic_score(design, n_total: int) -> float:
    inc = np.array([i for i, _ in design.planes()])
    count = np.array([c for _, c in design.planes()], float)
    worth = np.exp(-(((inc - 40.0) / 15.0) ** 2)) + 0.9 * np.exp(-(((inc - 140.0) / 15.0) ** 2))
    return float(np.sum(np.sqrt(count / n_total) * worth))


def simulated_objective(step_s: float):
    from qsatnet.scenario import Scenario
    from qsatnet.search.objective import simulate_design
    from qsatnet.stations import population_stations

    scenario = Scenario(step_s=step_s)
    stations = population_stations()
    return lambda design, n_total: simulate_design(scenario, stations, design).rate_epr_per_s


def one_run(space: DesignSpace, method: str, target: str, seed: int, iterations: int,
            score) -> dict:
    opt = make_optimizer(method, space.bounds, seed, space.circular,
                         penalty=DEFAULT_PENALTY, infeasible_target=target)
    scored: dict = {}
    infeasible = repeats = 0
    best = -np.inf
    t0 = time.perf_counter()
    for _ in range(iterations):
        x = opt.ask(1)[0]
        design = space.decode(x)
        if not design.feasible:
            infeasible += 1
            y = DEFAULT_PENALTY
        else:
            key = design.cache_key()
            if key in scored:
                repeats += 1
            else:
                scored[key] = score(design, space.n_total)
            y = scored[key]
        best = max(best, y)
        opt.tell(x[None, :], np.array([y]))
    return {"infeasible": infeasible, "repeats": repeats, "best": best,
            "wall_s": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--objective", choices=("synthetic", "simulated"), default="synthetic")
    ap.add_argument("--planes", default="3,5", help="comma-separated D values")
    ap.add_argument("--methods", default="bo-ei,bo-lcb")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--step-s", type=float, default=120.0, help="sample step of 'simulated'")
    args = ap.parse_args()
    if args.objective == "synthetic":
        score = synthetic_score
    else:
        score = simulated_objective(args.step_s)
    print(f"objective {args.objective}, {args.iterations} iterations, seeds 0-{args.seeds - 1}; "
          "median (min-max) over seeds")
    print()
    print("| D | method | stand-in | infeasible asks | repeated designs | best score "
          "| wall s per run |")
    print("|---|---|---|---|---|---|---|")
    for d in (int(v) for v in args.planes.split(",")):
        space = DesignSpace(d)
        for method in args.methods.split(","):
            for target in TARGETS:
                runs = [one_run(space, method, target, s, args.iterations, score)
                        for s in range(args.seeds)]

                def col(key, fmt, runs=runs):
                    v = [r[key] for r in runs]
                    return (f"{statistics.median(v):{fmt}} ({min(v):{fmt}}-{max(v):{fmt}})")

                print(f"| {d} | {method} | {target} | {col('infeasible', '.0f')} "
                      f"| {col('repeats', '.0f')} | {col('best', '.4g')} "
                      f"| {statistics.median(r['wall_s'] for r in runs):.1f} |", flush=True)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print()
    print(f"peak memory (max RSS) {peak:.0f} MiB")


if __name__ == "__main__":
    main()
