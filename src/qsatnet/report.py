"""The study report: every figure and table of the evaluation, drawn from the run store alone.

The report never simulates. It reads each run's stored iterations, reduces them to a
:class:`RunResult`, turns those into plain figure data (:class:`BarChart`, :class:`LineChart`,
:class:`MapData`: values, labels and titles, no matplotlib objects) and only then draws. Tests
check the data; drawing is a few shared helpers.

Figures (SPEC.md s.9):

1. best rate by D and method, per station set, baselines beside (:func:`rate_by_method`);
2. best-so-far rate versus simulator calls, per (D, station set) (:func:`convergence`);
3. the 5-orbit comparison of methods across station sets (:func:`five_orbit_comparison`);
4. the simulator call at which each method first reached its final best (:func:`first_call_of_best`);
5. maps of each station set (:func:`station_maps`) and of the best constellation's ground tracks
   per (station set, D) (:func:`track_maps`).

Counting: an iteration is a *simulator call* iff it is feasible and not cached (the design was not
simulated earlier in the run). Calls and iterations are numbered from 1.

Drawing uses :class:`matplotlib.figure.Figure` with the Agg canvas directly and never imports
pyplot: the report renders headless without selecting a global backend, so importing this module
in a notebook leaves the user's backend alone, and no figure lingers in pyplot's registry.
"""

from __future__ import annotations

import csv
import html
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from qsatnet import constants as C
from qsatnet.errors import QsatnetError
from qsatnet.orbits import Constellation
from qsatnet.runs.store import RunStore
from qsatnet.scenario import OrbitPlane
from qsatnet.search.baselines import BASELINES
from qsatnet.search.optimizers import METHODS
from qsatnet.stations import land_geometry

STORE_FILE = "runs.sqlite"
DPI = 110
# The study's headline comparison is at five planes (SPEC.md s.9).
COMPARISON_ORBITS = 5
TRACK_PERIODS = 3
TRACK_STEP_S = 30.0

_BASELINE_LABELS = {"equispaced": "equispaced (baseline)", "brute-force": "brute-force (baseline)"}
_RATE_LABEL = "best rate (EPR pairs/s)"


# --- stored results -------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunResult:
    """One run (a table cell) reduced from its stored iterations.

    Attributes:
        name, method, orbits, stations, seed: the run's identity; ``orbits`` is D.
        altitude_km: the scenario's altitude (for ground tracks).
        j2: whether the scenario adds J2 precession (for ground tracks).
        best_rate_epr_per_s: the highest stored rate, None if no feasible iteration.
        best_inclinations_deg, best_counts: the design that first reached it, ``(D,)`` each.
        iterations: stored iterations (penalised and cached ones included).
        simulator_calls: iterations that were feasible and not cached.
        first_iteration_of_best: 1-based iteration that first reached the best, or None.
        first_call_of_best: 1-based simulator call that first reached the best, or None.
        best_so_far_epr_per_s: ``(simulator_calls,)`` best rate after each call, pairs/s.
        trials: ``[(label, rate_epr_per_s), ...]`` for baselines, empty for optimisers.
    """

    name: str
    method: str
    orbits: int
    stations: str
    seed: int
    altitude_km: float
    j2: bool
    best_rate_epr_per_s: float | None
    best_inclinations_deg: list[float]
    best_counts: list[int]
    iterations: int
    simulator_calls: int
    first_iteration_of_best: int | None
    first_call_of_best: int | None
    best_so_far_epr_per_s: list[float]
    trials: list[tuple[str, float | None]] = field(default_factory=list)

    @property
    def is_baseline(self) -> bool:
        return self.method in BASELINES


