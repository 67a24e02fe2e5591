"""The study report: every figure and table of the evaluation, drawn from the run store alone.

The report never simulates. It reads each run's stored iterations (:mod:`qsatnet.runs.history`),
reduces them to a :class:`RunResult`, groups the runs by the scenario they were scored on, turns
each group into plain figure data (:class:`BarChart`, :class:`LineChart`, :class:`MapData`:
values, labels and titles, no matplotlib objects) and only then draws. Tests check the data;
drawing is a few shared helpers.

Scenario groups: a rate only compares with rates of the same scenario, so runs are grouped by
everything that changes the metric: every stored scenario field but the orbits (each run's
constellation comes from its designs), the content of the station list (a hash of names and
coordinates), and the number of satellites N. Nothing ranks runs of two groups together, and a
rate is called a day-average only for a full-day (86400 s) scenario.

The report opens with the recommended constellation of each group (:func:`recommendations`):
the best design stored, its figures, its gain over the reference design and the best baseline,
who found it, and the caveats that apply. Then, per group (SPEC.md s.9):

1. best rate by D and method, baselines beside (:func:`rate_by_method`);
2. best-so-far rate versus simulator calls, per D (:func:`convergence`);
3. the simulator call at which each method first reached its final best (:func:`first_call_of_best`);
4. maps of the station set (:func:`station_maps`) and of the best constellation's ground tracks
   per D (:func:`track_maps`);

and across groups, the 5-orbit comparison of methods (:func:`five_orbit_comparison`).

Seeds: a figure over seeds draws their spread, never a mean: bars (and curves, call by call) at
the median of N seeds, whiskers (bands) at the range min-max, a dot per seed; the legend says
"median of N seeds, range min-max". One seed draws no whisker or band.

Protocols: each run stored the protocol it followed (``default`` or ``paper``, SPEC.md s.8;
runs stored before there was a choice followed ``default``) and what its budget counted
(iterations, or simulator calls). The run tables name both, and the report's opening says
which protocol the study used (:func:`protocol_text`, :func:`budget_text`).

Objectives: a run maximises the rate unless it stored another objective (``jain``, ``key``, ...;
runs stored before there was a choice maximised the rate), or it searched a front of two or
three figures (``nsga2``, ``parego``). The run tables name each run's objective, and the text
names the best value of a run's objective where it is not the rate. The fronts of a scenario
group are compared per D and list of objectives (:func:`front_groups`): a figure per pair of
figures (:func:`front_charts`) and the hypervolume of every run's front against one stated
reference point (:func:`reference_point`).

Unfinished runs: a run whose stored status is not ``finished`` holds a best so far, not a
result; it is ``running`` while a process holds it and ``stopped`` when none does (interrupted,
or its process died: :meth:`qsatnet.runs.store.RunStore.run_is_held`). The run
tables give each run's status and how far it got (:attr:`RunResult.progress`). One rule holds in
every figure (:data:`UNFINISHED_RULE`, stated once on the page): medians, bars, whiskers and bands
are of finished runs only; the best-rate figures (by D and method, and the 5-orbit comparison)
draw each unfinished run's best so far apart, as a hollow circle, and the convergence figures
its best-so-far curve as a dashed line, each named in the legend; the first call of the final
best leaves unfinished runs out, as their final best is not known yet.

Counting: an iteration is a *simulator call* iff it is feasible and not cached (the design was not
simulated earlier in the run). Calls and iterations are numbered from 1.

Drawing uses :class:`matplotlib.figure.Figure` with the Agg canvas directly and never imports
pyplot: the report renders headless without selecting a global backend, so importing this module
in a notebook leaves the user's backend alone, and no figure lingers in pyplot's registry.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import html
import io
import json
import math
import re
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from qsatnet import constants as C
from qsatnet import sky
from qsatnet.errors import QsatnetError
from qsatnet.orbits import Constellation
from qsatnet.runs.history import Iteration, load_iterations
from qsatnet.runs.history import reduce_run as reduce_iterations
from qsatnet.runs.store import RunStore, canonical_json
from qsatnet.scenario import Scenario, stored_fields
from qsatnet.search.baselines import (
    BASELINES,
    NAIVE_BASELINES,
    REFERENCE,
    reference_trials,
    walker_label,
)
from qsatnet.search.multi import attainment_surfaces, hypervolume, nondominated
from qsatnet.search.optimizers import METHODS
from qsatnet.search.space import Design
from qsatnet.stations import land_geometry

STORE_FILE = "runs.sqlite"
DPI = 110
# The study's headline comparison is at five planes (SPEC.md s.9).
COMPARISON_ORBITS = 5
TRACK_PERIODS = 3
TRACK_STEP_S = 30.0
# The published search budget and brute-force grid (SPEC.md s.8-9): less is flagged as a caveat.
PUBLISHED_BUDGET = 1200
PUBLISHED_BRUTE_FORCE_STEP_DEG = 1.0
FULL_DAY_S = 86400.0

_RATE_LABEL = "best rate (EPR pairs/s)"
# Fields every scenario line names; any other field is named where it differs from the default.
_SCENARIO_HEADLINE = (
    "stations", "duration_s", "step_s", "altitude_km", "min_elevation_deg", "scheduler", "sky",
    "epoch", "epochs",
)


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
        scenario: the stored scenario without its orbits, fields missing from an older store
            filled with their defaults.
        n_satellites: N (stored with baselines; an optimiser run's feasible designs sum to it),
            None if the run holds no feasible design.
        stations_sha256: hash of the stored station list (names and coordinates).
        group: the scenario group's id (:func:`load_results`; the station set name unless two
            groups share it).
        budget: the stored budget (iterations) of the run.
        step_deg: the brute-force grid step, deg; None for other runs.
        best: the stored iteration that first reached the best (fidelity, coverage, numbers).
        min_sats: the least satellites per plane an optimiser run allowed (0: planes may be
            left empty, so D planes can fly every smaller D's design).
        objective: the figure a single-objective run maximised (``rate`` for runs stored
            before there was a choice, and for baselines).
        best_value: the best value of that objective (of a front's first figure), None if no
            feasible iteration.
        objectives: a front's figures with their senses, e.g. ``("rate:max",
            "satellites:min")``; empty for a single-objective run.
        front: ``(p, k)`` the front's non-dominated stored points, each its k figures in
            natural units (not negated), in the order first stored.
        total_bounds: ``(MIN, MAX)`` total satellites a run searched over, None if N was fixed
            (such a run has no single N: ``n_satellites`` is None).
        protocol: ``default`` (qsatnet's variants) or ``paper`` (the published GA and BO and
            baselines, SPEC.md s.8); ``default`` for runs stored before there was a choice.
        budget_unit: what the run's budget counted: ``iterations`` (every point asked, the
            default and all older runs) or ``calls`` (simulator calls only).
        status: ``finished``; ``running``, unfinished and held by a process now; or
            ``stopped``, unfinished and held by none (interrupted, or its process died).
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
    scenario: dict = field(default_factory=dict)
    n_satellites: int | None = None
    stations_sha256: str = ""
    group: str = ""
    budget: int = 0
    step_deg: float | None = None
    best: Iteration | None = None
    min_sats: int = 0
    objective: str = "rate"
    best_value: float | None = None
    objectives: tuple[str, ...] = ()
    front: list[tuple[float, ...]] = field(default_factory=list)
    total_bounds: tuple[int, int] | None = None
    protocol: str = "default"
    budget_unit: str = "iterations"
    status: str = "finished"

    @property
    def is_baseline(self) -> bool:
        return self.method in BASELINES

    @property
    def finished(self) -> bool:
        """Whether the run spent its budget (its best is final)."""
        return self.status == "finished"

    @property
    def spent(self) -> int:
        """What the run has spent of its budget, in the budget's unit (:attr:`budget_unit`)."""
        return self.simulator_calls if self.budget_unit == "calls" else self.iterations

    @property
    def progress(self) -> str:
        """``finished``, or the status and how far the run got: ``running: 140 of 1200
        iterations`` (``simulator calls`` where the budget counts them)."""
        if self.finished:
            return self.status
        unit = "simulator calls" if self.budget_unit == "calls" else "iterations"
        return f"{self.status}: {self.spent} of {self.budget} {unit}"

    @property
    def scenario_key(self) -> str:
        """Everything that makes two runs' rates comparable, as one canonical text."""
        key = {"scenario": self.scenario, "stations_sha256": self.stations_sha256,
               "n_satellites": self.n_satellites}
        if self.total_bounds is not None:
            key["total_bounds"] = list(self.total_bounds)
        return canonical_json(key)

    @property
    def objective_text(self) -> str:
        """The objective in words: ``jain``, or a front's ``rate:max, satellites:min``."""
        return ", ".join(self.objectives) if self.objectives else self.objective

    @property
    def head_objective(self) -> str:
        """The figure the run's best (and its best-so-far curve) is ranked by: the objective,
        or a front's first figure."""
        return self.objectives[0].split(":")[0] if self.objectives else self.objective

    @property
    def duration_s(self) -> float:
        return float(self.scenario.get("duration_s", C.DURATION_S))


def _default_scenario() -> dict:
    data = Scenario().to_dict()
    data.pop("orbits")
    return data


def station_list_sha256(station_list: list[dict]) -> str:
    """Hash of a station list's content (every stored field: names, coordinates, altitudes)."""
    return hashlib.sha256(canonical_json(station_list).encode("utf-8")).hexdigest()


def _signs(objectives) -> np.ndarray:
    """``(k,)`` +1 for each maximised figure of ``("name:max" | "name:min", ...)``, -1 for
    each minimised one: multiplied in, every figure is to maximise."""
    return np.array([-1.0 if o.split(":")[1] == "min" else 1.0 for o in objectives])


def stored_front(rows: list[dict], objectives) -> list[tuple[float, ...]]:
    """A multi-objective run's front from its stored iterations, as the driver's summary has
    it (:func:`qsatnet.runs.driver.stored_front`, which this module does not import: it pulls
    in the simulator).

    Args:
        rows: the run's stored iterations (:meth:`qsatnet.runs.store.RunStore.iterations`).
        objectives: ``("name:max" | "name:min", ...)`` the run's k figures.

    Returns:
        ``(p, k)`` the non-dominated feasible points in natural units, in the order stored; of
        exact ties the earliest.
    """
    rows = [r for r in rows if r["feasible"] and r.get("scores") is not None]
    if not rows:
        return []
    values = np.array([r["scores"] for r in rows], dtype=float)
    keep = nondominated(values * _signs(objectives))
    return [tuple(float(v) for v in row) for row in values[keep]]


