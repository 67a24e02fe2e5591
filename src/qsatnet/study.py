"""The study: every (station set, D, method, seed) cell plus the baselines, into one store.

Each cell is an ordinary resumable run in ``DIR/runs.sqlite`` (names as ``qsatnet optimize`` and
``qsatnet baseline`` give them), so an interrupted study continues cell by cell and evaluation by
evaluation, and finished cells are read back without recomputing (SPEC.md s.9).

Per station set, the study also stores the reference design (30, 60, 90, 120, 150 deg, N / 5
satellites each: 5 x 20 in the reference scenario) as a one-trial ``reference`` run, so that the
report can state every design's gain over it without simulating.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

from qsatnet.errors import QsatnetError
from qsatnet.runs.driver import (
    OptimizeConfig,
    RunSummary,
    _scenario_identity,
    baseline,
    default_run_name,
    optimize,
)
from qsatnet.runs.store import RunStore
from qsatnet.scenario import Scenario, stored_fields
from qsatnet.search.baselines import (
    BASELINES,
    REFERENCE,
    REFERENCE_INCLINATIONS_DEG,
    baseline_trials,
)
from qsatnet.search.optimizers import METHODS, PROTOCOLS
from qsatnet.simulation import scenario_stations
from qsatnet.stations import Stations

STATION_SETS = ("population", "random-land")
ORBIT_COUNTS = (1, 2, 3, 5)
QUICK_BUDGET = 60
QUICK_BRUTE_FORCE_STEP_DEG = 10.0
# The methods of the published study (``study --paper``).
PAPER_METHODS = ("bo-lcb", "bo-ei", "ga")


@dataclass(frozen=True)
class StudyConfig:
    """The grid of a study.

    Attributes:
        stations: station sets.
        orbits: values of D.
        methods: optimisers.
        seeds: number of seeds per cell (seeds 0 .. seeds - 1).
        budget: iterations per optimiser cell.
        brute_force_step_deg: inclination step of the D = 1 brute-force baseline.
        batch_size: points per optimiser step (the number of workers).
        scenario_overrides: scenario fields every cell changes (none by default: every cell,
            quick preset included, simulates the scenario as given).
        protocol: ``default`` or ``paper`` (every cell runs the published variants; SPEC.md
            s.8).
    """

    stations: tuple[str, ...] = STATION_SETS
    orbits: tuple[int, ...] = ORBIT_COUNTS
    methods: tuple[str, ...] = METHODS
    seeds: int = 1
    budget: int = 1200
    brute_force_step_deg: float = 1.0
    batch_size: int = 1
    scenario_overrides: dict = field(default_factory=dict)
    protocol: str = "default"

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise QsatnetError(f"unknown protocol '{self.protocol}'; use {' or '.join(PROTOCOLS)}")
        for m in self.methods:
            if m not in METHODS:
                raise QsatnetError(f"unknown method '{m}'; use a comma list of {', '.join(METHODS)}")
        for d in self.orbits:
            if d < 1:
                raise QsatnetError(f"number of orbits D = {d} must be >= 1")
        if self.seeds < 1:
            raise QsatnetError(f"--seeds {self.seeds} must be >= 1")
        if self.budget < 1:
            raise QsatnetError(f"--budget {self.budget} must be >= 1")
        if not self.stations:
            raise QsatnetError("--stations is empty; give e.g. population,random-land")

    @classmethod
    def quick(cls, **changes) -> StudyConfig:
        """The small preset: budget 60, one seed, a 10 deg brute-force sweep, the full 30 s grid."""
        base = {"budget": QUICK_BUDGET, "seeds": 1, "brute_force_step_deg": QUICK_BRUTE_FORCE_STEP_DEG}
        base.update({k: v for k, v in changes.items() if v is not None})
        return cls(**base)


@dataclass(frozen=True)
class Cell:
    """One unit of work of the grid: an optimiser run or a baseline."""

    stations: str
    orbits: int
    method: str
    seed: int

    @property
    def is_baseline(self) -> bool:
        return self.method in BASELINES

    @property
    def run(self) -> str:
        """The cell's run name (as ``qsatnet optimize`` and ``qsatnet baseline`` name runs)."""
        if self.method == "equispaced":
            return f"equispaced-D{self.orbits}-{self.stations}"
        if self.method in BASELINES:
            return f"{self.method}-{self.stations}"
        return default_run_name(self.method, self.orbits, self.stations, self.seed)


def cells(config: StudyConfig) -> list[Cell]:
    """The grid in run order, seed by seed: for seed 0, per station set the reference design,
    then per D the baseline and each method; then each further seed's searches in the same
    order. A study stopped part-way has then the whole grid for its first seeds, not every
    seed of its first cells."""
    out = []
    for seed in range(config.seeds):
        for st in config.stations:
            if seed == 0:
                out.append(Cell(st, len(REFERENCE_INCLINATIONS_DEG), REFERENCE, 0))
            for d in config.orbits:
                if seed == 0:
                    out.append(Cell(st, d, "brute-force" if d == 1 else "equispaced", 0))
                out.extend(Cell(st, d, m, seed) for m in config.methods)
    return out