def reduce_run(info, rows: list[dict]) -> RunResult:
    """Reduce one run's stored iterations to its :class:`RunResult`.

    Args:
        info: the run's :class:`qsatnet.runs.store.RunInfo`.
        rows: its iterations, in order, as returned by :meth:`RunStore.iterations`.

    Returns:
        The run's result.
    """
    best, best_row, first_iter, first_call = None, None, None, None
    calls, curve = 0, []
    for r in rows:
        is_call = r["feasible"] and not r["cached"]
        calls += is_call
        rate = r["rate"]
        # The first iteration to reach a new best is always a call: a cached design repeats a
        # rate already seen, so it cannot be strictly higher than the best so far.
        if rate is not None and (best is None or rate > best):
            best, best_row, first_iter, first_call = rate, r, r["iteration"] + 1, calls
        if is_call:
            curve.append(best)
    scenario = info.config.get("scenario", {})
    trials = [(r.get("label") or "", r["rate"]) for r in rows] if info.method in BASELINES else []
    return RunResult(
        name=info.name,
        method=info.method,
        orbits=info.orbits,
        stations=info.stations,
        seed=info.seed,
        altitude_km=float(scenario.get("altitude_km", C.ALTITUDE_KM)),
        j2=bool(scenario.get("j2", False)),
        best_rate_epr_per_s=best,
        best_inclinations_deg=list(best_row["inclinations"]) if best_row else [],
        best_counts=list(best_row["counts"]) if best_row else [],
        iterations=len(rows),
        simulator_calls=calls,
        first_iteration_of_best=first_iter,
        first_call_of_best=first_call,
        best_so_far_epr_per_s=curve,
        trials=trials,
    )


def load_results(store: RunStore) -> tuple[list[RunResult], dict[str, list[dict]]]:
    """Every run of the store as a result, and each station set's stations.

    Args:
        store: an open run store.

    Returns:
        ``(results, station_lists)``: results in table order (station set, D, method, seed);
        ``station_lists[set]`` is the station list stored with the first run of that set.
    """
    results, station_lists = [], {}
    for info in store.runs():
        results.append(reduce_run(info, store.iterations(info.name)))
        station_lists.setdefault(info.stations, store.station_list(info.name))
    results.sort(key=lambda r: (r.stations, r.orbits, _method_rank(r.method), r.seed, r.name))
    return results, station_lists


def _method_rank(method: str) -> tuple[int, str]:
    order = list(METHODS) + list(BASELINES)
    return (order.index(method) if method in order else len(order), method)


def _methods(results: list[RunResult]) -> list[str]:
    """Optimiser methods present, in the study's order."""
    return sorted({r.method for r in results if not r.is_baseline}, key=_method_rank)


def _station_sets(results: list[RunResult]) -> list[str]:
    return sorted({r.stations for r in results})


def _orbit_counts(results: list[RunResult]) -> list[int]:
    return sorted({r.orbits for r in results})


# --- figure data ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class BarSeries:
    """One legend entry of a grouped bar chart; every list has one entry per group (None = absent).

    Attributes:
        label: legend label.
        values: bar heights.
        mean: a marker drawn over the bar with whiskers ``low``..``high`` (None: whiskers on the bar).
        low, high: whisker ends (the min and max across seeds), None for no whisker.
        points: per-seed values drawn as dots.
    """

    label: str
    values: list[float | None]
    mean: list[float | None] | None = None
    low: list[float | None] | None = None
    high: list[float | None] | None = None
    points: list[list[float]] | None = None


@dataclass(frozen=True)
class BarChart:
    """A grouped bar chart: ``groups`` on the x axis, one bar per series in each group."""

    title: str
    xlabel: str
    ylabel: str
    groups: list[str]
    series: list[BarSeries]


@dataclass(frozen=True)
class Line:
    """One line with an optional band; ``x``, ``y``, ``low``, ``high`` have equal lengths."""

    label: str
    x: list[float]
    y: list[float]
    low: list[float] | None = None
    high: list[float] | None = None


@dataclass(frozen=True)
class LineChart:
    """Lines with min-max bands, plus horizontal reference levels ``[(label, value), ...]``."""

    title: str
    xlabel: str
    ylabel: str
    lines: list[Line]
    references: list[tuple[str, float]] = field(default_factory=list)


@dataclass(frozen=True)
class Track:
    """One orbital plane on a map.

    Attributes:
        label: legend label with the plane's inclination and satellite count.
        lon_deg, lat_deg: ``(n_point,)`` one satellite's ground track, NaN where it crosses the
            antimeridian so that the line breaks there.
        sat_lon_deg, sat_lat_deg: ``(count,)`` the plane's satellites at t = 0.
    """

    label: str
    lon_deg: list[float]
    lat_deg: list[float]
    sat_lon_deg: list[float]
    sat_lat_deg: list[float]