def reduce_run(
    info,
    iterations: list[Iteration],
    station_list: list[dict] | None = None,
    rows: list[dict] | None = None,
) -> RunResult:
    """Reduce one run's stored iterations to its :class:`RunResult`.

    Args:
        info: the run's :class:`qsatnet.runs.store.RunInfo`.
        iterations: its iterations, in order (:func:`qsatnet.runs.history.load_iterations`).
        station_list: its stored station list (for the scenario group).
        rows: its stored iteration rows (:meth:`qsatnet.runs.store.RunStore.iterations`), for
            a multi-objective run's front; None: no front.

    Returns:
        The run's result.
    """
    red = reduce_iterations(iterations)
    best = red.best
    stored = stored_fields(info.config.get("scenario", {}))
    stored.pop("orbits", None)
    scenario = {**_default_scenario(), **stored}
    objectives = tuple(str(o) for o in info.config.get("objectives", ()))
    bounds = info.config.get("total_bounds")
    n_sat = info.config.get("n_total")
    if n_sat is None and bounds is None:
        n_sat = next((sum(it.counts) for it in iterations if it.feasible), None)
    is_baseline = info.method in BASELINES
    trials = [(it.label or "", it.rate_epr_per_s) for it in iterations] if is_baseline else []
    step = info.config.get("step_deg") if info.method == "brute-force" else None
    return RunResult(
        name=info.name,
        method=info.method,
        orbits=info.orbits,
        stations=info.stations,
        seed=info.seed,
        altitude_km=float(scenario["altitude_km"]),
        j2=bool(scenario["j2"]),
        best_rate_epr_per_s=red.best_rate_epr_per_s,
        best_inclinations_deg=list(best.inclinations_deg) if best else [],
        best_counts=list(best.counts) if best else [],
        iterations=red.iterations,
        simulator_calls=red.simulator_calls,
        first_iteration_of_best=red.first_iteration_of_best,
        first_call_of_best=red.first_call_of_best,
        best_so_far_epr_per_s=list(red.best_so_far_epr_per_s),
        trials=trials,
        scenario=scenario,
        n_satellites=None if n_sat is None else int(n_sat),
        stations_sha256=station_list_sha256(station_list or []),
        group=info.stations,
        budget=int(info.budget),
        step_deg=None if step is None else float(step),
        best=best,
        min_sats=int(info.config.get("min_sats", 0)),
        objective=str(info.config.get("objective", "rate")),
        best_value=best.score if best else None,
        objectives=objectives,
        front=stored_front(rows or [], objectives) if objectives else [],
        total_bounds=None if bounds is None else (int(bounds[0]), int(bounds[1])),
        protocol=str(info.config.get("protocol", "default")),
        budget_unit=str(info.config.get("budget_unit", "iterations")),
        status=str(info.status),
    )


def load_results(store: RunStore) -> tuple[list[RunResult], dict[str, list[dict]]]:
    """Every run of the store as a result, grouped by scenario, and each group's stations.

    A group's id is its station set's name, with a short hash of the scenario appended when
    two groups share a station set (say a 2-hour and a 24-hour run over ``population``).

    Args:
        store: an open run store.

    Returns:
        ``(results, station_lists)``: results in table order (group, D, method, seed);
        ``station_lists[group]`` is the station list stored with that group's runs.
    """
    results = []
    for info in store.runs():
        info = dataclasses.replace(info, status=store.status_now(info))
        recs = store.station_list(info.name)
        rows = store.iterations(info.name) if info.config.get("objectives") else None
        results.append((reduce_run(info, load_iterations(store, info.name), recs, rows), recs))
    # A run with no feasible design does not show N; it joins the one N its scenario has.
    def without_n(r: RunResult) -> tuple[str, str]:
        return canonical_json(r.scenario), r.stations_sha256

    known: dict[tuple[str, str], set[int]] = {}
    for r, _ in results:
        if r.n_satellites is not None:
            known.setdefault(without_n(r), set()).add(r.n_satellites)
    lists = {}
    for k, (r, recs) in enumerate(results):
        ns = known.get(without_n(r), set())
        if r.n_satellites is None and r.total_bounds is None and len(ns) == 1:
            r = dataclasses.replace(r, n_satellites=next(iter(ns)))
        results[k] = r
        lists.setdefault(r.scenario_key, recs)
    by_set: dict[str, set[str]] = {}
    for r in results:
        by_set.setdefault(r.stations, set()).add(r.scenario_key)
    ids = {}
    for stations, keys in by_set.items():
        for key in keys:
            suffix = hashlib.sha256(key.encode("utf-8")).hexdigest()[:6]
            ids[key] = stations if len(keys) == 1 else f"{stations}-{suffix}"
    results = [dataclasses.replace(r, group=ids[r.scenario_key]) for r in results]
    results.sort(key=lambda r: (r.group, r.orbits, _method_rank(r.method), r.seed, r.name))
    return results, {ids[k]: v for k, v in sorted(lists.items(), key=lambda kv: ids[kv[0]])}


def _method_rank(method: str) -> tuple[int, str]:
    order = list(METHODS) + list(BASELINES)
    return (order.index(method) if method in order else len(order), method)


def _methods(results: list[RunResult]) -> list[str]:
    """Optimiser methods present, in the study's order."""
    return sorted({r.method for r in results if not r.is_baseline}, key=_method_rank)


def _groups(results: list[RunResult]) -> list[str]:
    """Scenario group ids present, sorted."""
    return sorted({r.group or r.stations for r in results})


def _of_group(results: list[RunResult], group: str) -> list[RunResult]:
    return [r for r in results if (r.group or r.stations) == group]


def _orbit_counts(results: list[RunResult]) -> list[int]:
    return sorted({r.orbits for r in results})


# --- scenarios in words ---------------------------------------------------------------------------
def _duration_text(seconds: float) -> str:
    for unit, size in (("h", 3600.0), ("min", 60.0)):
        if seconds >= size and seconds % size == 0:
            return f"{seconds / size:g} {unit}"
    return f"{seconds:g} s"


def is_full_day(r: RunResult) -> bool:
    """Whether the run's scenario simulates exactly one day (its rate is a day-average)."""
    return r.duration_s == FULL_DAY_S


def rate_phrase(r: RunResult) -> str:
    """``day-average rate`` for a full-day scenario, else the averaging span in words."""
    if is_full_day(r):
        return "day-average rate"
    return f"mean rate over {_duration_text(r.duration_s)}"


def group_title(r: RunResult) -> str:
    """A group's short title: its station set, and its id where the set is not enough."""
    group = r.group or r.stations
    extra = "" if group == r.stations else f" (scenario {group[len(r.stations) + 1:]})"
    return f"{r.stations} stations{extra}"


def scenario_text(r: RunResult, n_stations: int | None = None) -> str:
    """The scenario a run was scored on, in one line: the headline fields, then every other
    field that differs from the default, then the station list's hash."""
    sc = r.scenario
    stations = sc.get("stations", r.stations)
    count = "" if n_stations is None else f"{n_stations} "
    n_sat = "unknown number of" if r.n_satellites is None else str(r.n_satellites)
    sats = f"{n_sat} satellites"
    if r.total_bounds is not None:
        sats = f"{r.total_bounds[0]} to {r.total_bounds[1]} satellites (searched)"
    parts = [
        f"{count}stations '{stations}'",
        f"{_duration_text(float(sc['duration_s']))} at {sc['step_s']:g} s steps",
        f"{sc['altitude_km']:g} km altitude",
        sats,
        f"min elevation {sc['min_elevation_deg']:g} deg",
        f"scheduler {sc['scheduler']}",
        "sky " + sky.days_text(sc.get("sky"), sc.get("epochs") or [sc.get("epoch")]),
    ]
    default = _default_scenario()
    others = [
        f"{k} = {v!r}" if isinstance(v, str) else f"{k} = {v}"
        for k, v in sorted(sc.items())
        if k not in _SCENARIO_HEADLINE and default.get(k, object()) != v
    ]
    text = ", ".join(parts)
    if others:
        text += "; " + ", ".join(others)
    return f"{text}; station list sha256 {r.stations_sha256[:12]}"


# --- protocols in words ---------------------------------------------------------------------------
# What each protocol (qsatnet.search.optimizers.PROTOCOLS) runs, after SPEC.md s.8.
PROTOCOL_TEXT = {
    "default": (
        "qsatnet's variants of SPEC.md s.8: a GA that draws parents from the 5 best seen so far "
        "and keeps the best ever seen, and a BO that leaves penalised points out of its GP fit"
    ),
    "paper": (
        "the GA and BO variants 'paper' of SPEC.md s.8: the GA of the paper's Algorithm 1 "
        "(parents from the current generation's 5 best, 23 children and 2 random individuals, "
        "no elitism) and a BO that fits the penalty value as data"
    ),
}


def _runs(n: int) -> str:
    return f"{n} run" if n == 1 else f"{n} runs"


def protocol_text(results: list[RunResult]) -> str:
    """The protocol the study's runs followed, in one paragraph; where runs differ, the
    protocols of each scenario group with their numbers of runs."""

    def what(protocol: str) -> str:
        return f"{protocol}, {PROTOCOL_TEXT[protocol]}" if protocol in PROTOCOL_TEXT else protocol

    used = sorted({r.protocol for r in results})
    if len(used) == 1:
        return f"Protocol: {what(used[0])}."
    groups = []
    for g in _groups(results):
        mine = [r.protocol for r in _of_group(results, g)]
        counts = ", ".join(f"{p} ({_runs(mine.count(p))})" for p in sorted(set(mine)))
        groups.append(f"{g}: {counts}")
    return (f"Protocols differ between runs. {'; '.join(groups)}. "
            + " ".join(f"Protocol {what(p)}." for p in used))


def budget_text(results: list[RunResult]) -> str:
    """Which search runs counted their budget in simulator calls, empty if none did."""
    searches = [r for r in results if not r.is_baseline]
    calls = [r for r in searches if r.budget_unit == "calls"]
    if not calls:
        return ""
    who = (f"every search run ({len(searches)})" if len(calls) == len(searches)
           else f"{len(calls)} of {len(searches)} search runs (column 'budget counts')")
    return (f"Budget counted in simulator calls, not iterations, by {who}: penalised and cached "
            "iterations came on top of it.")


# --- unfinished runs in words ---------------------------------------------------------------------
UNFINISHED_RULE = (
    "Unfinished runs are not results: medians, bars, whiskers and bands are of finished runs "
    "only. The figures of the best rate draw each unfinished run's best so far apart, as a "
    "hollow circle; the convergence figures draw its best-so-far curve as a dashed line; the "
    "figures of the first call of the final best leave unfinished runs out, as their final best "
    "is not known yet."
)


