"""Drivers: an optimiser or baseline run, resumable evaluation by evaluation.

The driver asks the optimiser for a batch (one point per worker), decodes it, scores infeasible
points with the penalty and cached designs from the run's earlier simulations, sends the rest to
the executor, stores each simulation the moment it returns, then tells the optimiser and stores
the batch's iterations together with the optimiser's pickled state in one transaction. Re-running
the same run loads that state and the cache, so an interrupted run finishes exactly as an
uninterrupted one with the same seed and batch size, row for row: a design is ``cached`` when an
earlier stored iteration of the run (or an earlier point of its batch) scored it, never merely
because its simulation was stored before a kill.

The budget is not part of a run's identity: the same command with a larger budget extends a
finished run, and since no optimiser reads its budget, the extended run asks the same points as
a run started with the larger budget (exactly so when the earlier budget is a multiple of the
batch size, e.g. always for one worker).
"""

from __future__ import annotations

import json
import pickle
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from qsatnet import figures
from qsatnet.errors import QsatnetError, shorten
from qsatnet.figures import check_objective, parse_objectives
from qsatnet.runs.executors import SerialExecutor
from qsatnet.runs.store import DEMAND_KEY, RunStore
from qsatnet.scenario import DEMANDS, MAX_BUDGET, Scenario, stored_fields
from qsatnet.search.baselines import BASELINES, REFERENCE, baseline_trials
from qsatnet.search.multi import MULTI_METHODS, make_multi_optimizer, nondominated
from qsatnet.search.objective import DEFAULT_PENALTY, simulate_design
from qsatnet.search.optimizers import METHODS, PAPER_OPTIONS, PROTOCOLS, make_optimizer
from qsatnet.search.space import (
    ALTITUDE_BOUNDS_KM,
    Design,
    DesignSpace,
    check_altitude_bounds,
    check_total_bounds,
    check_vary,
)
from qsatnet.simulation import scenario_stations
from qsatnet.stations import Stations

# progress(done, total, best_rate) is called after every stored iteration
Progress = Callable[[int, int, float | None], None]


# Seeds and budgets are stored as SQLite integers (signed 64-bit).
MAX_INT = 2**63