@dataclass(frozen=True)
class MapData:
    """A plate carrée map over the land outline: stations and optional ground tracks."""

    title: str
    station_lon_deg: list[float]
    station_lat_deg: list[float]
    tracks: list[Track] = field(default_factory=list)


def _stats(values: list[float]) -> tuple[float | None, float | None, float | None, float | None]:
    """(best, mean, min, max) of the values, all None if there are none."""
    if not values:
        return None, None, None, None
    return max(values), float(np.mean(values)), min(values), max(values)


def _bests(results: list[RunResult], method: str, stations: str, orbits: int) -> list[float]:
    """Best rates of the matching runs (one per seed), runs with no feasible point left out."""
    return [
        r.best_rate_epr_per_s
        for r in results
        if r.method == method
        and r.stations == stations
        and r.orbits == orbits
        and r.best_rate_epr_per_s is not None
    ]


def _rate_series(
    results: list[RunResult], stations_per_group: list[str], orbits_per_group: list[int]
) -> list[BarSeries]:
    """Rate bars (best over seeds, mean and min-max across seeds) for each method and baseline."""
    series = []
    for method in _methods(results) + [b for b in BASELINES if any(r.method == b for r in results)]:
        cols = [_bests(results, method, s, d) for s, d in zip(stations_per_group, orbits_per_group)]
        if not any(cols):
            continue
        stats = [_stats(c) for c in cols]
        series.append(
            BarSeries(
                label=_BASELINE_LABELS.get(method, method),
                values=[s[0] for s in stats],
                mean=[s[1] for s in stats],
                low=[s[2] for s in stats],
                high=[s[3] for s in stats],
                points=cols,
            )
        )
    return series


def rate_by_method(results: list[RunResult]) -> dict[str, BarChart]:
    """Figure 1: the best rate by D and method, one chart per station set, baselines beside.

    Each bar is the best over seeds; its marker is the mean across seeds with min-max whiskers.

    Args:
        results: the store's runs (:func:`load_results`).

    Returns:
        ``{station_set: chart}``; groups are the D values, series the methods then the baselines.
    """
    charts = {}
    for stations in _station_sets(results):
        orbits = _orbit_counts([r for r in results if r.stations == stations])
        charts[stations] = BarChart(
            title=f"Best day-average rate by D and method: {stations} stations",
            xlabel="orbital planes D",
            ylabel=_RATE_LABEL,
            groups=[f"D = {d}" for d in orbits],
            series=_rate_series(results, [stations] * len(orbits), orbits),
        )
    return charts


def _mean_curve(curves: list[list[float]]) -> tuple[list[float], list[float], list[float]]:
    """Mean, min and max across curves of different lengths.

    A run that made fewer calls holds its final best beyond its last call: its budget of
    iterations was spent, and that best is what it delivered.
    """
    n = max(len(c) for c in curves)
    grid = np.array([c + [c[-1]] * (n - len(c)) for c in curves], dtype=float)
    return grid.mean(axis=0).tolist(), grid.min(axis=0).tolist(), grid.max(axis=0).tolist()