def unfinished_text(results: list[RunResult]) -> str:
    """How many runs are unfinished and the rule the figures follow, empty if none is."""
    left = [r for r in results if not r.finished]
    if not left:
        return ""
    verb, whose = ("is", "its") if len(left) == 1 else ("are", "their")
    text = (f"{len(left)} of {_runs(len(results))} {verb} unfinished (column 'status': "
            f"'running' while a process holds it, 'stopped' before {whose} budget when none "
            "does). "
            f"{UNFINISHED_RULE}")
    if any(r.objectives for r in left):
        text += (" The front figures and hypervolume tables still draw unfinished runs' fronts "
                 "as they stand.")
    return text


# --- figure data ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class BarSeries:
    """One legend entry of a grouped bar chart; every list has one entry per group (None = absent).

    Attributes:
        label: legend label, saying what the bars are the median of
            (:func:`spread_label`).
        values: bar heights: the median across seeds.
        low, high: whisker ends, the min and max across seeds; None for no whisker (a group
            of one seed, or a series without whiskers).
        points: per-seed values, drawn as dots where a group holds more than one.
        unfinished: per group, the best so far of each unfinished run, drawn as hollow
            circles and in none of the above; None if the series has no unfinished run.
    """

    label: str
    values: list[float | None]
    low: list[float | None] | None = None
    high: list[float | None] | None = None
    points: list[list[float]] | None = None
    unfinished: list[list[float]] | None = None

    def present(self, g: int) -> bool:
        """Whether group ``g`` draws anything of this series (a bar or a hollow circle)."""
        return self.values[g] is not None or bool(self.unfinished and self.unfinished[g])


@dataclass(frozen=True)
class BarChart:
    """A grouped bar chart: ``groups`` on the x axis, one bar per series in each group;
    ``caption`` says what bars, whiskers and dots are, ``note`` is a caveat; both are printed
    on the figure under its title."""

    title: str
    xlabel: str
    ylabel: str
    groups: list[str]
    series: list[BarSeries]
    note: str = ""
    caption: str = ""


@dataclass(frozen=True)
class Line:
    """One line with an optional band; ``x``, ``y``, ``low``, ``high`` have equal lengths.

    ``method`` gives the line its colour (a method's median and its unfinished runs share
    one); ``unfinished``: the line is one unfinished run's best so far, drawn dashed.
    """

    label: str
    x: list[float]
    y: list[float]
    low: list[float] | None = None
    high: list[float] | None = None
    method: str = ""
    unfinished: bool = False


@dataclass(frozen=True)
class LineChart:
    """Lines with min-max bands, plus horizontal reference levels ``[(label, value), ...]``
    (``unfinished_references``: those of unfinished baselines, their best so far, drawn
    lighter); ``caption`` says what line and band are, printed under the title."""

    title: str
    xlabel: str
    ylabel: str
    lines: list[Line]
    references: list[tuple[str, float]] = field(default_factory=list)
    caption: str = ""
    unfinished_references: list[tuple[str, float]] = field(default_factory=list)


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


# What the glyphs of a figure over seeds are, printed under its title when a cell has two seeds.
_BAR_CAPTION = "bar: median of the seeds, whiskers: range min-max, dot: each seed"
_LINE_CAPTION = (
    "line: median of the seeds, band: range min-max; a run that made fewer calls holds its "
    "final best"
)


def _unfinished_caption(n: int, drawn: str) -> str:
    """What a figure does with its ``n`` unfinished runs, empty if it has none.

    Args:
        n: the unfinished runs of the figure.
        drawn: how they are drawn (``hollow circle``, ``dashed line``), empty if left out.
    """
    if not n:
        return ""
    runs, whose = ("1 unfinished run", "its") if n == 1 else (f"{n} unfinished runs", "their")
    if not drawn:
        return f"{runs} left out (listed in the table): {whose} final best is not known yet"
    return (f"{drawn}: an unfinished run's best so far, in no median ({runs}, listed in the "
            "table)")


def _joined(*parts: str) -> str:
    return "; ".join(p for p in parts if p)


def _unfinished_label(r: RunResult, label: str) -> str:
    """``bo-lcb seed 0, best so far (running: 566 of 1200 iterations)``."""
    who = label if r.is_baseline else f"{label} seed {r.seed}"
    return f"{who}, best so far ({r.progress})"


def _spread(values: list[float]) -> tuple[float | None, float | None, float | None]:
    """(median, min, max) of one cell's values across seeds.

    Returns:
        All None if there are no values; min and max None for one value (no whisker).
    """
    if not values:
        return None, None, None
    if len(values) == 1:
        return float(values[0]), None, None
    return float(np.median(values)), float(min(values)), float(max(values))


def spread_label(label: str, sizes: list[int], baseline: bool = False) -> str:
    """A legend label that says how many seeds a series' centres are the median of.

    Args:
        label: the method (or a baseline's label, which ends in a parenthesis).
        sizes: how many values each cell of the series holds.
        baseline: a baseline is deterministic: one run per cell keeps its label as it is, and
            several are counted as runs.

    Returns:
        ``ga (median of 3 seeds, range min-max)``, ``ga (median of 2 to 3 seeds, range
        min-max)`` where cells differ, ``ga (1 seed)``.
    """
    sizes = sorted({n for n in sizes if n})
    if not sizes or sizes[-1] == 1:
        return label if baseline or not sizes else f"{label} (1 seed)"
    n = str(sizes[0]) if len(sizes) == 1 else f"{sizes[0]} to {sizes[-1]}"
    if baseline:
        return f"{label[:-1]}, median of {n} runs, range min-max)"
    return f"{label} (median of {n} seeds, range min-max)"


def _bar_series(label: str, cols: list[list[float]], baseline: bool = False,
                unfinished: list[list[float]] | None = None) -> BarSeries:
    """A series of bars at each cell's median, whiskers at its range, a dot per seed; the
    unfinished runs' values (per cell) apart, as hollow circles."""
    spreads = [_spread(c) for c in cols]
    return BarSeries(
        label=spread_label(label, [len(c) for c in cols], baseline),
        values=[s[0] for s in spreads],
        low=[s[1] for s in spreads],
        high=[s[2] for s in spreads],
        points=cols,
        unfinished=unfinished if unfinished and any(unfinished) else None,
    )


def _spread_caption(series: list[BarSeries]) -> str:
    spread = any(len(p) > 1 for s in series for p in s.points or [])
    n = sum(len(u) for s in series for u in s.unfinished or [])
    return _joined(_BAR_CAPTION if spread else "", _unfinished_caption(n, "hollow circle"))


def _bests(results: list[RunResult], method: str, group: str, orbits: int,
           finished: bool = True) -> list[float]:
    """Best rates of the matching finished (or unfinished) runs, one per seed, runs with no
    feasible point left out."""
    return [
        r.best_rate_epr_per_s
        for r in _of_group(results, group)
        if r.method == method and r.orbits == orbits and r.best_rate_epr_per_s is not None
        and r.finished == finished
    ]


def _coarse_steps(results: list[RunResult]) -> list[float]:
    """Brute-force grid steps coarser than the published 1 deg, sorted."""
    return sorted(
        {r.step_deg for r in results
         if r.step_deg is not None and r.step_deg > PUBLISHED_BRUTE_FORCE_STEP_DEG}
    )


def baseline_label(method: str, results: list[RunResult]) -> str:
    """A baseline's legend label; a brute-force sweep coarser than 1 deg says its grid."""
    if method == REFERENCE:
        return "reference design (baseline)"
    steps = _coarse_steps([r for r in results if r.method == method])
    if steps:
        return f"{method} (baseline, {steps[-1]:g} deg grid)"
    return f"{method} (baseline)"


def coarse_grid_note(results: list[RunResult]) -> str:
    """The figure caveat for a brute-force sweep coarser than 1 deg, empty if there is none."""
    steps = _coarse_steps(results)
    if not steps:
        return ""
    return (
        f"brute force swept a {steps[-1]:g} deg grid, coarser than the published "
        f"{PUBLISHED_BRUTE_FORCE_STEP_DEG:g} deg: it is a weaker baseline, so search looks "
        "better against it than it is"
    )


def _rate_series(
    results: list[RunResult], group_per_bar: list[str], orbits_per_bar: list[int]
) -> list[BarSeries]:
    """Rate bars for each method and baseline: per bar, the median of the finished seeds' best
    rates, whiskers at their min and max, a dot per seed; each unfinished run's best so far a
    hollow circle beside."""
    series = []
    for method in _methods(results) + [b for b in BASELINES if any(r.method == b for r in results)]:
        cells = list(zip(group_per_bar, orbits_per_bar))
        cols = [_bests(results, method, g, d) for g, d in cells]
        left = [_bests(results, method, g, d, finished=False) for g, d in cells]
        if not any(cols) and not any(left):
            continue
        if method in BASELINES:
            series.append(_bar_series(baseline_label(method, results), cols, baseline=True,
                                      unfinished=left))
        else:
            series.append(_bar_series(method, cols, unfinished=left))
    return series


def rate_by_method(results: list[RunResult]) -> dict[str, BarChart]:
    """Figure 1: the best rate by D and method, one chart per scenario group, baselines beside.

    Each finished run contributes its best rate. A bar is the median of N seeds, its whiskers
    the range min-max, a dot each seed; one seed gives a bar without whiskers. The legend names
    N per method (:func:`spread_label`). An unfinished run's best so far is a hollow circle
    beside its method's bar, in no median, and the caption counts them. The title says
    "day-average" only of a full-day scenario.

    Args:
        results: the store's runs (:func:`load_results`).

    Returns:
        ``{group: chart}``; groups are the D values, series the methods then the baselines.
    """
    charts = {}
    for group in _groups(results):
        mine = _of_group(results, group)
        orbits = _orbit_counts(mine)
        series = _rate_series(mine, [group] * len(orbits), orbits)
        charts[group] = BarChart(
            title=f"Best {rate_phrase(mine[0])} by D and method: {group_title(mine[0])}",
            xlabel="orbital planes D",
            ylabel=_RATE_LABEL,
            groups=[f"D = {d}" for d in orbits],
            series=series,
            note=coarse_grid_note(mine),
            caption=_spread_caption(series),
        )
    return charts


