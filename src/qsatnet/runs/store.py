"""The run store: every evaluation of every run, kept in SQLite (WAL mode) as soon as it finishes.

Tables:
- ``meta``: a marker that the file is a qsatnet store, and its schema version.
- ``runs``: one row per run: name, method, D, station set, seed, budget, the full configuration
  (JSON), the station list (JSON), the package version, status.
- ``simulations``: one row per simulator call of a run, keyed by the design's cache key; written
  the moment the call returns, so an interrupted batch loses nothing already computed.
- ``evaluations``: one row per optimiser iteration (penalised and cached points included), written
  with the optimiser's pickled state in the same transaction after each tell.

Only the driver process writes; workers never touch the file.
"""

from __future__ import annotations

import json
import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from qsatnet import __version__
from qsatnet.errors import QsatnetError

SCHEMA_VERSION = 1
_MARKER = "qsatnet-run-store"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    name TEXT PRIMARY KEY,
    method TEXT NOT NULL,
    orbits INTEGER NOT NULL,
    stations TEXT NOT NULL,
    seed INTEGER NOT NULL,
    budget INTEGER NOT NULL,
    config TEXT NOT NULL,
    station_list TEXT NOT NULL,
    version TEXT NOT NULL,
    status TEXT NOT NULL,
    created REAL NOT NULL,
    finished REAL
);
CREATE TABLE IF NOT EXISTS simulations (
    run TEXT NOT NULL,
    key TEXT NOT NULL,
    inclinations TEXT NOT NULL,
    counts TEXT NOT NULL,
    rate REAL NOT NULL,
    fidelity REAL,
    coverage REAL NOT NULL,
    wall_s REAL NOT NULL,
    seq INTEGER NOT NULL,
    PRIMARY KEY (run, key)
);
CREATE TABLE IF NOT EXISTS evaluations (
    run TEXT NOT NULL,
    iteration INTEGER NOT NULL,
    x TEXT NOT NULL,
    label TEXT,
    inclinations TEXT NOT NULL,
    counts TEXT NOT NULL,
    feasible INTEGER NOT NULL,
    cached INTEGER NOT NULL,
    rate REAL,
    score REAL NOT NULL,
    PRIMARY KEY (run, iteration)
);
CREATE TABLE IF NOT EXISTS optimizer_state (
    run TEXT PRIMARY KEY,
    iteration INTEGER NOT NULL,
    state BLOB NOT NULL
);
"""


@dataclass(frozen=True)
class RunInfo:
    """A run's row in the store."""

    name: str
    method: str
    orbits: int
    stations: str
    seed: int
    budget: int
    config: dict
    status: str
    version: str


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: equal configurations give equal text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