def convergence(results: list[RunResult]) -> dict[tuple[int, str], LineChart]:
    """Figure 2: best-so-far rate versus simulator calls, one chart per (D, station set).

    One line per method: the mean across seeds, with a min-max band when there is more than one
    seed. The baselines' best rates are horizontal references.

    Args:
        results: the store's runs.

    Returns:
        ``{(D, station_set): chart}``, only for cells with an optimiser run that made a call.
    """
    charts = {}
    for stations in _station_sets(results):
        for d in _orbit_counts([r for r in results if r.stations == stations]):
            cell = [r for r in results if r.stations == stations and r.orbits == d]
            lines = []
            for method in _methods(cell):
                curves = [
                    r.best_so_far_epr_per_s
                    for r in cell
                    if r.method == method and r.best_so_far_epr_per_s
                ]
                if not curves:
                    continue
                mean, low, high = _mean_curve(curves)
                many = len(curves) > 1
                lines.append(
                    Line(
                        label=f"{method} (mean of {len(curves)} seeds)"
                        if many
                        else f"{method} (1 seed)",
                        x=list(range(1, len(mean) + 1)),
                        y=mean,
                        low=low if many else None,
                        high=high if many else None,
                    )
                )
            if not lines:
                continue
            refs = [
                (_BASELINE_LABELS[r.method], r.best_rate_epr_per_s)
                for r in cell
                if r.is_baseline and r.best_rate_epr_per_s is not None
            ]
            charts[(d, stations)] = LineChart(
                title=f"Best-so-far rate vs simulator calls: D = {d}, {stations} stations",
                xlabel="simulator calls",
                ylabel="best-so-far rate (EPR pairs/s)",
                lines=lines,
                references=refs,
            )
    return charts


def five_orbit_comparison(results: list[RunResult]) -> BarChart:
    """Figure 3: methods compared across station sets at D = 5.

    If no run has D = 5, the largest D present is shown and the title says so.

    Args:
        results: the store's runs.

    Returns:
        A chart whose groups are the station sets and whose series are methods and baselines.
    """
    present = _orbit_counts(results)
    if COMPARISON_ORBITS in present:
        d, title = COMPARISON_ORBITS, f"Methods across station sets at D = {COMPARISON_ORBITS}"
    else:
        d = present[-1]
        title = (
            f"Methods across station sets at D = {d} "
            f"(no D = {COMPARISON_ORBITS} runs; largest D shown)"
        )
    sets = _station_sets(results)
    return BarChart(
        title=title,
        xlabel="station set",
        ylabel=_RATE_LABEL,
        groups=sets,
        series=_rate_series(results, sets, [d] * len(sets)),
    )


def first_call_of_best(results: list[RunResult]) -> dict[str, BarChart]:
    """Figure 4: the simulator call at which each method first reached its final best.

    Bars are the mean across seeds, whiskers the min and max, dots the seeds.

    Args:
        results: the store's runs.

    Returns:
        ``{station_set: chart}`` with the D values as groups and one series per method.
    """
    charts = {}
    for stations in _station_sets(results):
        opt = [r for r in results if r.stations == stations and not r.is_baseline]
        orbits = _orbit_counts(opt)
        series = []
        for method in _methods(opt):
            cols = [
                [
                    float(r.first_call_of_best)
                    for r in opt
                    if r.method == method and r.orbits == d and r.first_call_of_best is not None
                ]
                for d in orbits
            ]
            stats = [_stats(c) for c in cols]
            series.append(
                BarSeries(
                    label=method,
                    values=[s[1] for s in stats],
                    low=[s[2] for s in stats],
                    high=[s[3] for s in stats],
                    points=cols,
                )
            )
        if series:
            charts[stations] = BarChart(
                title=f"Simulator call that first reached the final best: {stations} stations",
                xlabel="orbital planes D",
                ylabel="first call of the final best",
                groups=[f"D = {d}" for d in orbits],
                series=series,
            )
    return charts


def station_maps(station_lists: dict[str, list[dict]]) -> dict[str, MapData]:
    """Figure 5a: each station set on the world map.

    Args:
        station_lists: ``{station_set: [{"name", "lat_deg", "lon_deg", ...}, ...]}``.

    Returns:
        ``{station_set: map}``.
    """
    return {
        name: MapData(
            title=f"{name} stations ({len(recs)})",
            station_lon_deg=[float(s["lon_deg"]) for s in recs],
            station_lat_deg=[float(s["lat_deg"]) for s in recs],
        )
        for name, recs in sorted(station_lists.items())
    }


