"""Where one simulated day's time goes, one thread, warm: a table of the costliest functions.

Run: ``python benchmarks/bench_day_parts.py [--repeat 3] [--top 12]``. For each design (one plane
of 100 at 53 deg, two planes 38.2/51 + 142/49, five planes of 20 at 30..150 deg; the default
scenario otherwise), the day is simulated once to load the compiled kernels, then ``--repeat``
times under cProfile; it prints the wall time per day (median) and the own time per day of the
``--top`` costliest functions. A compiled kernel's own time is all of its work (cProfile does
not see inside it). The study's workers run one thread each (``QSATNET_THREADS=1``), as here.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np

from qsatnet.scenario import Scenario
from qsatnet.simulation import simulate

DESIGNS = {
    "one plane 53/100": [[53.0, 100]],
    "two planes 38.2/51 + 142/49": [[38.2, 51], [142.0, 49]],
    "five planes 30..150/20": [[30, 20], [60, 20], [90, 20], [120, 20], [150, 20]],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--top", type=int, default=12)
    args = parser.parse_args()
    for name, orbits in DESIGNS.items():
        scenario = Scenario.from_dict({"orbits": orbits})
        simulate(scenario, threads=1)
        walls = []
        prof = cProfile.Profile()
        for _ in range(args.repeat):
            start = time.perf_counter()
            prof.enable()
            simulate(scenario, threads=1)
            prof.disable()
            walls.append(time.perf_counter() - start)
        stats = pstats.Stats(prof).stats
        rows = sorted(
            ((tt / args.repeat, f"{path.split('/src/')[-1]}:{fn}") for (path, _, fn), (_, _, tt, _, _)
             in stats.items()),
            reverse=True,
        )[: args.top]
        print(f"\n{name}: {np.median(walls):.3f} s/day (median of {args.repeat}, with cProfile)")
        print("| function | own s/day |\n|---|---|")
        for tt, label in rows:
            print(f"| {label} | {tt:.4f} |")


if __name__ == "__main__":
    main()
