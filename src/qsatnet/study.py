"""The study: every (station set, D, method, seed) cell plus the baselines, into one store.

Each cell is an ordinary resumable run in ``DIR/runs.sqlite`` (names as ``qsatnet optimize`` and
``qsatnet baseline`` give them), so an interrupted study continues cell by cell and evaluation by
evaluation, and finished cells are read back without recomputing (SPEC.md s.9).
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from qsatnet.errors import QsatnetError
from qsatnet.runs.driver import OptimizeConfig, RunSummary, baseline, optimize
from qsatnet.runs.store import RunStore
from qsatnet.scenario import Scenario
from qsatnet.search.baselines import EQUISPACED_READINGS, brute_force_trials
from qsatnet.search.optimizers import METHODS
from qsatnet.simulation import scenario_stations

STATION_SETS = ("population", "random-land")
ORBIT_COUNTS = (1, 2, 3, 5)
QUICK_BUDGET = 60
QUICK_BRUTE_FORCE_STEP_DEG = 10.0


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
    """

    stations: tuple[str, ...] = STATION_SETS
    orbits: tuple[int, ...] = ORBIT_COUNTS
    methods: tuple[str, ...] = METHODS
    seeds: int = 1
    budget: int = 1200
    brute_force_step_deg: float = 1.0
    batch_size: int = 1
    scenario_overrides: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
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
        return self.method in ("brute-force", "equispaced")


def cells(config: StudyConfig) -> list[Cell]:
    """The grid in run order: per station set, per D, the baseline then each method and seed."""
    out = []
    for st in config.stations:
        for d in config.orbits:
            out.append(Cell(st, d, "brute-force" if d == 1 else "equispaced", 0))
            for m in config.methods:
                for seed in range(config.seeds):
                    out.append(Cell(st, d, m, seed))
    return out


def cell_size(cell: Cell, config: StudyConfig) -> int:
    """Iterations of a cell (for the grid's progress display)."""
    if cell.method == "brute-force":
        return len(brute_force_trials(1, config.brute_force_step_deg))
    if cell.method == "equispaced":
        return len(EQUISPACED_READINGS)
    return config.budget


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
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = (scenario or Scenario()).replace(**config.scenario_overrides)
    grid = cells(config)
    sizes = [cell_size(c, config) for c in grid]
    total = sum(sizes)
    done = [0] * len(grid)
    lock = threading.Lock()
    RunStore(out / "runs.sqlite").close()  # create the schema once, before any thread

    def run_cell(i: int) -> RunSummary:
        cell = grid[i]
        sc = base.replace(stations=cell.stations)
        stations = scenario_stations(sc)
        label = f"{cell.stations} D={cell.orbits} {cell.method}"

        def tick(n, _total, _best):
            with lock:
                done[i] = n
                if progress:
                    progress(sum(done), total, label)

        with RunStore(out / "runs.sqlite") as store:
            if cell.is_baseline:
                s = baseline(sc, cell.method, store, n_planes=cell.orbits,
                             step_deg=config.brute_force_step_deg, executor=executor,
                             progress=tick, stations=stations)
            else:
                cfg = OptimizeConfig(cell.method, cell.orbits, budget=config.budget,
                                     seed=cell.seed, batch_size=config.batch_size)
                s = optimize(sc, cfg, store, executor=executor, progress=tick, stations=stations)
        tick(sizes[i], None, None)
        return s

    if concurrent_cells <= 1:
        return [run_cell(i) for i in range(len(grid))]
    with ThreadPoolExecutor(max_workers=concurrent_cells) as pool:
        return list(pool.map(run_cell, range(len(grid))))