def ground_tracks(
    inclinations_deg,
    counts,
    altitude_km: float,
    j2: bool = False,
    periods: float = TRACK_PERIODS,
    step_s: float = TRACK_STEP_S,
) -> list[Track]:
    """Ground tracks of a design: one satellite per non-empty plane, and all satellites at t = 0.

    Args:
        inclinations_deg: ``(D,)`` plane inclinations, deg.
        counts: ``(D,)`` satellites per plane; empty planes are left out.
        altitude_km: orbit altitude, km.
        j2: add J2 nodal precession, as the scenario did.
        periods: track length in orbital periods.
        step_s: sampling step, s.

    Returns:
        One :class:`Track` per non-empty plane, in plane order.
    """
    planes = [OrbitPlane(float(i), int(c)) for i, c in zip(inclinations_deg, counts) if int(c) > 0]
    if not planes:
        return []
    const = Constellation.from_planes(planes, altitude_km)
    t_s = np.arange(0.0, periods * const.period_s + step_s, step_s)
    first = np.searchsorted(const.plane, np.arange(len(planes)))
    lat, lon = _lat_lon_deg(const.positions_ecef_km(t_s, j2=j2)[:, first])
    lat0, lon0 = _lat_lon_deg(const.positions_ecef_km(np.zeros(1), j2=j2)[0])
    tracks = []
    for k, p in enumerate(planes):
        mine = const.plane == k
        tlon, tlat = _break_at_antimeridian(lon[:, k], lat[:, k])
        tracks.append(
            Track(
                label=f"{p.inclination_deg:.1f} deg, {p.count} sats",
                lon_deg=tlon.tolist(),
                lat_deg=tlat.tolist(),
                sat_lon_deg=lon0[mine].tolist(),
                sat_lat_deg=lat0[mine].tolist(),
            )
        )
    return tracks