def _median_curve(curves: list[list[float]]) -> tuple[list[float], list[float], list[float]]:
    """Median, min and max, call by call, across best-so-far curves of different lengths.

    A run that made fewer calls holds its final best beyond its last call: its budget was
    spent, and that best is what it delivered. The median of non-decreasing curves is
    non-decreasing, so the line stays a best-so-far curve.

    Args:
        curves: per seed, ``(n_i,)`` its best-so-far values, n_i >= 1.

    Returns:
        ``(median, low, high)``, each ``(max n_i,)``.
    """
    n = max(len(c) for c in curves)
    grid = np.array([c + [c[-1]] * (n - len(c)) for c in curves], dtype=float)
    return np.median(grid, axis=0).tolist(), grid.min(axis=0).tolist(), grid.max(axis=0).tolist()


def convergence(results: list[RunResult]) -> dict[tuple[int, str], LineChart]:
    """Figure 2: best-so-far rate versus simulator calls, one chart per (D, scenario group).

    One line per method: call by call, the median of N finished seeds' best-so-far curves, with
    a band at their range min-max when there is more than one seed (:func:`_median_curve`). The
    legend names N. Each unfinished run's best-so-far curve is a dashed line of its own, in its
    method's colour, named in the legend with how far it got. The baselines' best rates are
    horizontal references (an unfinished baseline's best so far a lighter one). A run whose
    best-so-far curve is of another figure than the rate (``--objective jain``, a front led by
    ``jain``) is left out.

    Args:
        results: the store's runs.

    Returns:
        ``{(D, group): chart}``, only for cells with an optimiser run that made a call.
    """
    charts = {}
    for group in _groups(results):
        mine = _of_group(results, group)
        for d in _orbit_counts(mine):
            cell = [r for r in mine if r.orbits == d]
            lines = []
            for method in _methods(cell):
                runs = [r for r in cell if r.method == method and r.best_so_far_epr_per_s
                        and r.head_objective == "rate"]
                curves = [r.best_so_far_epr_per_s for r in runs if r.finished]
                if curves:
                    median, low, high = _median_curve(curves)
                    many = len(curves) > 1
                    lines.append(
                        Line(
                            label=spread_label(method, [len(curves)]),
                            x=list(range(1, len(median) + 1)),
                            y=median,
                            low=low if many else None,
                            high=high if many else None,
                            method=method,
                        )
                    )
                lines += [
                    Line(label=_unfinished_label(r, method),
                         x=list(range(1, len(r.best_so_far_epr_per_s) + 1)),
                         y=list(r.best_so_far_epr_per_s), method=method, unfinished=True)
                    for r in runs if not r.finished
                ]
            if not lines:
                continue
            bases = [r for r in cell if r.is_baseline and r.best_rate_epr_per_s is not None]
            refs = [(baseline_label(r.method, mine), r.best_rate_epr_per_s)
                    for r in bases if r.finished]
            left_refs = [(_unfinished_label(r, baseline_label(r.method, mine)),
                          r.best_rate_epr_per_s) for r in bases if not r.finished]
            n_left = sum(line.unfinished for line in lines) + len(left_refs)
            spread = any(line.low is not None for line in lines)
            charts[(d, group)] = LineChart(
                title=f"Best-so-far rate vs simulator calls: D = {d}, {group_title(cell[0])}",
                xlabel="simulator calls",
                ylabel=f"best-so-far {rate_phrase(cell[0])} (EPR pairs/s)",
                lines=lines,
                references=refs,
                caption=_joined(_LINE_CAPTION if spread else "",
                                _unfinished_caption(n_left, "dashed line")),
                unfinished_references=left_refs,
            )
    return charts


def five_orbit_comparison(results: list[RunResult]) -> BarChart:
    """Figure 3: methods compared across scenario groups at D = 5, each group's bars its own.

    Bars as in :func:`rate_by_method`: the median of N finished seeds' best rates, whiskers the
    range min-max, a dot per seed, an unfinished run's best so far a hollow circle. If no
    search or naive baseline has D = 5, the largest D present is shown and the title says so
    (the reference design alone, always D = 5, does not decide).

    Args:
        results: the store's runs.

    Returns:
        A chart whose groups are the scenario groups and whose series are methods and baselines.
    """
    present = _orbit_counts([r for r in results if r.method != REFERENCE]) or _orbit_counts(results)
    if COMPARISON_ORBITS in present:
        d, title = COMPARISON_ORBITS, f"Methods across station sets at D = {COMPARISON_ORBITS}"
    else:
        d = present[-1]
        title = (
            f"Methods across station sets at D = {d} "
            f"(no D = {COMPARISON_ORBITS} search; largest D shown)"
        )
    groups = _groups(results)
    series = _rate_series(results, groups, [d] * len(groups))
    return BarChart(
        title=title,
        xlabel="scenario group",
        ylabel=_RATE_LABEL,
        groups=groups,
        series=series,
        note=coarse_grid_note(results),
        caption=_spread_caption(series),
    )


def first_call_of_best(results: list[RunResult]) -> dict[str, BarChart]:
    """Figure 4: the simulator call at which each method first reached its final best.

    A bar is the median of N seeds' calls, its whiskers the range min-max, a dot each seed;
    one seed gives a bar without whiskers. Unfinished runs are left out (their final best is
    not known yet) and the caption counts them; a group without a finished search has no chart.

    Args:
        results: the store's runs.

    Returns:
        ``{group: chart}`` with the D values as groups and one series per method.
    """
    charts = {}
    for group in _groups(results):
        searches = [r for r in _of_group(results, group) if not r.is_baseline]
        opt = [r for r in searches if r.finished]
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
            series.append(_bar_series(method, cols))
        if series:
            charts[group] = BarChart(
                title=f"Simulator call that first reached the final best: {group_title(opt[0])}",
                xlabel="orbital planes D",
                ylabel="first call of the final best",
                groups=[f"D = {d}" for d in orbits],
                series=series,
                caption=_joined(_spread_caption(series),
                                _unfinished_caption(len(searches) - len(opt), "")),
            )
    return charts


def station_maps(station_lists: dict[str, list[dict]]) -> dict[str, MapData]:
    """Figure 5a: each scenario group's station set on the world map.

    Args:
        station_lists: ``{group: [{"name", "lat_deg", "lon_deg", ...}, ...]}``.

    Returns:
        ``{group: map}``.
    """
    return {
        name: MapData(
            title=f"{name} stations ({len(recs)})",
            station_lon_deg=[float(s["lon_deg"]) for s in recs],
            station_lat_deg=[float(s["lat_deg"]) for s in recs],
        )
        for name, recs in sorted(station_lists.items())
    }


def _elements(r: RunResult) -> dict | None:
    """The varied elements of a run's best design, None if it has none."""
    return None if r.best is None else r.best.elements


