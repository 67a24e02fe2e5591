"""What the Sun does to the designs: the numbers of docs/benchmarks.md, "Sky: designs".

Run: ``python benchmarks/bench_sky_study.py [--workers 2] [--step-deg 1]``. Prints markdown tables:

1. the brute-force single-plane sweep (100 satellites in one plane, inclination 0..179 deg) on
   ``population`` and ``random-land`` under ``night-only`` and ``night-all-day`` (both at the
   default epoch), with the ``physical`` and the ``legacy`` normalisation: the best rate and its
   inclination (the published sweep used the legacy normalisation);
2. the default 5 x 20 design under every sky and on every day of the ``seasons`` preset, and
   the model without a Sun (``epoch = none``);
3. the best single plane and the 5 x 20 design with every RAAN moved by 90 and 180 deg, under
   ``night-only``: how much the orientation to the Sun matters.

Simulations run in ``--workers`` processes with one thread each; every number is one simulated
day (2880 samples of 30 s), so nothing here is timed.
"""

from __future__ import annotations

import argparse
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

STATION_SETS = ("population", "random-land")
SKIES = ("night-only", "night-all-day")
NORMALIZATIONS = ("physical", "legacy")
SEASON_LABELS = ("March equinox", "June solstice", "September equinox", "December solstice")


def _rate(job: tuple) -> float:
    from qsatnet import Scenario, simulate

    fields, planes = job
    return simulate(Scenario(orbits=planes, **fields)).rate_epr_per_s


def _single_planes(step_deg: float) -> list[float]:
    return [float(x) for x in np.arange(0.0, 180.0, step_deg)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--step-deg", type=float, default=1.0)
    args = ap.parse_args(argv)
    os.environ["QSATNET_THREADS"] = "1"

    from qsatnet import sky
    from qsatnet.scenario import OrbitPlane, Scenario

    incs = _single_planes(args.step_deg)
    sweeps = [(st, sk, norm) for st in STATION_SETS for sk in SKIES for norm in NORMALIZATIONS]
    jobs = [({"stations": st, "sky": sk, "amplitude_normalization": norm}, [OrbitPlane(i, 100)])
            for st, sk, norm in sweeps for i in incs]
    reference = Scenario().orbits
    skies = [("night-only", {}), ("night-all-day", {"sky": "night-all-day"}),
             ("radiance", {"sky": "radiance"}),
             ("no Sun (epoch none)", {"epoch": "none", "sky": "night-all-day"})]
    ref_jobs = [({"stations": st, **f, **({"epoch": e} if "epoch" not in f else {})}, reference)
                for st in STATION_SETS for _, f in skies for e in sky.SEASONS]
    with ProcessPoolExecutor(args.workers) as pool:
        rates = list(pool.map(_rate, jobs, chunksize=4))
        ref_rates = list(pool.map(_rate, ref_jobs))
        best = {}
        n = len(incs)
        for k, key in enumerate(sweeps):
            part = rates[k * n : (k + 1) * n]
            j = int(np.argmax(part))
            best[key] = (incs[j], part[j])
        turned = []
        for st in STATION_SETS:
            inc = best[(st, "night-only", "physical")][0]
            for shift in (0.0, 90.0, 180.0):
                turned.append((st, "best single plane", shift,
                               {"stations": st}, [OrbitPlane(inc, 100, shift)]))
                turned.append((st, "5 x 20", shift, {"stations": st},
                               [OrbitPlane(p.inclination_deg, p.count, shift) for p in reference]))
        turned_rates = list(pool.map(_rate, [(f, planes) for *_, f, planes in turned]))

    print(f"Single-plane sweep, 100 satellites, {incs[0]:g}..{incs[-1]:g} deg step "
          f"{args.step_deg:g}, epoch {sky.DEFAULT_EPOCH}\n")
    print("| stations | sky | normalisation | best rate EPR/s | inclination deg |")
    print("|---|---|---|---|---|")
    for (st, sk, norm), (inc, rate) in best.items():
        print(f"| {st} | {sk} | {norm} | {rate:.4g} | {inc:g} |")

    print("\nThe 5 x 20 design (30..150 deg) on each day of the seasons preset, EPR/s\n")
    print("| stations | sky | " + " | ".join(SEASON_LABELS) + " | mean |")
    print("|---|---|" + "---|" * (len(SEASON_LABELS) + 1))
    k = 0
    for st in STATION_SETS:
        for label, _ in skies:
            row = ref_rates[k : k + len(sky.SEASONS)]
            k += len(sky.SEASONS)
            cells = " | ".join(f"{r:.4g}" for r in row)
            print(f"| {st} | {label} | {cells} | {np.mean(row):.4g} |")

    print("\nEvery RAAN moved, night-only, epoch " + sky.DEFAULT_EPOCH + ", EPR/s\n")
    print("| stations | design | RAAN +0 | RAAN +90 | RAAN +180 |")
    print("|---|---|---|---|---|")
    for i in range(0, len(turned), 6):
        for d in (0, 1):
            rows = [turned_rates[i + d + 2 * s] for s in range(3)]
            st, name = turned[i + d][0], turned[i + d][1]
            if name == "best single plane":
                name += f" ({best[(st, 'night-only', 'physical')][0]:g} deg)"
            base = rows[0]
            cells = " | ".join(f"{r:.4g} ({100 * (r / base - 1):+.0f}%)" if s else f"{r:.4g}"
                               for s, r in enumerate(rows))
            print(f"| {st} | {name} | {cells} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