def _lat_lon_deg(ecef_km: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Geocentric latitude and longitude of ``(..., 3)`` Earth-fixed positions, deg."""
    x, y, z = ecef_km[..., 0], ecef_km[..., 1], ecef_km[..., 2]
    return np.degrees(np.arctan2(z, np.hypot(x, y))), np.degrees(np.arctan2(y, x))


def _break_at_antimeridian(
    lon_deg: np.ndarray, lat_deg: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Insert NaN between samples whose longitudes jump by more than 180 deg (a wrap, not motion)."""
    jumps = np.flatnonzero(np.abs(np.diff(lon_deg)) > 180.0) + 1
    return np.insert(lon_deg, jumps, np.nan), np.insert(lat_deg, jumps, np.nan)


def best_optimizer_runs(results: list[RunResult]) -> dict[tuple[str, int], RunResult]:
    """The optimiser run with the highest best rate per (station set, D)."""
    best: dict[tuple[str, int], RunResult] = {}
    for r in results:
        if r.is_baseline or r.best_rate_epr_per_s is None:
            continue
        key = (r.stations, r.orbits)
        if key not in best or r.best_rate_epr_per_s > best[key].best_rate_epr_per_s:
            best[key] = r
    return dict(sorted(best.items()))


def track_maps(
    results: list[RunResult], station_lists: dict[str, list[dict]]
) -> dict[tuple[str, int], MapData]:
    """Figure 5b: ground tracks of the best constellation of each (station set, D).

    Args:
        results: the store's runs.
        station_lists: the station sets, drawn faintly under the tracks.

    Returns:
        ``{(station_set, D): map}``, one colour (track) per plane.
    """
    maps = {}
    for (stations, d), r in best_optimizer_runs(results).items():
        recs = station_lists.get(stations, [])
        maps[(stations, d)] = MapData(
            title=(
                f"Best constellation, D = {d}, {stations} stations: "
                f"{r.best_rate_epr_per_s:.4g} EPR pairs/s ({r.method}, seed {r.seed})"
            ),
            station_lon_deg=[float(s["lon_deg"]) for s in recs],
            station_lat_deg=[float(s["lat_deg"]) for s in recs],
            tracks=ground_tracks(r.best_inclinations_deg, r.best_counts, r.altitude_km, r.j2),
        )
    return maps


# --- table ----------------------------------------------------------------------------------------
TABLE_COLUMNS = (
    "method",
    "stations",
    "D",
    "seed",
    "best_rate_epr_per_s",
    "inclinations_deg",
    "counts",
    "iterations",
    "simulator_calls",
    "first_call_of_best",
    "first_iteration_of_best",
    "run",
)


def table_rows(results: list[RunResult]) -> list[dict[str, str]]:
    """One row per run (cell) with the :data:`TABLE_COLUMNS`, formatted as text."""

    def opt(v):
        return "" if v is None else str(v)

    return [
        {
            "method": r.method,
            "stations": r.stations,
            "D": str(r.orbits),
            "seed": str(r.seed),
            "best_rate_epr_per_s": ""
            if r.best_rate_epr_per_s is None
            else f"{r.best_rate_epr_per_s:.6g}",
            "inclinations_deg": " ".join(f"{i:.2f}" for i in r.best_inclinations_deg),
            "counts": " ".join(str(c) for c in r.best_counts),
            "iterations": str(r.iterations),
            "simulator_calls": str(r.simulator_calls),
            "first_call_of_best": opt(r.first_call_of_best),
            "first_iteration_of_best": opt(r.first_iteration_of_best),
            "run": r.name,
        }
        for r in results
    ]


# --- drawing --------------------------------------------------------------------------------------
def _new_figure(width_in: float, height_in: float):
    fig = Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def draw_bars(chart: BarChart, path: Path) -> Path:
    """Draw a grouped bar chart with whiskers and per-seed dots to a PNG.

    Each group holds only the series present in it (D = 1 has brute force, D >= 2 equispaced), so
    bars sit side by side without gaps; a series keeps its colour across groups.
    """
    fig, ax = _new_figure(
        max(6.5, 2.5 + 0.45 * sum(v is not None for s in chart.series for v in s.values)), 4.2
    )
    width = 0.8 / max(
        1, max(sum(s.values[g] is not None for s in chart.series) for g in range(len(chart.groups)))
    )
    labelled = set()
    for g in range(len(chart.groups)):
        present = [k for k, s in enumerate(chart.series) if s.values[g] is not None]
        for slot, k in enumerate(present):
            s = chart.series[k]
            x = g + width * (slot - (len(present) - 1) / 2)
            ax.bar(
                x, s.values[g], width * 0.9, color=f"C{k}", label=None if k in labelled else s.label
            )
            labelled.add(k)
            centre = (s.mean or s.values)[g]
            if s.low is not None and None not in (centre, s.low[g], s.high[g]):
                ax.errorbar(
                    [x],
                    [centre],
                    yerr=[[centre - s.low[g]], [s.high[g] - centre]],
                    fmt="o" if s.mean else "none",
                    color="black",
                    markersize=3,
                    capsize=3,
                    linewidth=1,
                )
            if s.points and s.points[g]:
                ax.plot([x] * len(s.points[g]), s.points[g], ".", color="0.3", markersize=4)
    ax.set_xticks(range(len(chart.groups)), chart.groups)
    ax.set_xlabel(chart.xlabel)
    ax.set_ylabel(chart.ylabel)
    ax.set_title(chart.title, fontsize=10)
    _legend_outside(ax)
    return _save(fig, path)


def _legend_outside(ax) -> None:
    # Beside the axes, so that it never hides a bar or a line.
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)


def draw_lines(chart: LineChart, path: Path) -> Path:
    """Draw lines with min-max bands and dashed reference levels to a PNG."""
    fig, ax = _new_figure(8.0, 4.2)
    for k, line in enumerate(chart.lines):
        ax.plot(line.x, line.y, color=f"C{k}", label=line.label, linewidth=1.4)
        if line.low is not None:
            ax.fill_between(line.x, line.low, line.high, color=f"C{k}", alpha=0.2, linewidth=0)
    for k, (label, value) in enumerate(chart.references):
        ax.axhline(value, color="0.4", linestyle=("--", ":", "-.")[k % 3], linewidth=1, label=label)
    ax.set_xlabel(chart.xlabel)
    ax.set_ylabel(chart.ylabel)
    ax.set_title(chart.title, fontsize=10)
    _legend_outside(ax)
    return _save(fig, path)