def ground_tracks(
    inclinations_deg,
    counts,
    altitude_km: float,
    j2: bool = False,
    periods: float = TRACK_PERIODS,
    step_s: float = TRACK_STEP_S,
    elements: dict | None = None,
) -> list[Track]:
    """Ground tracks of a design: one satellite per non-empty plane, and all satellites at t = 0.

    Args:
        inclinations_deg: ``(D,)`` plane inclinations, deg.
        counts: ``(D,)`` satellites per plane; empty planes are left out.
        altitude_km: orbit altitude of planes without their own, km.
        j2: add J2 nodal precession, as the scenario did.
        periods: track length in orbital periods (of the slowest plane).
        step_s: sampling step, s.
        elements: the design's varied elements (RAAN, altitude, phase lists), if any.

    Returns:
        One :class:`Track` per non-empty plane, in plane order.
    """
    design = Design.from_record(inclinations_deg, counts, True, elements)
    planes = design.orbit_planes()
    if not planes:
        return []
    const = Constellation.from_planes(planes, altitude_km)
    t_s = np.arange(0.0, periods * float(const.period_s.max()) + step_s, step_s)
    first = np.searchsorted(const.plane, np.arange(len(planes)))
    lat, lon = _lat_lon_deg(const.positions_ecef_km(t_s, j2=j2)[:, first])
    lat0, lon0 = _lat_lon_deg(const.positions_ecef_km(np.zeros(1), j2=j2)[0])
    tracks = []
    for k, p in enumerate(planes):
        mine = const.plane == k
        tlon, tlat = _break_at_antimeridian(lon[:, k], lat[:, k])
        tracks.append(
            Track(
                label=f"{p.inclination_deg:.1f} deg, {p.count} sats" + (
                    "" if elements is None else f", RAAN {p.raan_deg:.0f}"
                    + ("" if p.altitude_km is None else f", {p.altitude_km:.0f} km")),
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


def objective_phrase(r: RunResult) -> str:
    """``best jain 0.41 (objective jain)`` for a run whose best is ranked by another figure
    than the rate (for a front: its first figure, ``(objectives jain:max, satellites:min)``),
    ``objectives rate:max, satellites:min`` for a front led by the rate; empty for a run that
    maximised the rate."""
    if not r.objectives and r.objective == "rate":
        return ""
    kind = "objectives" if r.objectives else "objective"
    if r.head_objective == "rate":
        return f"{kind} {r.objective_text}"
    value = "none" if r.best_value is None else f"{r.best_value:.6g}"
    return f"best {r.head_objective} {value} ({kind} {r.objective_text})"


def best_optimizer_runs(results: list[RunResult]) -> dict[tuple[str, int], RunResult]:
    """The optimiser run with the highest best rate per (scenario group, D)."""
    best: dict[tuple[str, int], RunResult] = {}
    for r in results:
        if r.is_baseline or r.best_rate_epr_per_s is None:
            continue
        key = (r.group or r.stations, r.orbits)
        if key not in best or r.best_rate_epr_per_s > best[key].best_rate_epr_per_s:
            best[key] = r
    return dict(sorted(best.items()))


def track_maps(
    results: list[RunResult], station_lists: dict[str, list[dict]]
) -> dict[tuple[str, int], MapData]:
    """Figure 5b: ground tracks of the best constellation of each (scenario group, D).

    Args:
        results: the store's runs.
        station_lists: each group's stations, drawn faintly under the tracks.

    Returns:
        ``{(group, D): map}``, one colour (track) per plane.
    """
    maps = {}
    for (group, d), r in best_optimizer_runs(results).items():
        recs = station_lists.get(group, [])
        phrase = objective_phrase(r)
        maps[(group, d)] = MapData(
            title=(
                f"Best constellation, D = {d}, {group_title(r)}: "
                f"{r.best_rate_epr_per_s:.4g} EPR pairs/s ({r.method}, seed {r.seed}"
                + ("" if r.finished else f", best so far of an unfinished run, {r.progress}")
                + (f"; {phrase})" if phrase else ")")
            ),
            station_lon_deg=[float(s["lon_deg"]) for s in recs],
            station_lat_deg=[float(s["lat_deg"]) for s in recs],
            tracks=ground_tracks(r.best_inclinations_deg, r.best_counts, r.altitude_km, r.j2,
                                 elements=_elements(r)),
        )
    return maps


# --- fronts ---------------------------------------------------------------------------------------
# Units of the figures a front may trade (qsatnet.figures.FRONT_FIGURES), for axis labels.
_FIGURE_UNITS = {
    "rate": "EPR pairs/s",
    "goodput": "EPR pairs/s",
    "pair-floor": "EPR pairs/s",
    "max-min": "EPR pairs/s",
    "key": "bit/s",
    "served-share": "share of pairs",
    "coverage": "share of samples",
}
# The reference point sits this share of the range seen beyond the worst value seen.
REFERENCE_MARGIN = 0.01

REFERENCE_RULE = (
    "The reference point is the same for every run of the group: for a maximised figure 0, or, "
    "if a front point of the group is below 0, the least value seen minus 1% of the range seen; "
    "for a minimised figure the greatest value seen plus 1% of the range seen. Values seen are "
    "the figures of every front point of every run in the group; a range of 0 counts as the "
    "value's magnitude (1 if that is 0)."
)


@dataclass(frozen=True)
class FrontGroup:
    """The multi-objective runs of one scenario group that searched one D over one list of
    figures, and their fronts' hypervolumes against one reference point.

    Attributes:
        group: the scenario group's id.
        orbits: D.
        objectives: ``("name:max" | "name:min", ...)`` the k figures, in the runs' order.
        runs: the runs, in table order (method, seed).
        reference: ``(k,)`` the reference point (:func:`reference_point`), natural units.
        hypervolumes: ``(len(runs),)`` each run's front's hypervolume against ``reference``,
            larger is better, in the product of the figures' units.
    """

    group: str
    orbits: int
    objectives: tuple[str, ...]
    runs: list[RunResult]
    reference: tuple[float, ...]
    hypervolumes: list[float]

    @property
    def names(self) -> list[str]:
        return [o.split(":")[0] for o in self.objectives]

    @property
    def maximise(self) -> list[bool]:
        return [o.split(":")[1] == "max" for o in self.objectives]


def reference_point(fronts: list[list[tuple[float, ...]]], maximise: list[bool]) -> np.ndarray:
    """The hypervolume reference point of a group of fronts, in natural units.

    Per figure, over every point of every front (values seen): a maximised figure's reference is
    0, or, if a value seen is below 0 (as every ``alpha-2`` is), the least value seen
    minus 1% of the range seen; a minimised figure's is the greatest value seen plus 1% of the
    range seen. A range of 0 counts as the value's magnitude, 1 if that is 0. So the point is at
    or beyond every front point in every figure, and the same for every run it compares; a
    point equal to it in a figure (a design of rate 0) adds no hypervolume.

    Args:
        fronts: per run, ``(p_i, k)`` its front's points (natural units).
        maximise: ``(k,)`` whether each figure is maximised.

    Returns:
        ``(k,)`` the reference point; 0 in every figure if no front has a point.
    """
    k = len(maximise)
    seen = np.array([p for f in fronts for p in f], dtype=float).reshape(-1, k)
    ref = np.zeros(k)
    if seen.shape[0] == 0:
        return ref
    low, high = seen.min(axis=0), seen.max(axis=0)
    span = high - low
    span = np.where(span > 0, span, np.where(np.abs(high) > 0, np.abs(high), 1.0))
    for j, up in enumerate(maximise):
        if not up:
            ref[j] = high[j] + REFERENCE_MARGIN * span[j]
        elif low[j] < 0:
            ref[j] = low[j] - REFERENCE_MARGIN * span[j]
    return ref


def front_hypervolume(front: list[tuple[float, ...]], reference, maximise: list[bool]) -> float:
    """Hypervolume of a front against a reference point, larger is better.

    Args:
        front: ``(p, k)`` points, natural units.
        reference: ``(k,)`` the reference point, natural units.
        maximise: ``(k,)`` whether each figure is maximised; a minimised figure counts downward
            from the reference.

    Returns:
        The hypervolume in the product of the figures' units (0 for an empty front).
    """
    if not front:
        return 0.0
    signs = np.where(maximise, 1.0, -1.0)
    return hypervolume(np.asarray(front, dtype=float) * signs,
                       np.asarray(reference, dtype=float) * signs, maximise=True)


def front_groups(results: list[RunResult]) -> list[FrontGroup]:
    """The multi-objective runs grouped by scenario group, D and list of figures, with each
    run's hypervolume against the group's :func:`reference_point`.

    Args:
        results: the store's runs (:func:`load_results`).

    Returns:
        The groups, ordered by scenario group, D, then figures.
    """
    cells: dict[tuple[str, int, tuple[str, ...]], list[RunResult]] = {}
    for r in results:
        if r.objectives:
            cells.setdefault((r.group or r.stations, r.orbits, r.objectives), []).append(r)
    out = []
    for (group, d, objectives), runs in sorted(cells.items()):
        maximise = [o.split(":")[1] == "max" for o in objectives]
        ref = reference_point([r.front for r in runs], maximise)
        out.append(FrontGroup(
            group=group, orbits=d, objectives=objectives, runs=runs,
            reference=tuple(float(v) for v in ref),
            hypervolumes=[front_hypervolume(r.front, ref, maximise) for r in runs],
        ))
    return out


@dataclass(frozen=True)
class FrontLine:
    """One method's fronts on a pair of figures, natural units.

    Attributes:
        label: legend label (method and seed count).
        median, best, worst: ``(n_vertex, 2)`` the attainment surfaces across seeds as
            staircases, each from the reference point's x edge to its y edge.
        seeds: per seed, ``(p_i, 2)`` its front's points.
    """

    label: str
    median: list[tuple[float, float]]
    best: list[tuple[float, float]]
    worst: list[tuple[float, float]]
    seeds: list[list[tuple[float, float]]]


@dataclass(frozen=True)
class FrontChart:
    """Fronts of several methods on one pair of figures; ``reference`` is the hypervolume
    reference point's ``(x, y)``."""

    title: str
    xlabel: str
    ylabel: str
    lines: list[FrontLine]
    reference: tuple[float, float]


def staircase(points: np.ndarray, reference: np.ndarray) -> list[tuple[float, float]]:
    """The boundary of the region a set of points attains, every figure to maximise.

    Args:
        points: ``(p, 2)`` points; dominated ones do not matter.
        reference: ``(2,)`` the reference point (below every point).

    Returns:
        ``(2 p' + 2, 2)`` vertices from ``(reference x, highest y)`` along the steps to
        ``(highest x, reference y)``, p' the non-dominated points; ``[reference]`` if none.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    rx, ry = (float(v) for v in reference)
    if points.shape[0] == 0:
        return [(rx, ry)]
    front = points[nondominated(points)]
    front = front[np.argsort(front[:, 0], kind="stable")]  # x ascending, so y descending
    out = [(rx, float(front[0, 1]))]
    for k, (x, y) in enumerate(front):
        out.append((float(x), float(y)))
        below = float(front[k + 1, 1]) if k + 1 < front.shape[0] else ry
        out.append((float(x), below))
    return out


def _scaled(vertices, signs) -> list[tuple[float, float]]:
    """``(n, 2)`` vertices times ``(2,)`` signs: from maximised figures back to natural units."""
    return [(float(x * signs[0]), float(y * signs[1])) for x, y in vertices]


def _axis_label(objective: str) -> str:
    name, sense = objective.split(":")
    unit = _FIGURE_UNITS.get(name)
    return f"{name}{f' ({unit})' if unit else ''}, {'maximised' if sense == 'max' else 'minimised'}"


def front_charts(groups: list[FrontGroup]) -> dict[tuple[str, int, tuple[str, ...], int, int],
                                                     FrontChart]:
    """Figure 6: per front group, a chart per pair of figures.

    One colour per method. Its line is the median attainment surface across its seeds
    (moocore's empirical attainment function, :func:`qsatnet.search.multi.attainment_surfaces`:
    the boundary of what at least half of the seeds reach), its light band spans the best
    (one seed reaches it) to the worst (every seed does) surface, and each seed's front points
    are faint dots. Axes are natural units: a minimised figure (satellites) is drawn as it is,
    better to the left or below. With three figures, each chart projects the fronts onto its
    pair.

    Args:
        groups: :func:`front_groups`.

    Returns:
        ``{(group, D, objectives, i, j): chart}`` with figures i < j on x and y.
    """
    charts = {}
    for fg in groups:
        k = len(fg.objectives)
        signs = np.where(fg.maximise, 1.0, -1.0)
        ref = np.asarray(fg.reference) * signs
        methods = sorted({r.method for r in fg.runs}, key=_method_rank)
        for i in range(k):
            for j in range(i + 1, k):
                cols = [i, j]
                lines = []
                for method in methods:
                    fronts = [np.asarray(r.front, dtype=float).reshape(-1, k)[:, cols] * signs[cols]
                              for r in fg.runs if r.method == method]
                    surfaces = attainment_surfaces(fronts, maximise=True)
                    n = len(fronts)
                    lines.append(FrontLine(
                        label=f"{method} (median of {n} seeds)" if n > 1 else f"{method} (1 seed)",
                        **{level: _scaled(staircase(surfaces[level], ref[cols]), signs[cols])
                           for level in ("median", "best", "worst")},
                        seeds=[_scaled(f.tolist(), signs[cols]) for f in fronts],
                    ))
                first = fg.runs[0]
                charts[(fg.group, fg.orbits, fg.objectives, i, j)] = FrontChart(
                    title=(f"Fronts, D = {fg.orbits}, {group_title(first)}: "
                           f"{fg.names[i]} vs {fg.names[j]}"
                           + ("" if k == 2 else f" (of {', '.join(fg.objectives)})")),
                    xlabel=_axis_label(fg.objectives[i]),
                    ylabel=_axis_label(fg.objectives[j]),
                    lines=lines,
                    reference=(fg.reference[i], fg.reference[j]),
                )
    return charts


def hypervolume_rows(fg: FrontGroup) -> list[dict[str, str]]:
    """The hypervolume table of a front group: one row per run (method and seed), then per
    method the median over its seeds, with the :data:`HYPERVOLUME_COLUMNS` as text."""
    rows = []
    for method in sorted({r.method for r in fg.runs}, key=_method_rank):
        mine = [(r, hv) for r, hv in zip(fg.runs, fg.hypervolumes) if r.method == method]
        rows += [{"method": method, "seed": str(r.seed), "front_points": str(len(r.front)),
                  "hypervolume": f"{hv:.6g}", "run": r.name} for r, hv in mine]
        rows.append({"method": method, "seed": f"median of {len(mine)}", "front_points": "",
                     "hypervolume": f"{float(np.median([hv for _, hv in mine])):.6g}",
                     "run": ""})
    return rows


HYPERVOLUME_COLUMNS = (("method", "method"), ("seed", "seed"), ("front_points", "front points"),
                       ("hypervolume", "hypervolume"), ("run", "run"))


def reference_text(fg: FrontGroup) -> str:
    """``rate 0, satellites 66.46``: the group's reference point, figure by figure."""
    return ", ".join(f"{n} {v:.6g}" for n, v in zip(fg.names, fg.reference))


def front_slug(objectives: tuple[str, ...], i: int | None = None, j: int | None = None) -> str:
    """File-name part for a list of figures (and a pair of them): ``rate-max_satellites-min``."""
    text = "_".join(o.replace(":", "-") for o in objectives)
    if i is not None and len(objectives) > 2:
        text += f"_{objectives[i].split(':')[0]}-vs-{objectives[j].split(':')[0]}"
    return _slug(text)


# --- the recommendation -------------------------------------------------------------------------
@dataclass(frozen=True)
class Recommendation:
    """The constellation to fly for one scenario group, with what it rests on.

    Attributes:
        group: the scenario group's id.
        title: the group's short title (its station set).
        scenario: the scenario the design was scored on, in one line.
        best: the run holding the group's best stored design (searches and baselines alike;
            on a tie a search wins, then table order), None if no run has a feasible design.
        reference: the group's reference-design run, None if the store has none.
        best_baseline: the naive baseline run (equispaced, brute-force) with the highest rate.
        caveats: what limits the recommendation, one sentence each.
    """

    group: str
    title: str
    scenario: str
    best: RunResult | None
    reference: RunResult | None
    best_baseline: RunResult | None
    caveats: list[str]

    @property
    def gain_over_reference(self) -> float | None:
        """best / reference - 1, None if either is missing."""
        return _gain(self.best, self.reference)

    @property
    def gain_over_best_baseline(self) -> float | None:
        """best / best naive baseline - 1, None if either is missing."""
        return _gain(self.best, self.best_baseline)


def _gain(a: RunResult | None, b: RunResult | None) -> float | None:
    if a is None or b is None or a.best_rate_epr_per_s is None or not b.best_rate_epr_per_s:
        return None
    return a.best_rate_epr_per_s / b.best_rate_epr_per_s - 1.0


def _top(runs: list[RunResult]) -> RunResult | None:
    """The run with the highest best rate; a search before a baseline on a tie, then order."""
    rated = [r for r in runs if r.best_rate_epr_per_s is not None]
    if not rated:
        return None
    return min(rated, key=lambda r: (-r.best_rate_epr_per_s, r.is_baseline, rated.index(r)))


def degenerate_caveat(counts: list[int]) -> str:
    """The caveat for a design with planes of 0 or 1 satellites, empty if it has none.

    Args:
        counts: ``(D,)`` satellites per plane.
    """
    empty = sum(1 for c in counts if c == 0)
    single = sum(1 for c in counts if c == 1)
    if not empty and not single:
        return ""
    parts = []
    if empty:
        parts.append(f"{empty} {'is' if empty == 1 else 'are'} empty")
    if single:
        parts.append(f"{single} {'holds' if single == 1 else 'hold'} a single satellite")
    real = len(counts) - empty
    text = f"degenerate design: of its D = {len(counts)} planes, {' and '.join(parts)}"
    if empty:
        text += f"; it is really a D = {real} design"
    if single:
        full = real - single
        lone = "satellite" if single == 1 else "satellites"
        text += (
            f"{',' if empty else ';'} a D = {full} constellation with {single} lone {lone}"
            if full
            else "; it has no plane of two or more satellites"
        )
    return text


def _monotone_caveats(mine: list[RunResult]) -> list[str]:
    # A D-plane design space holds every smaller D's designs (planes may be left empty), so a
    # higher D whose best is below a lower D's is a search that fell short.
    best_by_d = {}
    for r in mine:
        if r.method == REFERENCE or r.best_rate_epr_per_s is None:
            continue
        held = best_by_d.get(r.orbits)
        if held is None or r.best_rate_epr_per_s > held.best_rate_epr_per_s:
            best_by_d[r.orbits] = r
    out = []
    ds = sorted(best_by_d)
    for i, hi in enumerate(ds):
        if any(r.min_sats > 0 for r in mine if r.orbits == hi and not r.is_baseline):
            continue  # no empty planes: D = hi cannot fly the smaller designs
        lower = [best_by_d[lo] for lo in ds[:i]]
        top = _top(lower)
        if top is not None and top.best_rate_epr_per_s > best_by_d[hi].best_rate_epr_per_s:
            left = sum(not r.finished for r in mine if r.orbits == hi and not r.is_baseline)
            out.append(
                f"the best at D = {hi} ({best_by_d[hi].best_rate_epr_per_s:.6g} EPR pairs/s, "
                f"{best_by_d[hi].method}) is below the best at D = {top.orbits} "
                f"({top.best_rate_epr_per_s:.6g}, {top.method}), although D = {hi} can hold "
                f"every D = {top.orbits} design: the D = {hi} search fell short"
                + (f" so far ({left} of its searches unfinished)" if left else "")
            )
    return out


def _budget_caveat(searches: list[RunResult]) -> str:
    """The caveat for searches below the published budget, empty if none is.

    Like with like: a run is measured in its own budget's unit (iterations, or simulator
    calls), by what it spent if finished and by its budget if not (it has not spent it yet).
    """
    short: dict[str, set[int]] = {}
    pending = False
    for r in searches:
        ran = r.spent if r.finished else r.budget
        if ran < PUBLISHED_BUDGET:
            short.setdefault(r.budget_unit, set()).add(ran)
            pending = pending or not r.finished
    if not short:
        return ""

    def span(values: set[int]) -> str:
        low, high = min(values), max(values)
        return f"{low}" if low == high else f"{low} to {high}"

    parts = []
    if "iterations" in short:
        parts.append(f"{span(short['iterations'])} iterations")
    if "calls" in short:
        parts.append(f"{span(short['calls'])} simulator calls (budget counted in calls)")
    return (f"budget below the published {PUBLISHED_BUDGET}: searches ran {' and '.join(parts)}"
            + (" (an unfinished run counts its budget)" if pending else ""))


def _caveats(best: RunResult | None, mine: list[RunResult]) -> list[str]:
    out = []
    searches = [r for r in mine if not r.is_baseline]
    if searches and len({r.seed for r in searches}) == 1:
        out.append(
            "one seed only: a search's result varies with its seed, and the spread is unknown "
            "(run more seeds, e.g. --seeds 3)"
        )
    left = [r for r in mine if not r.finished]
    if left:
        who = ("the run of this scenario is" if len(mine) == 1 else
               f"{len(left)} of the {len(mine)} runs of this scenario "
               f"{'is' if len(left) == 1 else 'are'}")
        out.append(
            f"{who} unfinished (column 'status'): "
            f"{'its best is a best' if len(left) == 1 else 'their bests are bests'} so far, "
            "not results, and may still rise"
        )
    budget = _budget_caveat(searches)
    if budget:
        out.append(budget)
    note = coarse_grid_note(mine)
    if note:
        out.append(note)
    if best is not None:
        degenerate = degenerate_caveat(best.best_counts)
        if degenerate:
            out.append(degenerate)
    out += _monotone_caveats(mine)
    if best is not None and best.is_baseline:
        out.append(f"no search beat the {best.method} baseline: the best design is a baseline's")
    protocols = sorted({r.protocol for r in searches})
    if len(protocols) > 1:
        counts = "; ".join(f"{p}: {_runs(sum(r.protocol == p for r in searches))}"
                           for p in protocols)
        out.append(
            f"the searches of this scenario followed different protocols ({counts}): a method's "
            "median over seeds pools them"
        )
    aims = sorted({r.objective_text for r in searches})
    if len(aims) > 1:
        out.append(
            f"the searches of this scenario optimised different objectives ({'; '.join(aims)}): "
            "their best designs are ranked here by rate"
        )
    if mine and not is_full_day(mine[0]):
        out.append(
            f"the scenario simulates {_duration_text(mine[0].duration_s)}, not a full day: "
            "the rate is a mean over that span, not a day-average"
        )
    return out


def recommendations(
    results: list[RunResult], station_lists: dict[str, list[dict]] | None = None
) -> list[Recommendation]:
    """The recommended constellation of every scenario group, in group order.

    Args:
        results: the store's runs (:func:`load_results`).
        station_lists: each group's stations (for the station count in the scenario line).
    """
    out = []
    for group in _groups(results):
        mine = _of_group(results, group)
        best = _top(mine)
        ref = _top([r for r in mine if r.method == REFERENCE])
        base = _top([r for r in mine if r.method in NAIVE_BASELINES])
        recs = (station_lists or {}).get(group)
        out.append(
            Recommendation(
                group=group,
                title=group_title(mine[0]),
                scenario=scenario_text(mine[0], None if recs is None else len(recs)),
                best=best,
                reference=ref,
                best_baseline=base,
                caveats=_caveats(best, mine),
            )
        )
    return out


def design_text(inclinations_deg, counts, elements: dict | None = None) -> str:
    """``D = 3: 53.00 deg x 40, ...`` (every plane, empty ones included), then ``(RAAN 0)`` or,
    for a design with varied elements, each plane's RAAN, altitude and phase."""
    if not elements:
        planes = ", ".join(f"{i:.2f} deg x {c}" for i, c in zip(inclinations_deg, counts))
        return f"D = {len(counts)}: {planes} (RAAN 0)"
    walker = walker_label(Design.from_record(inclinations_deg, counts, True, elements))
    if walker is not None:
        return f"D = {len(counts)}: Walker delta {walker}"
    d = len(counts)
    raan = elements.get("raan_deg") or [0.0] * d
    alt = elements.get("altitude_km") or [None] * d
    phase = elements.get("phase_deg") or [0.0] * d
    planes = ", ".join(
        f"{inclinations_deg[k]:.2f} deg x {counts[k]} (RAAN {raan[k]:.1f}"
        + ("" if alt[k] is None else f", {alt[k]:.0f} km") + f", phase {phase[k]:.1f})"
        for k in range(d)
    )
    return f"D = {d}: {planes}"


def _pct(gain: float) -> str:
    return f"{100.0 * gain:+.1f}%"


def _reference_design_text(n_satellites: int | None) -> str:
    if n_satellites is None:
        return "the reference design (30, 60, 90, 120, 150 deg)"
    (label, d), = reference_trials(n_satellites)
    return f"the reference design ({', '.join(f'{i:g}' for i in d.inclinations_deg)} deg, {label})"


def _reference_gain_text(rec: Recommendation, b: RunResult) -> str:
    ref_name = _reference_design_text(b.n_satellites)
    if rec.reference is None:
        return (
            f"not available: the store holds no run of {ref_name} for this scenario "
            "(a study stores one)"
        )
    if rec.gain_over_reference is None:
        return f"{ref_name} has no positive rate"
    rate = rec.reference.best_rate_epr_per_s
    return f"{_pct(rec.gain_over_reference)} over {ref_name} at {rate:.6g} EPR pairs/s"


def _baseline_gain_text(rec: Recommendation, b: RunResult) -> str:
    base = rec.best_baseline
    if base is None:
        return "no equispaced or brute-force run stored"
    if base is b:
        return "none: this is the best baseline"
    if rec.gain_over_best_baseline is None:
        return f"{base.method} has no positive rate"
    design = design_text(base.best_inclinations_deg, base.best_counts, _elements(base))
    return (
        f"{_pct(rec.gain_over_best_baseline)} over {base.method} ({design}) at "
        f"{base.best_rate_epr_per_s:.6g} EPR pairs/s"
    )


def recommendation_items(
    rec: Recommendation, store_name: str = STORE_FILE
) -> list[tuple[str, str]]:
    """The recommendation as ``[(label, text), ...]`` lines, shared by the Markdown and HTML pages.

    Args:
        rec: a group's recommendation.
        store_name: the store path the export command line names.
    """
    b = rec.best
    if b is None:
        return [
            ("scored on", rec.scenario),
            ("design", "no run of this scenario holds a feasible design"),
        ]
    it = b.best
    fid = "not stored" if it is None or it.mean_fidelity is None else f"{it.mean_fidelity:.5f}"
    cov = "not stored"
    if it is not None and it.coverage is not None:
        cov = f"{100.0 * it.coverage:.1f}% of samples"
    if it is not None and it.pairs_served is not None:
        pairs = f"{it.pairs_served} station pairs"
        if it.handovers is not None:
            pairs += f" ({it.handovers} handovers)"
    else:
        pairs = (
            "not stored (this run was stored before qsatnet kept pairs served; simulate the "
            "exported design to see it)"
        )
    items = [
        ("design", design_text(b.best_inclinations_deg, b.best_counts, _elements(b))),
        ("rate", f"{b.best_rate_epr_per_s:.6g} EPR pairs/s ({rate_phrase(b)})"
                 + (f"; {objective_phrase(b)}" if objective_phrase(b) else "")),
        ("mean fidelity", fid),
        ("coverage", cov),
        ("pairs served", pairs),
        ("gain over the reference", _reference_gain_text(rec, b)),
        ("gain over the best baseline", _baseline_gain_text(rec, b)),
    ]
    found = f"{b.method}, seed {b.seed}, iteration {b.first_iteration_of_best}"
    if b.first_call_of_best is not None:
        found += f" (simulator call {b.first_call_of_best})"
    found += f" of run {b.name}"
    if not b.finished:
        found += f", an unfinished run ({b.progress}): a best so far"
    items.append(("found by", found))
    items.append(("scored on", rec.scenario))
    items.append(("export", f"qsatnet runs --store {store_name} --run {b.name} --export best.toml"))
    return items


# --- table ----------------------------------------------------------------------------------------
TABLE_COLUMNS = (
    "method",
    "protocol",
    "stations",
    "scenario",
    "D",
    "seed",
    "objective",
    "best_rate_epr_per_s",
    "inclinations_deg",
    "counts",
    "elements",
    "mean_fidelity",
    "coverage",
    "iterations",
    "simulator_calls",
    "budget_unit",
    "status",
    "first_call_of_best",
    "first_iteration_of_best",
    "run",
)


def table_rows(results: list[RunResult]) -> list[dict[str, str]]:
    """One row per run (cell) with the :data:`TABLE_COLUMNS`, formatted as text."""

    def opt(v, fmt="{}"):
        return "" if v is None else fmt.format(v)

    return [
        {
            "method": r.method,
            "protocol": r.protocol,
            "stations": r.stations,
            "scenario": r.group or r.stations,
            "D": str(r.orbits),
            "seed": str(r.seed),
            "objective": r.objective_text,
            "best_rate_epr_per_s": opt(r.best_rate_epr_per_s, "{:.6g}"),
            "inclinations_deg": " ".join(f"{i:.2f}" for i in r.best_inclinations_deg),
            "counts": " ".join(str(c) for c in r.best_counts),
            "elements": "" if not _elements(r) else json.dumps(_elements(r), separators=(",", ":")),
            "mean_fidelity": opt(r.best and r.best.mean_fidelity, "{:.5f}"),
            "coverage": opt(r.best and r.best.coverage, "{:.4f}"),
            "iterations": str(r.iterations),
            "simulator_calls": str(r.simulator_calls),
            "budget_unit": r.budget_unit,
            "status": r.progress,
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


_DOT_LABEL = "one dot per seed"
_HOLLOW_LABEL = "hollow circle: an unfinished run's best so far, in no bar"


def draw_bars(chart: BarChart, path: Path) -> Path:
    """Draw a grouped bar chart with min-max whiskers and per-seed dots to a PNG.

    Each group holds only the series present in it (D = 1 has brute force, D >= 2 equispaced), so
    bars sit side by side without gaps; a series keeps its colour across groups. Dots are drawn
    only where a bar stands for more than one value. Unfinished runs are hollow circles in their
    series' colour, in the series' slot (with or without a bar there).
    """
    n_groups = len(chart.groups)
    # Room for the bars, and for the legend beside them.
    fig, ax = _new_figure(
        max(7.5, 3.5 + 0.45 * sum(s.present(g) for s in chart.series for g in range(n_groups))),
        4.2,
    )
    width = 0.8 / max(1, max((sum(s.present(g) for s in chart.series) for g in range(n_groups)),
                             default=0))
    labelled: set[int | str] = set()
    for g in range(n_groups):
        present = [k for k, s in enumerate(chart.series) if s.present(g)]
        for slot, k in enumerate(present):
            s = chart.series[k]
            x = g + width * (slot - (len(present) - 1) / 2)
            if s.unfinished and s.unfinished[g]:
                ax.plot([x] * len(s.unfinished[g]), s.unfinished[g], "o", markersize=7,
                        markerfacecolor="none", markeredgecolor=f"C{k}", markeredgewidth=1.5,
                        linestyle="none")
                if k not in labelled and all(v is None for v in s.values):
                    # A series of unfinished runs only still names its colour in the legend.
                    ax.plot([], [], "o", markerfacecolor="none", markeredgecolor=f"C{k}",
                            linestyle="none", label=s.label)
                    labelled.add(k)
                if "hollow" not in labelled:
                    ax.plot([], [], "o", markerfacecolor="none", markeredgecolor="0.2",
                            linestyle="none", label=_HOLLOW_LABEL)
                    labelled.add("hollow")
            if s.values[g] is None:
                continue
            ax.bar(
                x, s.values[g], width * 0.9, color=f"C{k}", label=None if k in labelled else s.label
            )
            labelled.add(k)
            centre = s.values[g]
            if s.low is not None and None not in (s.low[g], s.high[g]):
                ax.errorbar(
                    [x],
                    [centre],
                    yerr=[[centre - s.low[g]], [s.high[g] - centre]],
                    fmt="none",
                    color="black",
                    capsize=3,
                    linewidth=1,
                )
            if s.points and len(s.points[g]) > 1:
                ax.plot([x] * len(s.points[g]), s.points[g], ".", color="0.2", markersize=5,
                        label=None if "seeds" in labelled else _DOT_LABEL)
                labelled.add("seeds")
    ax.set_xticks(range(len(chart.groups)), chart.groups)
    ax.set_xlabel(chart.xlabel)
    ax.set_ylabel(chart.ylabel)
    _set_title(ax, chart.title, chart.caption, chart.note)
    # Series in their order (a proxy circle is drawn before the bars), then the glyphs.
    _legend_outside(ax, last=(*(s.label for s in chart.series), _DOT_LABEL, _HOLLOW_LABEL))
    return _save(fig, path)


def _set_title(ax, title: str, caption: str = "", note: str = "") -> None:
    """The title, then what the glyphs are, then a caveat, each wrapped under the last."""
    extra = [textwrap.fill(t, 72) for t in (caption, f"Note: {note}" if note else "") if t]
    ax.set_title("\n".join([title, *extra]), fontsize=8 if extra else 10)


def _legend_outside(ax, last: tuple[str, ...] = ()) -> None:
    """The legend beside the axes, so that it never hides a bar or a line; the entries labelled
    ``last`` go after the others, in that order."""
    handles, labels = ax.get_legend_handles_labels()
    order = sorted(range(len(labels)),
                   key=lambda k: last.index(labels[k]) + 1 if labels[k] in last else 0)
    ax.legend([handles[k] for k in order], [labels[k] for k in order], fontsize=8,
              loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)


def draw_lines(chart: LineChart, path: Path) -> Path:
    """Draw lines with their min-max bands and grey reference levels to a PNG.

    A method's lines share a colour: its median solid, each unfinished run's curve dashed
    (thin, with a circle at its last call). An unfinished baseline's level is lighter.
    """
    fig, ax = _new_figure(8.0, 4.2)
    colours: dict[str, str] = {}
    for line in chart.lines:
        colour = colours.setdefault(line.method or line.label, f"C{len(colours) % 10}")
        if line.unfinished:
            ax.plot(line.x, line.y, color=colour, label=line.label, linewidth=1.1,
                    linestyle="--", marker="o", markevery=[len(line.x) - 1], markersize=4,
                    markerfacecolor="none")
        else:
            ax.plot(line.x, line.y, color=colour, label=line.label, linewidth=1.4)
        if line.low is not None:
            ax.fill_between(line.x, line.low, line.high, color=colour, alpha=0.2, linewidth=0)
    levels = [(label, value, "0.4") for label, value in chart.references]
    levels += [(label, value, "0.7") for label, value in chart.unfinished_references]
    for k, (label, value, grey) in enumerate(levels):
        ax.axhline(value, color=grey, linestyle=("--", ":", "-.")[k % 3], linewidth=1, label=label)
    ax.set_xlabel(chart.xlabel)
    ax.set_ylabel(chart.ylabel)
    _set_title(ax, chart.title, chart.caption)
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


def draw_fronts(chart: FrontChart, path: Path) -> Path:
    """Draw fronts to a PNG: per method a median staircase, a best-to-worst band and faint
    per-seed points; the reference point as a grey cross."""
    fig, ax = _new_figure(8.0, 4.6)
    for k, line in enumerate(chart.lines):
        colour = f"C{k}"
        band = line.best + line.worst[::-1]
        ax.fill([x for x, _ in band], [y for _, y in band], color=colour, alpha=0.15,
                linewidth=0)
        ax.plot([x for x, _ in line.median], [y for _, y in line.median], color=colour,
                linewidth=1.6, label=line.label)
        for pts in line.seeds:
            ax.plot([x for x, _ in pts], [y for _, y in pts], "o", color=colour, alpha=0.35,
                    markersize=3.5, linestyle="none")
    ax.plot([chart.reference[0]], [chart.reference[1]], "x", color="0.3", linestyle="none",
            label="reference point")
    ax.set_xlabel(chart.xlabel)
    ax.set_ylabel(chart.ylabel)
    ax.set_title(
        f"{chart.title}\n" + "line: median attainment surface over seeds; band: best to worst; "
        "dots: each seed's front", fontsize=9)
    _legend_outside(ax)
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

    Writes into ``out_dir``, per scenario group ``<g>`` (the station set's name unless two
    groups share it): ``rate_by_method_<g>.png``, ``convergence_D<D>_<g>.png``,
    ``first_call_of_best_<g>.png``, ``stations_<g>.png``, ``tracks_D<D>_<g>.png``, and for
    multi-objective runs ``front_D<D>_<figures>_<g>.png`` (:func:`front_slug`; one per pair of
    three figures) with a hypervolume table on the pages; and
    ``five_orbits.png``, ``summary.csv``, ``report.md`` and ``index.html`` (a self-contained page
    linking the PNGs by relative path). Both pages open with the recommended constellation of
    each group.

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
    # Figures per scenario group, in page order; None holds those across groups.
    by_group: dict[str | None, list[tuple[str, Path]]] = {g: [] for g in _groups(results)}
    by_group[None] = []

    def add(group: str | None, title: str, draw, data, name: str) -> None:
        figures.append((title, draw(data, out / name)))
        by_group[group].append(figures[-1])

    rates = rate_by_method(results)
    lines = convergence(results)
    firsts = first_call_of_best(results)
    maps = station_maps(station_lists)
    tracks = track_maps(results, station_lists)
    fronts = front_groups(results)
    pairs = front_charts(fronts)
    for g in _groups(results):
        slug = _slug(g)
        if g in rates:
            add(g, rates[g].title, draw_bars, rates[g], f"rate_by_method_{slug}.png")
        for (d, gg), chart in lines.items():
            if gg == g:
                add(g, chart.title, draw_lines, chart, f"convergence_D{d}_{slug}.png")
        if g in firsts:
            add(g, firsts[g].title, draw_bars, firsts[g], f"first_call_of_best_{slug}.png")
        if g in maps:
            add(g, maps[g].title, draw_map, maps[g], f"stations_{slug}.png")
        for (gg, d), m in tracks.items():
            if gg == g:
                add(g, m.title, draw_map, m, f"tracks_D{d}_{slug}.png")
        for (gg, d, objectives, i, j), fc in pairs.items():
            if gg == g:
                add(g, fc.title, draw_fronts, fc,
                    f"front_D{d}_{front_slug(objectives, i, j)}_{slug}.png")
    chart = five_orbit_comparison(results)
    add(None, chart.title, draw_bars, chart, "five_orbits.png")

    rows = table_rows(results)
    summary_csv = out / "summary.csv"
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=TABLE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    summary_csv.write_text(buf.getvalue(), encoding="utf-8")

    notes = {c.title: c.note for c in [*rates.values(), chart] if c.note}
    captions = {c.title: c.caption
                for c in [*rates.values(), *lines.values(), *firsts.values(), chart] if c.caption}
    doc = _document(results, station_lists, by_group, notes, rows, store_path, fronts, captions)
    report_md = out / "report.md"
    report_md.write_text(_markdown(doc), encoding="utf-8")
    index_html = out / "index.html"
    index_html.write_text(_html(doc), encoding="utf-8")
    return ReportFiles(figures, summary_csv, report_md, index_html)


_HEADINGS = {
    "method": "method",
    "protocol": "protocol",
    "stations": "stations",
    "scenario": "scenario",
    "D": "D",
    "seed": "seed",
    "objective": "objective",
    "best_rate_epr_per_s": "best rate (EPR/s)",
    "inclinations_deg": "inclinations (deg)",
    "counts": "counts",
    "elements": "RAAN, altitude, phase",
    "mean_fidelity": "mean fidelity",
    "coverage": "coverage",
    "iterations": "iterations",
    "simulator_calls": "simulator calls",
    "budget_unit": "budget counts",
    "status": "status",
    "first_call_of_best": "first call of best",
    "first_iteration_of_best": "first iteration of best",
    "run": "run",
}

_HYPERVOLUME_NOTE = (
    "Hypervolume of each run's front (its non-dominated stored designs) against the reference "
    "point, larger is better (a minimised figure counts downward from the reference), in the "
    "product of the figures' units. Median: over a method's seeds."
)

_NOTE = (
    "Calls and iterations count from 1. A simulator call is a feasible iteration whose design "
    "had not been simulated earlier in the run; penalised and cached iterations count as "
    "iterations only. Runs are compared only within their scenario group."
)


def _fmt_rate(v: float | None) -> str:
    return "infeasible" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.6g}"


# A page is a list of blocks, rendered alike to Markdown and HTML:
# ("h1" | "h2" | "h3" | "p", text), ("items", [(label, text)]), ("list", [text]),
# ("img", title, file name), ("table", rows) with the TABLE_COLUMNS, or
# ("table", rows, [(column, heading), ...]).
def _document(results, station_lists, by_group, notes, rows, store_path, fronts=(),
              captions=None) -> list[tuple]:
    captions = captions or {}
    groups = _groups(results)
    doc: list[tuple] = [
        ("h1", "qsatnet study report"),
        ("p", f"{len(rows)} runs in {len(groups)} scenario group(s). {_NOTE}"),
        ("p", " ".join(t for t in (protocol_text(results), budget_text(results)) if t)),
    ]
    if unfinished_text(results):
        doc.append(("p", unfinished_text(results)))
    doc += [
        ("h2", "Recommended constellation"),
    ]
    for rec in recommendations(results, station_lists):
        doc += [("h3", rec.title), ("items", recommendation_items(rec, str(store_path)))]
        if rec.caveats:
            doc += [("p", "Caveats:"), ("list", rec.caveats)]
    for g in groups:
        mine = _of_group(results, g)
        recs = station_lists.get(g)
        doc += [
            ("h2", f"Scenario: {group_title(mine[0])}"),
            ("p", f"Scored on: {scenario_text(mine[0], None if recs is None else len(recs))}."),
        ]
        for title, path in by_group[g]:
            doc += [("h3", title), ("img", title, path.name)]
            if title in captions:
                doc.append(("p", f"{captions[title][0].upper()}{captions[title][1:]}."))
            if title in notes:
                doc.append(("p", f"Note: {notes[title]}."))
        for fg in fronts:
            if fg.group == g:
                doc += [
                    ("h3", f"Hypervolume of the fronts: D = {fg.orbits}, "
                           + ", ".join(fg.objectives)),
                    ("p", _HYPERVOLUME_NOTE + " " + REFERENCE_RULE),
                    ("p", f"Reference point: {reference_text(fg)}."),
                    ("table", hypervolume_rows(fg), list(HYPERVOLUME_COLUMNS)),
                ]
        doc += [("h3", f"All runs: {group_title(mine[0])}"),
                ("table", [r for r in rows if r["scenario"] == g])]
        trials = [(r.name, r.trials) for r in mine if r.method == "equispaced" and r.trials]
        if trials:
            # Brute force has 180 trials: the page keeps the equispaced readings, figures the best.
            doc += [("h3", "Equispaced baseline trials"),
                    ("list", [f"{name}: " + ", ".join(f"{lab} {_fmt_rate(v)}" for lab, v in ts)
                              for name, ts in trials])]
    doc += [("h2", "Across scenario groups")]
    for title, path in by_group[None]:
        doc += [("h3", title), ("img", title, path.name)]
        if title in captions:
            doc.append(("p", f"{captions[title][0].upper()}{captions[title][1:]}."))
        if title in notes:
            doc.append(("p", f"Note: {notes[title]}."))
    return doc


def _table_columns(block: tuple) -> list[tuple[str, str]]:
    """A table block's ``[(column, heading), ...]``: its own, or the run table's."""
    return block[2] if len(block) > 2 else [(c, _HEADINGS[c]) for c in TABLE_COLUMNS]


def _markdown(doc: list[tuple]) -> str:
    lines: list[str] = []
    marks = {"h1": "#", "h2": "##", "h3": "###"}
    for block in doc:
        kind = block[0]
        if kind in marks:
            lines += [f"{marks[kind]} {block[1]}", ""]
        elif kind == "p":
            lines += [block[1], ""]
        elif kind == "items":
            lines += [f"- **{label}**: {text}" for label, text in block[1]] + [""]
        elif kind == "list":
            lines += [f"- {text}" for text in block[1]] + [""]
        elif kind == "img":
            lines += [f"![{block[1]}]({block[2]})", ""]
        elif kind == "table":
            cols = _table_columns(block)
            lines += [
                "| " + " | ".join(h for _, h in cols) + " |",
                "|" + "|".join("---" for _ in cols) + "|",
            ]
            lines += ["| " + " | ".join(r[c] for c, _ in cols) + " |" for r in block[1]]
            lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"


def _html(doc: list[tuple]) -> str:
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
    ]
    for block in doc:
        kind = block[0]
        if kind in ("h1", "h2", "h3", "p"):
            parts.append(f"<{kind}>{e(block[1])}</{kind}>")
        elif kind == "items":
            parts += ["<ul>"] + [
                f"<li><b>{e(label)}</b>: {e(text)}</li>" for label, text in block[1]
            ] + ["</ul>"]
        elif kind == "list":
            parts += ["<ul>"] + [f"<li>{e(text)}</li>" for text in block[1]] + ["</ul>"]
        elif kind == "img":
            parts.append(f'<img src="{e(block[2])}" alt="{e(block[1])}">')
        elif kind == "table":
            cols = _table_columns(block)
            parts += [
                "<table>",
                "<tr>" + "".join(f"<th>{e(h)}</th>" for _, h in cols) + "</tr>",
            ]
            parts += [
                "<tr>" + "".join(f"<td>{e(r[c])}</td>" for c, _ in cols) + "</tr>"
                for r in block[1]
            ]
            parts.append("</table>")
    parts += ["</body>", "</html>"]
    return "\n".join(parts) + "\n"
