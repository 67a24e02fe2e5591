"""Benchmark of the three schedulers on synthetic days shaped like the reference workload.

Run: ``python benchmarks/bench_schedule.py [--quick]``. Prints one table row per workload and
scheduler: wall time per call (median, min, max over the runs), the time scaled to a whole day of
2880 samples, greedy-backoff rounds per sample, the share of samples that needed the rustworkx
fallback, and the summed rate relative to ``exact`` where that was run.

The workloads come from a seeded planar model, not from orbits: stations are drawn around a few
cluster centres (continents), satellites uniformly at every sample, a satellite sees the stations
within a radius, and a link's rate falls with the two ground distances. The radius is set so that
the reference workload has ~400 candidate links per sample, as SPEC.md section 5 reports.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from qsatnet.schedule import SCHEDULERS, greedy_backoff_with_stats, schedule

DAY_SAMPLES = 2880


def synthetic_links(rng, n_samples, n_sat, n_sta, radius, n_clusters=12, spread=0.03):
    """Candidate links of ``n_samples`` independent samples of the planar model.

    Args:
        rng: the generator.
        n_samples: number of samples.
        n_sat: satellites, redrawn uniformly in the unit square at every sample.
        n_sta: stations, fixed, Gaussian around ``n_clusters`` centres.
        radius: a satellite sees a station closer than this (unit-square lengths).
        n_clusters: number of station clusters.
        spread: standard deviation of the stations around their centre.

    Returns:
        ``(offsets, sat, sta_a, sta_b, rate)`` in the layout of :func:`qsatnet.schedule.schedule`.
    """
    centres = rng.uniform(0.15, 0.85, (n_clusters, 2))
    sta_xy = centres[rng.integers(n_clusters, size=n_sta)] + rng.normal(0, spread, (n_sta, 2))
    offsets = [0]
    parts = []
    for _ in range(n_samples):
        sat_xy = rng.uniform(0, 1, (n_sat, 2))
        d = np.linalg.norm(sat_xy[:, None, :] - sta_xy[None, :, :], axis=2)  # (n_sat, n_sta)
        s_list, a_list, b_list, r_list = [], [], [], []
        for s in np.flatnonzero((d < radius).sum(axis=1) >= 2):
            seen = np.flatnonzero(d[s] < radius)
            ia, ib = np.triu_indices(seen.shape[0], 1)
            a, b = seen[ia], seen[ib]
            # rate ~1e5 pairs/s overhead, falling with both slant distances
            r = 1e5 * np.exp(-3.0 * (d[s, a] + d[s, b]) / radius)
            s_list.append(np.full(a.shape[0], s))
            a_list.append(a)
            b_list.append(b)
            r_list.append(r)
        if s_list:
            parts.append([np.concatenate(x) for x in (s_list, a_list, b_list, r_list)])
            offsets.append(offsets[-1] + parts[-1][0].shape[0])
        else:
            offsets.append(offsets[-1])
    cat = [np.concatenate([p[i] for p in parts]) if parts else np.zeros(0) for i in range(4)]
    return (
        np.array(offsets, np.int64),
        cat[0].astype(np.int32),
        cat[1].astype(np.int32),
        cat[2].astype(np.int32),
        cat[3].astype(np.float64),
    )


WORKLOADS = {
    # name: (n_samples, n_sat, n_sta, radius, exact samples)
    "reference": (DAY_SAMPLES, 100, 100, 0.06, 96),
    "starlink-100": (DAY_SAMPLES, 1584, 100, 0.06, 24),
    "starlink-1000": (4, 1584, 1000, 0.04, 0),
}


def _simulated_links():
    """Candidate links of one day of the default scenario, from the simulator's own geometry."""
    from qsatnet.candidates import candidate_links
    from qsatnet.orbits import Constellation, time_grid_s
    from qsatnet.scenario import Scenario
    from qsatnet.simulation import scenario_stations

    sc = Scenario()
    stations = scenario_stations(sc)
    const = Constellation.from_planes(sc.orbits, sc.altitude_km)
    t_s = time_grid_s(sc.duration_s, sc.step_s)
    links = candidate_links(sc, stations, t_s, const)
    return links.arrays()[:5], links.n_sat, links.n_sta


def _time(n_runs, fn, *args, **kwargs):
    times = []
    out = None
    for _ in range(n_runs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        times.append(time.perf_counter() - t0)
    return np.array(times), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer samples on the big workloads")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--only", default=None, help="comma-separated workload names")
    ap.add_argument(
        "--sim",
        action="store_true",
        help="add the reference scenario's own links (qsatnet.simulation)",
    )
    args = ap.parse_args(argv)
    names = args.only.split(",") if args.only else list(WORKLOADS)

    # warm (compile or load from the numba cache) every kernel once
    warm = synthetic_links(np.random.default_rng(1), 4, 30, 30, 0.2)
    for m in SCHEDULERS:
        schedule(*warm, 30, 30, method=m)

    header = (
        f"{'workload':<14} {'method':<15} {'samples':>7} {'links/s.':>9} {'median s':>9} "
        f"{'min s':>8} {'max s':>8} {'s/day':>8} {'rounds':>6} {'fallbk':>7} {'vs exact':>9}"
    )
    print(header)
    print("-" * len(header))
    if args.sim:
        names.append("sim-reference")
    for name in names:
        if name == "sim-reference":
            links, n_sat, n_sta = _simulated_links()
            n_samples, n_exact = links[0].shape[0] - 1, 96
        else:
            n_samples, n_sat, n_sta, radius, n_exact = WORKLOADS[name]
            if args.quick and name != "reference":
                n_samples = min(n_samples, 96 if n_sta <= 100 else 2)
            rng = np.random.default_rng(12345)
            links = synthetic_links(rng, n_samples, n_sat, n_sta, radius)
        offsets, sat, a, b, rate = links
        lps = sat.shape[0] / max(n_samples, 1)
        exact_sub = None
        if n_exact:
            k = min(n_exact, n_samples)
            cut = offsets[k]
            exact_sub = (offsets[: k + 1], sat[:cut], a[:cut], b[:cut], rate[:cut])
            te, me = _time(args.runs, schedule, *exact_sub, n_sat, n_sta, method="exact")
            exact_total = rate[:cut][me].sum()
        for method in SCHEDULERS:
            rounds = fb = ""
            if method == "exact":
                if exact_sub is None:
                    continue
                times, k_used, ratio = te, k, 1.0
            else:
                times, mask = _time(args.runs, schedule, *links, n_sat, n_sta, method=method)
                k_used = n_samples
                ratio = (
                    rate[: offsets[k]][mask[: offsets[k]]].sum() / exact_total if n_exact else None
                )
                if method == "greedy-backoff":
                    _, r, f = greedy_backoff_with_stats(*links, n_sat, n_sta)
                    busy = np.diff(offsets) > 0
                    rounds = f"{r[busy].mean():.3f}"
                    fb = f"{f.mean():.1%}"
            per_day = np.median(times) * DAY_SAMPLES / k_used
            rtxt = f"{ratio:.5f}" if ratio is not None else "-"
            print(
                f"{name:<14} {method:<15} {k_used:>7} {lps:>9.0f} {np.median(times):>9.4f} "
                f"{times.min():>8.4f} {times.max():>8.4f} {per_day:>8.3f} {rounds:>6} {fb:>7} "
                f"{rtxt:>9}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