def draw_map(data: MapData, path: Path) -> Path:
    """Draw a plate carrée map: land outline, stations, and each plane's track in its own colour."""
    fig, ax = _new_figure(9.0, 4.9)
    for poly in land_geometry().geoms:
        lon, lat = poly.exterior.xy
        ax.plot(lon, lat, color="0.55", linewidth=0.5)
    faint = bool(data.tracks)
    ax.plot(
        data.station_lon_deg,
        data.station_lat_deg,
        "^",
        markersize=3 if faint else 4,
        color="0.35" if faint else "C3",
        label="stations",
        linestyle="none",
    )
    for k, tr in enumerate(data.tracks):
        colour = f"C{k % 10}"
        ax.plot(tr.lon_deg, tr.lat_deg, color=colour, linewidth=0.9, label=tr.label)
        ax.plot(
            tr.sat_lon_deg,
            tr.sat_lat_deg,
            "o",
            color=colour,
            markersize=4,
            markeredgecolor="black",
            markeredgewidth=0.4,
        )
    ax.set_xlim(-180, 180)
    ax.set_ylim(-90, 90)
    ax.set_aspect("equal")
    ax.set_xticks(range(-180, 181, 60))
    ax.set_yticks(range(-90, 91, 30))
    ax.set_xlabel("longitude (deg)")
    ax.set_ylabel("latitude (deg)")
    ax.set_title(data.title, fontsize=10)
    ax.legend(fontsize=7, loc="lower left", ncol=2 if len(data.tracks) > 3 else 1)
    return _save(fig, path)


