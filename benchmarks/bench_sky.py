"""Benchmark of the Sun and the darkness mask of a reference day (qsatnet.sky, SPEC.md section 10).

Run: ``python benchmarks/bench_sky.py [--repeat 5] [--samples 2880] [--stations 100]``. Prints one
table row per step: wall time (median, min, max over the runs) and peak memory.

- warm rows repeat a step in this process (the ephemeris already open): the Sun's direction at
  every sample, interpolated from hourly nodes and evaluated exactly at every sample, the Greenwich
  angle, the elevations and the night mask at every station, and the whole chain;
- the cold rows start a fresh Python process per run that imports qsatnet.sky, opens the ephemeris
  and runs the whole chain once; they report the wall time of the process (interpreter start
  included), the three phases measured inside it, and the process's peak resident memory.

It also prints the interpolation error (largest angle between the interpolated and the exact Sun)
and the largest difference between the model's Greenwich angle GMST(epoch) + w_E t and Skyfield's
GMST at every sample, over the four epochs of the ``seasons`` preset.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
import tracemalloc

import numpy as np

from qsatnet import constants as C
from qsatnet import sky
from qsatnet.geometry import station_ecef_km

COLD_CODE = """
import time
t0 = time.perf_counter()
import resource, json
import numpy as np
from qsatnet import sky
t1 = time.perf_counter()
epoch = sky.parse_epoch(sky.DEFAULT_EPOCH)
g0 = sky.greenwich_angle_rad(epoch)  # opens the ephemeris and the timescale
t2 = time.perf_counter()
rng = np.random.default_rng(0)
n_sta, n = {n_sta}, {n}
lat = np.arcsin(rng.uniform(-1, 1, n_sta))
lon = np.radians(rng.uniform(-180, 180, n_sta))
unit = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=-1)
t = np.arange(n) * 30.0
dark = sky.dark_mask(sky.sun_elevation_sine(sky.sun_direction(epoch, t), t, g0, unit))
t3 = time.perf_counter()
rss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps({{"import_s": t1 - t0, "open_s": t2 - t1, "chain_s": t3 - t2,
                  "rss_mib": rss_mib, "dark": float(dark.mean())}}))
"""


def stations(n_sta: int) -> np.ndarray:
    """``(n_sta, 3)`` unit vectors of stations spread uniformly over the sphere (seed 0)."""
    rng = np.random.default_rng(0)
    lat = np.degrees(np.arcsin(rng.uniform(-1, 1, n_sta)))
    lon = rng.uniform(-180, 180, n_sta)
    return station_ecef_km(lat, lon)[0]


def timed(fn, repeat: int):
    """Median, min, max wall time over ``repeat`` calls and the tracemalloc peak of one call."""
    fn()  # warm
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return statistics.median(times), min(times), max(times), peak / 2**20


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--samples", type=int, default=2880)
    parser.add_argument("--stations", type=int, default=100)
    args = parser.parse_args(argv)

    n, n_sta = args.samples, args.stations
    t = np.arange(n) * C.STEP_S
    unit = stations(n_sta)
    epoch = sky.parse_epoch(sky.DEFAULT_EPOCH)
    g0 = sky.greenwich_angle_rad(epoch)
    sun = sky.sun_direction(epoch, t)

    def chain():
        e = sky.sun_elevation_sine(
            sky.sun_direction(epoch, t), t, sky.greenwich_angle_rad(epoch), unit
        )
        return sky.dark_mask(e)

    rows = [
        ("Sun direction, hourly nodes", lambda: sky.sun_direction(epoch, t)),
        ("Sun direction, every sample", lambda: sky.sun_direction(epoch, t, node_step_s=None)),
        ("Greenwich angle", lambda: sky.greenwich_angle_rad(epoch)),
        (
            "elevation sine + night mask",
            lambda: sky.dark_mask(sky.sun_elevation_sine(sun, t, g0, unit)),
        ),
        ("elevations (arcsine)", lambda: sky.sun_elevation_rad(sun, t, g0, unit)),
        ("whole chain", chain),
    ]
    print(f"{n} samples x {n_sta} stations, epoch {sky.DEFAULT_EPOCH}, {args.repeat} runs")
    print(f"{'step':34s} {'median s':>10s} {'min s':>10s} {'max s':>10s} {'peak MiB':>9s}")
    for name, fn in rows:
        med, lo, hi, peak = timed(fn, args.repeat)
        print(f"warm  {name:28s} {med:10.5f} {lo:10.5f} {hi:10.5f} {peak:9.1f}")

    walls, rss = [], []
    phases = {"import_s": [], "open_s": [], "chain_s": []}
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-c", COLD_CODE.format(n=n, n_sta=n_sta)],
            check=True,
            capture_output=True,
            text=True,
        )
        walls.append(time.perf_counter() - t0)
        rec = json.loads(out.stdout)
        for key, values in phases.items():
            values.append(rec[key])
        rss.append(rec["rss_mib"])
    cold_rows = [
        ("whole process (python -c)", walls, f"{max(rss):9.1f} (RSS)"),
        ("  import numpy, qsatnet.sky", phases["import_s"], ""),
        ("  open DE421 + timescale", phases["open_s"], ""),
        ("  first chain", phases["chain_s"], ""),
    ]
    for name, values, extra in cold_rows:
        print(
            f"cold  {name:28s} {statistics.median(values):10.5f} {min(values):10.5f} "
            f"{max(values):10.5f} {extra}"
        )

    worst_interp_arcsec, worst_gmst_rad = 0.0, 0.0
    for text in sky.SEASONS:
        ep = sky.parse_epoch(text)
        exact = sky.sun_direction(ep, t, node_step_s=None)
        approx = sky.sun_direction(ep, t)
        cos = np.clip(np.sum(exact * approx, axis=1), -1.0, 1.0)
        worst_interp_arcsec = max(
            worst_interp_arcsec, float(np.degrees(np.arccos(cos)).max() * 3600)
        )
        gmst = np.radians(sky._skyfield_time(ep, t).gmst * 15.0)
        model = sky.greenwich_angle_rad(ep) + C.EARTH_ROTATION_RAD_PER_S * t
        diff = np.abs(np.angle(np.exp(1j * (gmst - model)))).max()
        worst_gmst_rad = max(worst_gmst_rad, float(diff))
    print(f"interpolation error (hourly nodes, seasons): {worst_interp_arcsec:.4f} arcsec max")
    print(
        f"GMST(epoch) + w_E t vs Skyfield GMST at every sample (seasons): {worst_gmst_rad:.2e} rad "
        f"max ({np.degrees(worst_gmst_rad) * 3600:.4f} arcsec)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
