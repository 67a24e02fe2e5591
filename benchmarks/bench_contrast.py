"""The population/random contrast under three readings of "random on land" and two skies.

Run: ``python benchmarks/bench_contrast.py [--workers 2] [--step 3] [--seeds 1]``.

The published study found cities worth about 2.5 times random points on land (its best design
over 100 cities 2.09e6 EPR pairs/s against 8.58e5 over random land). This script measures the
ratio without an optimiser, on design families whose best member is close to the optimum the
searches find (docs/benchmarks.md, docs/reproduction.md):

- D = 1: one plane of 100 satellites, inclination 0..180 deg in ``--step`` deg steps (the
  brute-force sweep, coarser);
- D = 2: the mirror pair i, 180 - i deg with 50 satellites each, i = 0..90 deg in ``--step``
  steps (the searches' best two-plane designs are of this form);
- D = 5: the reference design (30, 60, 90, 120, 150 deg x 20) and the four equispaced
  readings (SPEC.md s.8);

over ``population`` and the three readings of random land (``random-land``: uniform by area
north of 60 deg S, today's default; ``random-land-antarctica``: uniform by area, Antarctica
included; ``random-land-latlon``: uniform in latitude and longitude over land), each drawn with
``--seeds`` seeds, under the default sky (night-only at the March equinox) and under
``night-all-day``. Prints one markdown table per sky: each family's best rate per station set,
and each random reading's ratio population / random. Every number is one simulated day.
"""

from __future__ import annotations

import argparse
import os
import statistics
from concurrent.futures import ProcessPoolExecutor

STATION_SETS = ("population", "random-land", "random-land-antarctica", "random-land-latlon")
SKIES = ("night-only", "night-all-day")
N = 100


def families(step: float) -> dict[str, list[list[list[float]]]]:
    """Each design family's designs, as ``orbits`` lists of ``[inclination, count]``."""
    n1 = int(round(180.0 / step))
    n2 = int(round(90.0 / step))
    equispaced = {
        "endpoints": [180.0 * k / 4 for k in range(5)],
        "interior": [180.0 * k / 6 for k in range(1, 6)],
        "mid": [180.0 * (k + 0.5) / 5 for k in range(5)],
        "grid": [180.0 * k / 5 for k in range(5)],
    }
    return {
        "D = 1 sweep": [[[step * k, N]] for k in range(n1)],
        "D = 2 mirror pair": [[[step * k, N // 2], [180.0 - step * k, N // 2]]
                              for k in range(n2 + 1)],
        "D = 5 reference": [[[30.0 * (k + 1), N // 5] for k in range(5)]],
        "D = 5 equispaced": [[[inc, N // 5] for inc in incs] for incs in equispaced.values()],
    }


def _rate(job: tuple) -> float:
    os.environ.setdefault("QSATNET_THREADS", "1")
    from qsatnet import Scenario, simulate

    stations, seed, sky, orbits = job
    sc = Scenario.from_dict({"stations": stations, "station_seed": seed, "sky": sky,
                             "orbits": orbits})
    return float(simulate(sc).rate_epr_per_s)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--step", type=float, default=3.0, help="inclination step, deg (3)")
    ap.add_argument("--seeds", type=int, default=1, help="draws of each random set (1)")
    args = ap.parse_args()
    fams = families(args.step)
    jobs, keys = [], []
    for sky in SKIES:
        for st in STATION_SETS:
            for seed in range(1 if st == "population" else args.seeds):
                for fam, designs in fams.items():
                    for k, orbits in enumerate(designs):
                        jobs.append((st, seed, sky, orbits))
                        keys.append((sky, st, seed, fam, k))
    with ProcessPoolExecutor(args.workers) as pool:
        rates = list(pool.map(_rate, jobs, chunksize=4))
    best: dict[tuple, float] = {}
    arg: dict[tuple, int] = {}
    for (sky, st, seed, fam, k), r in zip(keys, rates):
        key = (sky, st, seed, fam)
        if r > best.get(key, -1.0):
            best[key], arg[key] = r, k
    for sky in SKIES:
        print(f"\n### {sky} (step {args.step:g} deg, {args.seeds} draw(s) of each random set)\n")
        head = ["family"] + [f"{st}" for st in STATION_SETS] + [
            f"pop / {st}" for st in STATION_SETS[1:]]
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        for fam, designs in fams.items():
            cells, ratios = [], []
            pop = best[(sky, "population", 0, fam)]
            for st in STATION_SETS:
                vals = [best[(sky, st, s, fam)] for s in range(1 if st == "population" else args.seeds)]
                med = statistics.median(vals)
                where = designs[arg[(sky, st, 0, fam)]][0][0]
                cells.append(f"{med:.3e} (at {where:g})" if "sweep" in fam or "mirror" in fam
                             else f"{med:.3e}")
                if st != "population":
                    ratios.append(f"{pop / med:.2f}x")
            print(f"| {fam} | " + " | ".join(cells + ratios) + " |")


if __name__ == "__main__":
    main()