def cell_size(cell: Cell, config: StudyConfig) -> int:
    """Iterations of a cell (for the grid's progress display)."""
    if cell.is_baseline:
        return len(baseline_trials(cell.method, cell.orbits, 1, config.brute_force_step_deg))
    return config.budget


def reference_run(
    scenario: Scenario,
    store: RunStore,
    run: str | None = None,
    executor=None,
    stations: Stations | None = None,
) -> RunSummary:
    """Run (or read back) the one-trial run of the reference design over a scenario.

    The design is :func:`qsatnet.search.baselines.reference_trials` for the scenario's N; the
    run is the ``reference`` baseline of :func:`qsatnet.runs.driver.baseline` (its simulation
    stored the moment it returns, then its iteration), so an interrupted one resumes without
    simulating twice, and ``qsatnet baseline reference`` names the same run.

    Args:
        scenario: the scenario (its own orbits give N only).
        store: the run store.
        run: the run name (``reference-<stations>`` by default).
        executor: where the simulation runs (serial by default).
        stations: the scenario's stations, if already loaded.

    Returns:
        The run's summary.
    """
    return baseline(scenario, REFERENCE, store, run=run, executor=executor, stations=stations)


# Largest difference in latitude or longitude, degrees (about 0.1 mm on the ground), at which a
# stored station list counts as the same draw as the one made now.
_STATION_MATCH_DEG = 1e-9


def _stations_as_stored(store: RunStore, set_name: str, stations: Stations) -> Stations:
    """The stations to run a cell of ``set_name`` on: as the study's store holds them, if it can.

    Random-land draws made before the latitudes went through the C library's ``asin`` took
    NumPy's vector arcsin, which on CPUs with AVX-512 can be an ulp off the correctly rounded
    value, so a store may hold a seed's latitudes one ulp from today's draw. Where the first
    stored run of the set has the same names and altitudes as ``stations`` and every position
    within ``_STATION_MATCH_DEG``, the study goes on with the stored list, so its runs resume
    (their identity holds the list's digest) and every cell of the set scores the same stations.
    Otherwise ``stations`` is returned as it is and a stored cell that differs is refused as
    before.
    """
    first = next((info for info in store.runs() if info.stations == set_name), None)
    if first is None:
        return stations
    stored = store.station_list(first.name)
    current = stations.to_records()
    if stored == current or len(stored) != len(current):
        return stations
    for a, b in zip(stored, current):
        if (a.get("name") != b["name"] or a.get("altitude_m", 0.0) != b["altitude_m"]
                or abs(a.get("lat_deg", 1e9) - b["lat_deg"]) > _STATION_MATCH_DEG
                or abs(a.get("lon_deg", 1e9) - b["lon_deg"]) > _STATION_MATCH_DEG):
            return stations
    return Stations.from_records(stored, source=stations.source)


def _conflicts(cell: Cell, stored, stored_stations: list[dict], sc: Scenario, stations: Stations,
               config: StudyConfig) -> list[tuple[str, str]]:
    """How a stored cell differs from this study's, as ``(what differs, remedy)`` pairs."""
    out = []
    old_sc = stored_fields(stored.config.get("scenario", {}))
    new_sc = _scenario_identity(sc)
    fields = sorted(k for k in set(old_sc) | set(new_sc) if old_sc.get(k) != new_sc.get(k))
    if fields:
        out.append((f"scenario field {', '.join(fields)}", "another --out"))
    if stored_stations != stations.to_records():
        out.append((f"the content of station set '{cell.stations}'", "another --out"))
    old_protocol = stored.config.get("protocol", "default")
    if old_protocol != config.protocol:
        out.append((f"the {old_protocol} protocol, not the {config.protocol} one",
                    "the study with --paper" if old_protocol == "paper" else
                    "the study without --paper"))
    if cell.method == "brute-force":
        old, new = stored.config.get("step_deg"), config.brute_force_step_deg
        if old is not None and old != new:
            flag = "--quick" if old == QUICK_BRUTE_FORCE_STEP_DEG else "the study without --quick"
            out.append((f"a {old:g} deg brute-force sweep, not {new:g} deg", flag))
    elif not cell.is_baseline:
        old = stored.config.get("budget")
        if old is not None and old != config.budget:
            out.append((f"budget {old}, not {config.budget}", f"--budget {old}"))
        old = stored.config.get("batch_size")
        if old is not None and old != config.batch_size:
            points = "point" if old == 1 else "points"
            out.append((f"{old} {points} per optimiser step, not {config.batch_size}",
                        f"--workers {old}"))
    return out


def _is_config_conflict(exc: QsatnetError) -> bool:
    # The store refuses a run name stored with another configuration in these words.
    text = str(exc)
    return "another configuration" in text or "differs" in text