def _whole(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


@dataclass(frozen=True)
class OptimizeConfig:
    """Everything that defines an optimiser run besides the scenario.

    Attributes:
        method: one of ``bo-lcb``, ``bo-ei``, ``ga``, ``random``.
        n_planes: D.
        budget: optimiser iterations (penalised and cached points included).
        seed: the run's seed.
        batch_size: points asked per step (the number of workers).
        min_sats, allocation, penalty: the design space's rounding rule (SPEC.md s.7).
        options: optimiser options (passed to the optimiser's constructor).
        vary, altitude_bounds_km: the elements varied besides inclination and allocation.
        objective: the figure maximised (:data:`qsatnet.figures.OBJECTIVES`; ``rate``, the
            published metric, by default).
        objectives: a front's figures, ``((name, maximise), ...)`` of
            :data:`qsatnet.figures.FRONT_FIGURES` (two or three; multi-objective methods only).
        total_bounds: ``(MIN, MAX)`` to free the total number of satellites (None: the
            scenario's).
        protocol: ``default`` (qsatnet's variants) or ``paper`` (the published GA and BO,
            :data:`qsatnet.search.optimizers.PAPER_OPTIONS`; SPEC.md s.8).
        budget_unit: what ``budget`` counts: ``iterations`` (every point asked, penalised and
            cached ones included) or ``calls`` (simulator calls only).
    """

    method: str
    n_planes: int
    budget: int = 1200
    seed: int = 0
    batch_size: int = 1
    min_sats: int = 0
    allocation: str = "penalty"
    penalty: float = DEFAULT_PENALTY
    options: dict = field(default_factory=dict)
    vary: tuple[str, ...] = ()
    altitude_bounds_km: tuple[float, float] = ALTITUDE_BOUNDS_KM
    objective: str = "rate"
    objectives: tuple = ()
    total_bounds: tuple[int, int] | None = None
    protocol: str = "default"
    budget_unit: str = "iterations"

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise QsatnetError(
                f"unknown protocol {shorten(self.protocol)}; use {' or '.join(PROTOCOLS)}")
        if self.budget_unit not in BUDGET_UNITS:
            raise QsatnetError(
                f"--budget-unit {shorten(self.budget_unit)} is unknown; use "
                f"{' or '.join(BUDGET_UNITS)}")
        if self.method not in METHODS + MULTI_METHODS:
            raise QsatnetError(
                f"unknown method '{self.method}'; use one of {', '.join(METHODS + MULTI_METHODS)}")
        if isinstance(self.objectives, str):
            object.__setattr__(self, "objectives", parse_objectives(self.objectives))
        object.__setattr__(self, "objectives", tuple(
            (str(n), bool(m)) for n, m in self.objectives))
        if self.method in MULTI_METHODS and not self.objectives:
            raise QsatnetError(
                f"--method {self.method} searches a front: give --objectives with two or three "
                "figures, e.g. --objectives rate,jain")
        if self.method not in MULTI_METHODS and self.objectives:
            raise QsatnetError(
                f"--objectives needs a multi-objective method (--method "
                f"{' or '.join(MULTI_METHODS)}), not {self.method}; or give one --objective")
        if self.objectives:
            parse_objectives(",".join(f"{n}:{'max' if m else 'min'}" for n, m in self.objectives))
            if self.objective != "rate":
                raise QsatnetError("give either --objective or --objectives, not both")
        if self.total_bounds is not None:
            object.__setattr__(self, "total_bounds", check_total_bounds(self.total_bounds))
        if not _whole(self.budget) or not 1 <= self.budget <= MAX_BUDGET:
            raise QsatnetError(
                f"--budget {shorten(self.budget)} must be a whole number in [1, {MAX_BUDGET}] "
                "(the limit of iterations per run)"
            )
        if not _whole(self.seed) or not 0 <= self.seed < MAX_INT:
            raise QsatnetError(f"--seed {shorten(self.seed)} must be a whole number in [0, 2^63)")
        if not _whole(self.batch_size) or self.batch_size < 1:
            raise QsatnetError(f"batch size {self.batch_size} must be >= 1")
        if not self.penalty < 0:
            raise QsatnetError(f"penalty {self.penalty} must be negative")
        check_objective(self.objective)
        object.__setattr__(self, "vary", check_vary(self.vary))
        object.__setattr__(self, "altitude_bounds_km",
                           check_altitude_bounds(*(float(v) for v in self.altitude_bounds_km)))

    def space(self, scenario: Scenario) -> DesignSpace:
        """The design space over the scenario's N satellites; plane 1's RAAN varies only under
        a sky that depends on the Sun (without one, a common rotation of every node nearly
        only shifts the day)."""
        return DesignSpace(self.n_planes, scenario.n_satellites, self.min_sats, self.allocation,
                           vary=self.vary, altitude_bounds_km=self.altitude_bounds_km,
                           first_raan_free=sun_matters(scenario),
                           total_bounds=self.total_bounds)

    def identity(self) -> dict:
        """What identifies a run of this configuration (the budget aside): fields added after
        the first stores count only at values other than their defaults, so old runs resume."""
        out = {k: v for k, v in asdict(self).items() if k != "budget"}
        for name, default in _LATER_DEFAULTS.items():
            if out[name] == default:
                del out[name]
        for name in ("vary", "altitude_bounds_km", "total_bounds"):
            if name in out:
                out[name] = list(out[name])
        if "objectives" in out:
            out["objectives"] = [f"{n}:{'max' if m else 'min'}" for n, m in self.objectives]
        return out


# Configuration fields added after the first stores, with their defaults.
_LATER_DEFAULTS = {"vary": (), "altitude_bounds_km": ALTITUDE_BOUNDS_KM, "objective": "rate",
                   "objectives": (), "total_bounds": None, "protocol": "default",
                   "budget_unit": "iterations"}
# The stored score of an infeasible point of a front whose first figure is minimised (its
# feasible scores are that figure negated, so they may lie anywhere below 0).
_BELOW_ANY = -1e300
# What a budget may count (OptimizeConfig.budget_unit).
BUDGET_UNITS = ("iterations", "calls")


def sun_matters(scenario: Scenario) -> bool:
    """Whether the scenario's sky depends on where the Sun is."""
    return scenario.epoch != "none" and scenario.sky != "night-all-day"


@dataclass(frozen=True)
class RunSummary:
    """The outcome of a finished (or resumed-and-finished) run."""

    run: str
    method: str
    orbits: int
    best_rate_epr_per_s: float | None
    best_inclinations_deg: list[float]
    best_counts: list[int]
    iterations: int
    simulator_calls: int
    infeasible: int
    first_iteration_of_best: int | None
    wall_s: float
    trials: list[dict] = field(default_factory=list)
    epoch: str | None = None
    sky: str | None = None
    rates_by_epoch: list[float] | None = None
    best_raan_deg: list[float] = field(default_factory=list)
    best_altitude_km: list[float] = field(default_factory=list)
    best_phase_deg: list[float] = field(default_factory=list)
    objective: str = "rate"
    best_value: float | None = None
    best_figures: dict | None = None
    objectives: list[str] | None = None
    front: list[dict] | None = None
    protocol: str = "default"
    budget_unit: str = "iterations"

    def to_json(self) -> dict:
        return asdict(self)


def default_run_name(method: str, n_planes: int, stations: str, seed: int) -> str:
    return f"{method}-D{n_planes}-{stations}-seed{seed}"


def _scenario_identity(scenario: Scenario) -> dict:
    # The run's constellation comes from its designs, so the scenario's own orbits do not count.
    data = scenario.to_dict()
    data.pop("orbits")
    return data


def _run_identity(scenario: Scenario) -> dict:
    """The scenario part of a run's configuration: the scenario, and the digest of its demand
    CSV's content if its demand is one."""
    out: dict = {"scenario": _scenario_identity(scenario)}
    if scenario.demand not in DEMANDS:
        out[DEMAND_KEY] = figures.demand_digest(scenario.demand)
    return out


def _station_records(stations: Stations) -> list[dict]:
    return stations.to_records()


def summarize(store: RunStore, name: str, wall_s: float = 0.0) -> RunSummary:
    """The summary of a run from the store alone (no simulation)."""
    from qsatnet.runs.history import load_iterations, reduce_run
    from qsatnet.search.baselines import BASELINES

    info = store.run(name)
    scenario = stored_fields(info.config.get("scenario", {}))
    its = load_iterations(store, name)
    red = reduce_run(its)
    altitude = float(scenario.get("altitude_km", Scenario().altitude_km))
    trials = [
        {"label": it.label, "rate_epr_per_s": it.rate_epr_per_s,
         "inclinations_deg": list(it.inclinations_deg), "counts": list(it.counts),
         **_elements_of(it.design, altitude)}
        for it in its
    ] if info.method in BASELINES else []
    best = red.best
    sims = store.simulations(name) if best else {}
    best_sim = sims.get(_key(best.design)) if best else None
    return RunSummary(
        run=name,
        method=info.method,
        orbits=info.orbits,
        best_rate_epr_per_s=red.best_rate_epr_per_s,
        best_inclinations_deg=list(best.inclinations_deg) if best else [],
        best_counts=list(best.counts) if best else [],
        iterations=red.iterations,
        simulator_calls=red.simulator_calls,
        infeasible=red.infeasible,
        first_iteration_of_best=red.first_iteration_of_best,
        wall_s=wall_s,
        trials=trials,
        epoch=scenario.get("epoch"),
        sky=scenario.get("sky"),
        rates_by_epoch=(
            list(best.rates_by_epoch) if best and best.rates_by_epoch is not None else None
        ),
        **({f"best_{k}": v for k, v in _elements_of(best.design, altitude).items()}
           if best else {}),
        objective=run_objective(info.config),
        best_value=best.score if best else None,
        best_figures=best_sim.get("figures") if best_sim else None,
        objectives=list(info.config.get("objectives", [])) or None,
        protocol=str(info.config.get("protocol", "default")),
        budget_unit=str(info.config.get("budget_unit", "iterations")),
        front=stored_front(store, name, altitude) if info.config.get("objectives") else None,
    )


def stored_front(store: RunStore, name: str, altitude_km: float) -> list[dict]:
    """The non-dominated designs of a multi-objective run, from its stored iterations: each
    point's ``iteration`` (1-based, its first), design and ``objectives`` keyed by name."""
    senses = [o.split(":") for o in store.run(name).config["objectives"]]
    rows = [r for r in store.iterations(name) if r["feasible"] and r["scores"] is not None]
    if not rows:
        return []
    values = np.array([r["scores"] for r in rows], dtype=float)
    signed = values * np.array([1.0 if sense == "max" else -1.0 for _, sense in senses])
    keep = nondominated(signed)
    out = []
    for r, v in zip((r for r, k in zip(rows, keep) if k), values[keep]):
        d = _row_design(r)
        out.append({"iteration": int(r["iteration"]) + 1,
                    "inclinations_deg": list(d.inclinations_deg), "counts": list(d.counts),
                    **_elements_of(d, altitude_km),
                    "objectives": {n: float(x) for (n, _), x in zip(senses, v)}})
    return out


def run_objective(config: dict) -> str:
    """The objective a stored run was scored by (``rate`` for runs stored before there was a
    choice)."""
    return str(config.get("objective", "rate"))


def _elements_of(design: Design, altitude_km: float) -> dict:
    """Every plane's RAAN, altitude and phase (``raan_deg``, ``altitude_km``, ``phase_deg``
    lists, one value per plane, empty planes included), defaults filled in."""
    d = len(design.counts)
    return {
        "raan_deg": list(design.raans_deg or (0.0,) * d),
        "altitude_km": list(design.altitudes_km or (altitude_km,) * d),
        "phase_deg": list(design.phases_deg or (0.0,) * d),
    }


def _key(design: Design) -> str:
    return json.dumps(design.cache_key())


def _row_design(row: dict) -> Design:
    """The design of a stored iteration or simulation row."""
    return Design.from_record(row["inclinations"], row["counts"], row.get("feasible", True),
                              row.get("elements"))


class _Evaluator:
    """Scores designs for one run: penalty, cache, or a simulator call stored at once.

    ``known`` holds every stored simulation (reused, never simulated again); ``scored`` the designs
    of the run's stored iterations, which alone make a later point ``cached``. A simulation stored
    by a batch that was interrupted before its iterations is known but not scored, so re-running
    the batch stores the same rows as the uninterrupted run.
    """

    def __init__(self, store: RunStore, run: str, scenario: Scenario, stations: Stations,
                 executor):
        self.store, self.run, self.scenario, self.stations = store, run, scenario, stations
        self.executor = executor
        self.known = dict(store.simulations(run))
        self.scored = {_key(_row_design(r)) for r in store.iterations(run) if r["feasible"]}

    def score(self, designs: list[Design], first: int) -> list[tuple[dict | None, bool]]:
        """(simulation or None, cached) per design, simulating the feasible designs not seen
        before; a simulation is the dict of :meth:`RunStore.simulations` (``rate``,
        ``figures``, ...).

        Args:
            designs: the batch, in iteration order.
            first: the iteration number of ``designs[0]``.
        """
        todo: dict[str, tuple[int, Design]] = {}
        for k, d in enumerate(designs):
            key = _key(d)
            if d.feasible and key not in self.known and key not in todo:
                todo[key] = (first + k, d)
        keys = list(todo)
        calls = [(self.scenario, self.stations, todo[k][1]) for k in keys]
        for i, outcome in self.executor.map_unordered(simulate_design, calls):
            seq, d = todo[keys[i]]
            self.store.add_simulation(self.run, keys[i], d.inclinations_deg, d.counts, outcome,
                                      seq=seq, elements=d.elements())
            self.known[keys[i]] = {"rate": outcome.rate_epr_per_s, "figures": outcome.figures}
        out = []
        for d in designs:
            if not d.feasible:
                out.append((None, False))
                continue
            key = _key(d)
            out.append((self.known[key], key in self.scored))
            self.scored.add(key)
        return out


def front_values(sim: dict, objectives, run: str) -> list[float]:
    """A stored simulation's figures of a front, ``objectives`` = ``((name, maximise), ...)``
    of :data:`qsatnet.figures.FRONT_FIGURES`, as they are (not negated)."""
    return [figure_of(sim, figures.FRONT_FIGURES[n][0], run) for n, _ in objectives]


def figure_of(sim: dict, name: str, run: str) -> float:
    """A figure of a stored simulation (:data:`qsatnet.figures.FIGURE_KEYS`)."""
    if name == "rate_epr_per_s":
        return sim["rate"]
    value = (sim.get("figures") or {}).get(name)
    if value is None:
        raise QsatnetError(
            f"run '{run}' holds a simulation without the figure {name} (stored by a qsatnet "
            "before it was kept); start a new run with another --run name"
        )
    return float(value)


def _penalty(config: OptimizeConfig, scenario: Scenario, stations: Stations) -> float:
    """The score of an infeasible design: the configured penalty, or lower where the objective
    can fall below it (``alpha-2`` is negative), so that it ranks below every design."""
    name = config.objectives[0][0] if config.objectives else config.objective
    if name not in figures.OBJECTIVES:
        return config.penalty  # the other figures of a front are >= 0
    demand = figures.demand_set(scenario, stations)
    return min(config.penalty, figures.lower_bound(name, demand))


def _fresh_optimizer(config: OptimizeConfig, space: DesignSpace, penalty: float):
    options = dict(config.options)
    if config.protocol == "paper":
        options = {**PAPER_OPTIONS.get(config.method, {}), **options}
    if config.method in MULTI_METHODS:
        return make_multi_optimizer(config.method, space.bounds, config.seed,
                                    len(config.objectives), space.circular, **options)
    if config.method.startswith("bo-"):
        # BO must know the penalty so that infeasible points do not bend its GP.
        options.setdefault("penalty", penalty)
    return make_optimizer(config.method, space.bounds, config.seed, space.circular, **options)


def optimize(
    scenario: Scenario,
    config: OptimizeConfig,
    store: RunStore,
    run: str | None = None,
    executor=None,
    progress: Progress | None = None,
    stations: Stations | None = None,
) -> RunSummary:
    """Run (or resume, or extend) an optimiser run to its budget; returns its summary.

    A run that already holds ``config.budget`` iterations or more returns the summary of all its
    stored iterations without simulating. A larger budget than the stored one continues the run
    and records the new budget.

    Raises:
        QsatnetError: bad settings (checked before the run is opened), the run name taken by
            another configuration or held by another process, or store trouble.
    """
    start = time.perf_counter()
    stations = stations if stations is not None else scenario_stations(scenario)
    executor = executor or SerialExecutor()
    space = config.space(scenario)
    penalty = _penalty(config, scenario, stations)
    figure = figures.OBJECTIVES[config.objective][0]
    # Built before the run is opened, so that bad options fail without leaving a run behind.
    opt = _fresh_optimizer(config, space, penalty)
    name = run or default_run_name(config.method, config.n_planes, scenario.stations, config.seed)
    full = {"kind": "optimize", **_run_identity(scenario), **config.identity()}
    info = store.open_run(name, config.method, config.n_planes, scenario.stations, config.seed,
                          config.budget, full, _station_records(stations))
    try:
        stored = store.iterations(name)
        done = len(stored)
        calls = sum(r["feasible"] and not r["cached"] for r in stored)

        def spent() -> int:  # what the budget counts
            return calls if config.budget_unit == "calls" else done

        if spent() >= config.budget:
            if spent() >= info.budget and info.status != "finished":
                store.mark_finished(name)
            return summarize(store, name, time.perf_counter() - start)
        if info.budget != config.budget or info.status == "finished":
            store.set_budget(name, config.budget)
        saved = store.optimizer_state(name)
        if saved is not None:
            opt = pickle.loads(saved[1])
        evaluator = _Evaluator(store, name, scenario, stations, executor)
        best = max((r["score"] for r in stored if r["feasible"]), default=None)
        # Counting calls, a run of infeasible or cached points only would never end: the
        # iteration limit of a run stops it.
        while spent() < config.budget and done < MAX_BUDGET:
            # A step never runs past the point where the optimiser needs scores (a GA
            # generation's end), so the GA's run does not depend on the batch size.
            n = min(config.batch_size, config.budget - spent(),
                    opt.ask_limit() or config.batch_size)
            x = np.asarray(opt.ask(n), dtype=float)
            designs = [space.decode(row) for row in x]
            scored = evaluator.score(designs, done)
            vectors = None
            if config.objectives:
                # A front's figures as they are (stored), and told with every column to
                # maximise; an infeasible design is a failed row.
                vectors = [None if sim is None else front_values(sim, config.objectives, name)
                           for sim, _ in scored]
                opt.tell(x, np.array([
                    [np.nan] * len(config.objectives) if v is None else
                    [val if up else -val for val, (_, up) in zip(v, config.objectives)]
                    for v in vectors]))
                # The single score of a front's row: its first figure as told (negated when
                # minimised), so that the run's best is the best in that figure.
                up = config.objectives[0][1]
                y = np.array([(penalty if up else _BELOW_ANY) if v is None else
                              (v[0] if up else -v[0]) for v in vectors])
            else:
                y = np.array([penalty if sim is None else figure_of(sim, figure, name)
                              for sim, _ in scored])
                opt.tell(x, y)
            rows = []
            for k, (row, d, (sim, cached)) in enumerate(zip(x, designs, scored)):
                rows.append({
                    "iteration": done + k, "x": row.tolist(),
                    "inclinations": list(d.inclinations_deg), "counts": list(d.counts),
                    "feasible": d.feasible, "cached": cached,
                    "rate": None if sim is None else sim["rate"], "score": float(y[k]),
                    "elements": d.elements(),
                    "scores": None if vectors is None or vectors[k] is None else vectors[k],
                })
                if sim is not None and (best is None or y[k] > best):
                    best = float(y[k])
            store.add_iterations(name, rows, pickle.dumps(opt))
            done += n
            calls += sum(r["feasible"] and not r["cached"] for r in rows)
            if progress:
                progress(spent(), config.budget, best)
        store.mark_finished(name)
        return summarize(store, name, time.perf_counter() - start)
    finally:
        store.release_run(name)


def check_baseline(kind: str, n_planes: int | None) -> None:
    """Refuse an unknown baseline, or a D that brute force (one plane) does not have.

    Raises:
        QsatnetError: naming the kind or ``--orbits`` and the remedy.
    """
    if kind not in BASELINES:
        raise QsatnetError(f"unknown baseline '{kind}'; use one of {', '.join(BASELINES)}")
    if kind == "walker" and n_planes not in (None, 1):
        raise QsatnetError(
            f"baseline walker sweeps every number of planes P dividing N, so --orbits "
            f"{shorten(n_planes)} does not apply; drop --orbits"
        )
    if kind == "brute-force" and n_planes not in (None, 1):
        raise QsatnetError(
            f"baseline brute-force sweeps one plane, so --orbits {shorten(n_planes)} does not "
            "apply; drop --orbits (or give --orbits 1), or use baseline equispaced "
            f"--orbits {shorten(n_planes)} or optimize --orbits {shorten(n_planes)}"
        )


def baseline(
    scenario: Scenario,
    kind: str,
    store: RunStore,
    n_planes: int | None = None,
    step_deg: float = 1.0,
    run: str | None = None,
    executor=None,
    progress: Progress | None = None,
    stations: Stations | None = None,
    objective: str = "rate",
    protocol: str = "default",
) -> RunSummary:
    """Run (or resume) a baseline of :func:`qsatnet.search.baselines.baseline_trials`.

    Args:
        kind: ``equispaced`` (3 trials over D planes), ``brute-force`` (one plane swept in
            ``step_deg`` steps) or ``reference`` (the one five-plane reference design; the run
            the study stores as ``reference-<stations>``).
        n_planes: D for ``equispaced`` (1 if None); the other kinds have their own D and
            refuse another one (1 is taken as "not given").
        objective: the figure the best trial is chosen by (:data:`qsatnet.figures.OBJECTIVES`).
        protocol: ``paper`` marks a run of the published protocol (its baselines are these).

    Raises:
        QsatnetError: an unknown kind, or a D the kind does not have.
    """
    start = time.perf_counter()
    stations = stations if stations is not None else scenario_stations(scenario)
    executor = executor or SerialExecutor()
    n_total = scenario.n_satellites
    check_baseline(kind, n_planes)
    figure = figures.OBJECTIVES[check_objective(objective)][0]
    trials = baseline_trials(kind, 1 if n_planes is None else n_planes, n_total, step_deg)
    if kind == REFERENCE:
        fixed = len(trials[0][1].counts)
        if n_planes not in (None, 1, fixed):
            raise QsatnetError(
                f"baseline reference is the {fixed}-plane reference design (D = {fixed}), not "
                f"--orbits {shorten(n_planes)}; drop --orbits"
            )
    if kind == "equispaced":
        n_planes = 1 if n_planes is None else n_planes
        params = {"n_planes": n_planes}
    elif kind == "brute-force":
        n_planes, params = 1, {"step_deg": step_deg}
    elif kind == "walker":  # D = 0: the trials have every number of planes
        n_planes, params = 0, {"step_deg": step_deg}
    else:  # the reference: what the study's reference run stores, so both name one run
        n_planes, params = len(trials[0][1].counts), {}
    name = run or (f"{kind}-D{n_planes}-{scenario.stations}" if kind == "equispaced"
                   else f"{kind}-{scenario.stations}")
    if objective != "rate":  # the field came later: at its default, old runs keep their identity
        params["objective"] = objective
    if protocol not in PROTOCOLS:
        raise QsatnetError(f"unknown protocol {shorten(protocol)}; use {' or '.join(PROTOCOLS)}")
    if protocol != "default":
        params["protocol"] = protocol
    full = {"kind": kind, **_run_identity(scenario), "n_total": n_total, **params}
    store.open_run(name, kind, n_planes, scenario.stations, 0, len(trials), full,
                   _station_records(stations))
    try:
        done = store.iteration_count(name)
        evaluator = _Evaluator(store, name, scenario, stations, executor)
        best = None
        # Batches of one trial per worker so that each batch is stored as soon as it finishes.
        batch = max(1, executor.workers)
        while done < len(trials):
            chunk = trials[done : done + batch]
            scored = evaluator.score([d for _, d in chunk], done)
            rows = [
                {"iteration": done + k, "x": list(d.inclinations_deg), "label": label,
                 "inclinations": list(d.inclinations_deg), "counts": list(d.counts),
                 "feasible": True, "cached": cached, "rate": sim["rate"],
                 "score": figure_of(sim, figure, name), "elements": d.elements()}
                for k, ((label, d), (sim, cached)) in enumerate(zip(chunk, scored))
            ]
            store.add_iterations(name, rows, None)
            done += len(chunk)
            best = max(([] if best is None else [best]) + [r["score"] for r in rows])
            if progress:
                progress(done, len(trials), best)
        store.mark_finished(name)
        return summarize(store, name, time.perf_counter() - start)
    finally:
        store.release_run(name)