# --- the report -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote.

    Attributes:
        figures: ``[(title, png_path), ...]`` in report order.
        summary_csv, report_md, index_html: the table and the two pages.
    """

    figures: list[tuple[str, Path]]
    summary_csv: Path
    report_md: Path
    index_html: Path

    @property
    def paths(self) -> list[Path]:
        """Every written file."""
        return [p for _, p in self.figures] + [self.summary_csv, self.report_md, self.index_html]


def _slug(text: str) -> str:
    # Station sets may be CSV paths; keep file names portable.
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "stations"


def write_report(out_dir: str | Path) -> ReportFiles:
    """Draw every figure and table of the study from ``out_dir/runs.sqlite``, without simulating.

    Writes into ``out_dir``: ``rate_by_method_<set>.png``, ``convergence_D<D>_<set>.png``,
    ``five_orbits.png``, ``first_call_of_best_<set>.png``, ``stations_<set>.png``,
    ``tracks_D<D>_<set>.png``, ``summary.csv``, ``report.md`` and ``index.html`` (a
    self-contained page linking the PNGs by relative path).

    Args:
        out_dir: the study directory holding ``runs.sqlite``.

    Returns:
        The written files.

    Raises:
        QsatnetError: there is no store, it is not a qsatnet store, or it holds no runs.
    """
    out = Path(out_dir)
    store_path = out / STORE_FILE
    if not store_path.is_file():
        raise QsatnetError(f"no run store at '{store_path}'; run 'qsatnet study --out {out}' first")
    with RunStore(store_path, create=False) as store:
        results, station_lists = load_results(store)
    if not results:
        raise QsatnetError(
            f"the run store '{store_path}' holds no runs; run 'qsatnet study --out {out}' first"
        )

    figures: list[tuple[str, Path]] = []

    def add(title: str, draw, data, name: str) -> None:
        figures.append((title, draw(data, out / name)))

    for s, chart in rate_by_method(results).items():
        add(chart.title, draw_bars, chart, f"rate_by_method_{_slug(s)}.png")
    for (d, s), chart in convergence(results).items():
        add(chart.title, draw_lines, chart, f"convergence_D{d}_{_slug(s)}.png")
    chart = five_orbit_comparison(results)
    add(chart.title, draw_bars, chart, "five_orbits.png")
    for s, chart in first_call_of_best(results).items():
        add(chart.title, draw_bars, chart, f"first_call_of_best_{_slug(s)}.png")
    for s, m in station_maps(station_lists).items():
        add(m.title, draw_map, m, f"stations_{_slug(s)}.png")
    for (s, d), m in track_maps(results, station_lists).items():
        add(m.title, draw_map, m, f"tracks_D{d}_{_slug(s)}.png")

    rows = table_rows(results)
    summary_csv = out / "summary.csv"
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=TABLE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    summary_csv.write_text(buf.getvalue(), encoding="utf-8")

    report_md = out / "report.md"
    report_md.write_text(_markdown(figures, rows, results), encoding="utf-8")
    index_html = out / "index.html"
    index_html.write_text(_html(figures, rows, results), encoding="utf-8")
    return ReportFiles(figures, summary_csv, report_md, index_html)


_HEADINGS = {
    "method": "method",
    "stations": "stations",
    "D": "D",
    "seed": "seed",
    "best_rate_epr_per_s": "best rate (EPR/s)",
    "inclinations_deg": "inclinations (deg)",
    "counts": "counts",
    "iterations": "iterations",
    "simulator_calls": "simulator calls",
    "first_call_of_best": "first call of best",
    "first_iteration_of_best": "first iteration of best",
    "run": "run",
}

_NOTE = (
    "Calls and iterations count from 1. A simulator call is a feasible iteration whose design "
    "had not been simulated earlier in the run; penalised and cached iterations count as "
    "iterations only."
)


def _baseline_trials(results: list[RunResult]) -> list[tuple[str, list[tuple[str, float | None]]]]:
    # Brute force has 180 trials: the table keeps only the equispaced readings, the figures the best.
    return [(r.name, r.trials) for r in results if r.method == "equispaced" and r.trials]


def _fmt_rate(v: float | None) -> str:
    return "infeasible" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.6g}"


def _markdown(figures, rows, results) -> str:
    lines = ["# qsatnet study report", "", f"{len(rows)} runs. {_NOTE}", ""]
    for title, path in figures:
        lines += [f"## {title}", "", f"![{title}]({path.name})", ""]
    lines += [
        "## All runs",
        "",
        "| " + " | ".join(_HEADINGS[c] for c in TABLE_COLUMNS) + " |",
        "|" + "|".join("---" for _ in TABLE_COLUMNS) + "|",
    ]
    lines += ["| " + " | ".join(r[c] for c in TABLE_COLUMNS) + " |" for r in rows]
    trials = _baseline_trials(results)
    if trials:
        lines += ["", "## Equispaced baseline trials", ""]
        for name, ts in trials:
            lines.append(f"- {name}: " + ", ".join(f"{lab} {_fmt_rate(v)}" for lab, v in ts))
    return "\n".join(lines) + "\n"


def _html(figures, rows, results) -> str:
    e = html.escape
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        "<title>qsatnet study report</title>",
        (
            "<style>body{font-family:sans-serif;margin:2em;max-width:1100px}"
            "img{max-width:100%;border:1px solid #ddd}"
            "table{border-collapse:collapse;font-size:0.85em}"
            "th,td{border:1px solid #ccc;padding:2px 6px;text-align:right}"
            "th{background:#f0f0f0}</style>"
        ),
        "</head>",
        "<body>",
        "<h1>qsatnet study report</h1>",
        f"<p>{len(rows)} runs. {e(_NOTE)}</p>",
    ]
    for title, path in figures:
        parts += [f"<h2>{e(title)}</h2>", f'<img src="{e(path.name)}" alt="{e(title)}">']
    parts += [
        "<h2>All runs</h2>",
        "<table>",
        "<tr>" + "".join(f"<th>{e(_HEADINGS[c])}</th>" for c in TABLE_COLUMNS) + "</tr>",
    ]
    parts += [
        "<tr>" + "".join(f"<td>{e(r[c])}</td>" for c in TABLE_COLUMNS) + "</tr>" for r in rows
    ]
    parts.append("</table>")
    trials = _baseline_trials(results)
    if trials:
        parts += ["<h2>Equispaced baseline trials</h2>", "<ul>"]
        parts += [
            f"<li>{e(name)}: " + e(", ".join(f"{lab} {_fmt_rate(v)}" for lab, v in ts)) + "</li>"
            for name, ts in trials
        ]
        parts.append("</ul>")
    parts += ["</body>", "</html>"]
    return "\n".join(parts) + "\n"