def _study_conflict(out: Path, cell: Cell, diffs: list[tuple[str, str]]) -> QsatnetError:
    what = "; ".join(d for d, _ in diffs)
    remedies = sorted({r for _, r in diffs if r != "another --out"})
    keep = f"re-run with {' and '.join(remedies)} to continue it, or " if remedies else ""
    return QsatnetError(
        f"the study in '{out}' was made with another configuration (cell {cell.run}: {what}); "
        f"{keep}give another --out DIR for this configuration"
    )


class _CellStopped(Exception):
    """A cell left because its study is stopping (raised in the cell's own thread)."""


def _run_cell(cell: Cell, sc: Scenario, config: StudyConfig, store: RunStore, executor, tick,
              stations: Stations) -> RunSummary:
    if cell.is_baseline:  # the reference design included: its cell has D = 5
        return baseline(sc, cell.method, store, n_planes=cell.orbits,
                        step_deg=config.brute_force_step_deg, run=cell.run,
                        executor=executor, progress=tick, stations=stations,
                        protocol=config.protocol)
    cfg = OptimizeConfig(cell.method, cell.orbits, budget=config.budget,
                         seed=cell.seed, batch_size=config.batch_size, protocol=config.protocol)
    return optimize(sc, cfg, store, run=cell.run, executor=executor, progress=tick,
                    stations=stations)


def run_study(
    out_dir: str | Path,
    config: StudyConfig,
    scenario: Scenario | None = None,
    executor=None,
    progress: Callable[[int, int, str], None] | None = None,
    concurrent_cells: int = 1,
) -> list[RunSummary]:
    """Run (or resume) every cell of the grid into ``out_dir/runs.sqlite``.

    Args:
        out_dir: the study folder (created if missing).
        config: the grid.
        scenario: the scenario each cell starts from (reference by default; its orbits are
            replaced by each design).
        executor: where simulator calls run (serial by default).
        progress: ``progress(done, total, label)`` after every stored iteration of the grid.
        concurrent_cells: cells driven at once (threads of this process, each with its own
            store connection; the simulations themselves run on the executor). Cells are
            independent, so the results do not depend on it.

    Returns:
        One summary per cell, in grid order.

    With concurrent cells, an interruption (Ctrl-C, SIGTERM) or a failed cell returns at once:
    no further cell starts, and each running cell stops after the iteration it is storing, so
    the study resumes exactly. Simulations still in flight end when the caller closes its
    executor (the CLI does so on its way out); the cells waiting on them then stop too.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = (scenario or Scenario()).replace(**config.scenario_overrides)
    grid = cells(config)
    sizes = [cell_size(c, config) for c in grid]
    total = sum(sizes)
    done = [0] * len(grid)
    lock = threading.Lock()
    stop = threading.Event()
    RunStore(out / "runs.sqlite").close()  # create the schema once, before any thread

    def run_cell(i: int) -> RunSummary:
        cell = grid[i]
        sc = base.replace(stations=cell.stations)
        label = f"{cell.stations} D={cell.orbits} {cell.method}"

        def tick(n, _total, _best):
            # Called after every stored iteration: where a stopped study leaves a cell.
            if stop.is_set():
                raise _CellStopped(cell.run)
            with lock:
                done[i] = n
                if progress:
                    progress(sum(done), total, label)

        if stop.is_set():
            raise _CellStopped(cell.run)

        with RunStore(out / "runs.sqlite") as store:
            stations = _stations_as_stored(store, cell.stations, scenario_stations(sc))
            try:
                stored = store.run(cell.run)
            except QsatnetError:
                stored = None
            try:
                s = _run_cell(cell, sc, config, store, executor, tick, stations)
            except QsatnetError as exc:
                # A stored cell that refuses this study's configuration: say what the study
                # itself can change (its flags or its folder), not the store's --run/--store.
                # Other errors (a full disk, a busy store) pass through as they are.
                refused = stored is not None and _is_config_conflict(exc)
                diffs = _conflicts(cell, stored, store.station_list(cell.run), sc, stations,
                                   config) if refused else []
                if diffs:
                    raise _study_conflict(out, cell, diffs) from None
                raise
        tick(sizes[i], None, None)
        return s

    if concurrent_cells <= 1:
        return [run_cell(i) for i in range(len(grid))]
    pool = ThreadPoolExecutor(max_workers=concurrent_cells, thread_name_prefix="qsatnet-cell")
    try:
        futures = [pool.submit(run_cell, i) for i in range(len(grid))]
        wait(futures, return_when=FIRST_EXCEPTION)
        for f in futures:  # the first failed cell in grid order, once one has failed
            if f.done() and f.exception() is not None:
                raise f.exception()
        return [f.result() for f in futures]
    except BaseException:
        # Ctrl-C, SIGTERM or a failed cell: no cell starts, every running cell stops after
        # the iteration it is storing (the caller's executor, closed on the way out, ends the
        # simulations in flight), and the study is left as an interrupted one, to resume.
        stop.set()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=False)