class RunStore:
    """A qsatnet run store in one SQLite file.

    Args:
        path: the database file; created if missing.

    Raises:
        QsatnetError: the file exists but is not a qsatnet store.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.parent and not self.path.parent.exists():
            raise QsatnetError(f"store directory '{self.path.parent}' does not exist; create it first")
        existed = self.path.exists() and self.path.stat().st_size > 0
        try:
            self._db = sqlite3.connect(str(self.path), timeout=30.0)
            if existed:
                self._check_marker()
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            with self._db:
                self._db.executescript(_SCHEMA)
                self._db.execute(
                    "INSERT OR IGNORE INTO meta VALUES ('marker', ?), ('schema', ?)",
                    (_MARKER, str(SCHEMA_VERSION)),
                )
        except sqlite3.DatabaseError as exc:
            raise QsatnetError(
                f"'{self.path}' is not a qsatnet run store ({exc}); give another --store path"
            ) from None

    def _check_marker(self) -> None:
        try:
            row = self._db.execute("SELECT value FROM meta WHERE key = 'marker'").fetchone()
        except sqlite3.DatabaseError:
            row = None
        if row is None or row[0] != _MARKER:
            raise QsatnetError(
                f"'{self.path}' is not a qsatnet run store; give another --store path"
            )

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- runs ---
    def open_run(
        self, name: str, method: str, orbits: int, stations: str, seed: int, budget: int,
        config: dict, station_list: list[dict],
    ) -> RunInfo:
        """Create the run, or return it if it exists with the same configuration.

        Raises:
            QsatnetError: the name exists with another configuration.
        """
        text = canonical_json(config)
        row = self._db.execute("SELECT config FROM runs WHERE name = ?", (name,)).fetchone()
        if row is not None:
            if row[0] != text:
                old, new = json.loads(row[0]), config
                diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
                raise QsatnetError(
                    f"run '{name}' already exists in {self.path} with another configuration "
                    f"(differs in: {', '.join(diff)}); choose another --run name or --store"
                )
            return self.run(name)
        with self._db:
            self._db.execute(
                "INSERT INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, 'running', ?, NULL)",
                (name, method, orbits, stations, seed, budget, text,
                 canonical_json(station_list), __version__, time.time()),
            )
        return self.run(name)

    def run(self, name: str) -> RunInfo:
        row = self._db.execute(
            "SELECT name, method, orbits, stations, seed, budget, config, status, version "
            "FROM runs WHERE name = ?", (name,),
        ).fetchone()
        if row is None:
            raise QsatnetError(f"no run named '{name}' in {self.path}; see 'qsatnet runs'")
        return RunInfo(row[0], row[1], row[2], row[3], row[4], row[5], json.loads(row[6]), row[7], row[8])

    def runs(self) -> list[RunInfo]:
        names = [r[0] for r in self._db.execute("SELECT name FROM runs ORDER BY created, name")]
        return [self.run(n) for n in names]

    def station_list(self, name: str) -> list[dict]:
        row = self._db.execute("SELECT station_list FROM runs WHERE name = ?", (name,)).fetchone()
        return json.loads(row[0])

    def mark_finished(self, name: str) -> None:
        with self._db:
            self._db.execute(
                "UPDATE runs SET status = 'finished', finished = ? WHERE name = ?", (time.time(), name)
            )

    # --- simulations (the evaluation cache) ---
    def add_simulation(self, run: str, key: str, inclinations, counts, outcome) -> None:
        """Store one simulator call the moment it returns."""
        seq = self._db.execute("SELECT COUNT(*) FROM simulations WHERE run = ?", (run,)).fetchone()[0]
        fid = outcome.mean_fidelity
        with self._db:
            self._db.execute(
                "INSERT OR IGNORE INTO simulations VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (run, key, json.dumps(list(inclinations)), json.dumps(list(counts)),
                 outcome.rate_epr_per_s, None if fid != fid else fid, outcome.coverage,
                 outcome.wall_s, seq),
            )

    def simulations(self, run: str) -> dict[str, dict]:
        """The run's simulator calls by cache key."""
        rows = self._db.execute(
            "SELECT key, rate, fidelity, coverage, wall_s FROM simulations WHERE run = ?", (run,)
        )
        return {k: {"rate": r, "fidelity": f, "coverage": c, "wall_s": w} for k, r, f, c, w in rows}

    def simulator_calls(self, run: str) -> int:
        return self._db.execute("SELECT COUNT(*) FROM simulations WHERE run = ?", (run,)).fetchone()[0]

    # --- iterations ---
    def add_iterations(self, run: str, rows: list[dict], state: bytes | None) -> None:
        """Append iterations and the optimiser state after them, in one transaction."""
        with self._db:
            self._db.executemany(
                "INSERT INTO evaluations VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [
                    (run, r["iteration"], json.dumps(r["x"]), r.get("label"),
                     json.dumps(r["inclinations"]), json.dumps(r["counts"]), int(r["feasible"]),
                     int(r["cached"]), r["rate"], r["score"])
                    for r in rows
                ],
            )
            if state is not None:
                last = max(r["iteration"] for r in rows)
                self._db.execute(
                    "INSERT OR REPLACE INTO optimizer_state VALUES (?, ?, ?)", (run, last, state)
                )

    def iterations(self, run: str) -> list[dict]:
        """Every stored iteration of the run, in order."""
        rows = self._db.execute(
            "SELECT iteration, x, label, inclinations, counts, feasible, cached, rate, score "
            "FROM evaluations WHERE run = ? ORDER BY iteration", (run,),
        )
        return [
            {"iteration": i, "x": json.loads(x), "label": lab, "inclinations": json.loads(inc),
             "counts": json.loads(c), "feasible": bool(f), "cached": bool(ca), "rate": r, "score": s}
            for i, x, lab, inc, c, f, ca, r, s in rows
        ]

    def iteration_count(self, run: str) -> int:
        return self._db.execute("SELECT COUNT(*) FROM evaluations WHERE run = ?", (run,)).fetchone()[0]

    def optimizer_state(self, run: str) -> tuple[int, bytes] | None:
        row = self._db.execute(
            "SELECT iteration, state FROM optimizer_state WHERE run = ?", (run,)
        ).fetchone()
        return None if row is None else (row[0], row[1])
