"""The run store: every evaluation of every run, kept in SQLite (WAL mode) as soon as it finishes.

Tables:
- ``meta``: a marker that the file is a qsatnet store, and its schema version.
- ``runs``: one row per run: name, method, D, station set, seed, budget, the full configuration
  (JSON, with a digest of the station list's content), the station list (JSON), the package
  version, status.
- ``simulations``: one row per simulator call of a run, keyed by the design's cache key; written
  the moment the call returns, so an interrupted batch loses nothing already computed. ``seq`` is
  the iteration that first asked for the design, so it does not depend on completion order.
  ``pairs_served`` and ``handovers`` came with schema 2, ``rates_by_epoch`` (a JSON list, the
  rate of each epoch's day) with schema 3: a store written before them gains the columns when it
  is opened for writing, and its earlier rows hold NULL there (not known).
- ``evaluations``: one row per optimiser iteration (penalised and cached points included), written
  with the optimiser's pickled state in the same transaction after each tell.

Only the driver process writes; workers never touch the file.

Integrity:
- A run is identified by its whole configuration (every scenario field, the optimiser settings
  and the station list's content) except its budget, which may grow (the run is extended).
- A store is created in a temporary file beside its final path, fully initialised, then linked
  into place: a kill or a full disk during creation leaves no store, never a half-made one.
- One process at a time holds a run: :meth:`RunStore.open_run` takes an exclusive lock (a
  ``flock`` on a small ``STORE-run-DIGEST.lock`` file beside the store) that dies with the process.
- SQLite trouble (disk full, a damaged file, a read-only file, a lock held too long) is a
  :class:`QsatnetError` naming the store and the remedy; a failed write leaves everything stored
  before it.
"""

from __future__ import annotations

import contextlib
import functools
import glob
import hashlib
import json
import os
import socket
import sqlite3
import time
import urllib.parse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from qsatnet import __version__
from qsatnet.errors import QsatnetError
from qsatnet.scenario import stored_fields

try:  # POSIX only; elsewhere runs are not locked against a second process
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

SCHEMA_VERSION = 5
_MARKER = "qsatnet-run-store"
_TABLES = frozenset({"meta", "runs", "simulations", "evaluations", "optimizer_state"})
# How long, s, a store operation waits for another process's write to finish before failing.
BUSY_TIMEOUT_S = 30.0
# The configuration key that holds the digest of the station list's content.
STATIONS_KEY = "stations_sha256"
# The configuration key of the SHA-256 of a demand CSV's text (a scenario's ``demand`` that is a
# path; qsatnet.figures.demand_digest): the path alone would let an edited file resume a run
# made with the old one.
DEMAND_KEY = "demand_sha256"
# Columns later schemas added to a table, with their SQL types, in the order they were added.
# ``elements``: the JSON of a design's varied elements (RAAN, altitude, phase), NULL for a
# design of inclinations and counts only. ``figures`` (schema 5): the JSON of every figure of
# a simulated day (qsatnet.figures.FIGURE_KEYS); ``scores``: the JSON list of the values a
# multi-objective optimiser was told (NULL for one objective).
_ADDED_COLUMNS = {
    "simulations": (("pairs_served", "INTEGER"), ("handovers", "INTEGER"),
                    ("rates_by_epoch", "TEXT"), ("elements", "TEXT"), ("figures", "TEXT")),
    "evaluations": (("elements", "TEXT"), ("scores", "TEXT")),
}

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
    pairs_served INTEGER,
    handovers INTEGER,
    rates_by_epoch TEXT,
    elements TEXT,
    figures TEXT,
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
    elements TEXT,
    scores TEXT,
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
    # SHA-256 of the station list's content: runs with equal digests scored the same stations.
    stations_sha256: str = ""


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: equal configurations give equal text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def station_digest(station_list: list[dict]) -> str:
    """SHA-256 of a station list's content (names, coordinates, altitudes, in order)."""
    return hashlib.sha256(canonical_json(station_list).encode()).hexdigest()


def _identity(config: dict, station_list: list[dict]) -> dict:
    """What identifies a run: its configuration without the budget, with the station digest.

    A scenario stored before the sky fields existed gets the values of the model before them
    (:func:`qsatnet.scenario.stored_fields`).

    Stores written before the digest existed keep their station list beside the configuration,
    so their digest is computed from it; their configuration also held the budget.
    """
    out = dict(config)
    out.pop("budget", None)
    out.setdefault(STATIONS_KEY, station_digest(station_list))
    if isinstance(out.get("scenario"), dict):
        out["scenario"] = stored_fields(out["scenario"])
    return out


def _differences(old: dict, new: dict) -> list[str]:
    names = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        if key == STATIONS_KEY:
            names.append("stations (the station list's names, coordinates or altitudes)")
        elif key == DEMAND_KEY:
            names.append("the content of the demand CSV")
        elif isinstance(a, dict) and isinstance(b, dict):
            names += [f"{key}.{k}" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        else:
            names.append(key)
    return names


def _trouble(path: Path, exc: Exception) -> QsatnetError:
    """The one-line error for an SQLite failure on the store at ``path``."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    low = text.lower()
    if isinstance(exc, OverflowError):
        return QsatnetError(f"a value is too large for the run store {path} ({text})")
    if "full" in low:
        return QsatnetError(
            f"the run store {path} cannot grow: {text}; everything stored before is kept, free "
            "disk space and re-run the same command to resume"
        )
    if "readonly" in low or "read-only" in low:
        return QsatnetError(
            f"the run store {path} is read-only ({text}); make the file and its folder writable, "
            "or give another --store"
        )
    if "locked" in low or "busy" in low:
        return QsatnetError(
            f"the run store {path} is locked by another process ({text}); wait for it to finish "
            "and re-run"
        )
    if "malformed" in low or "corrupt" in low or "not a database" in low or "i/o" in low:
        return QsatnetError(
            f"the run store {path} is damaged ({text}); restore it from a copy, or give another "
            "--store"
        )
    if "unable to open" in low:
        return QsatnetError(
            f"cannot open the run store {path} ({text}); check that it and its folder can be "
            "read and written, or give another --store"
        )
    return QsatnetError(f"the run store {path} failed: {text}")


def _guarded(method):
    """Turn SQLite errors raised by a store method into one :class:`QsatnetError`."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except (sqlite3.Error, OverflowError) as exc:
            raise _trouble(self.path, exc) from None

    return wrapper


def _uri(path: Path, **params: str) -> str:
    query = "&".join(f"{k}={v}" for k, v in params.items())
    return f"file:{urllib.parse.quote(str(path.absolute()))}?{query}"


def _failed_creation(path: Path) -> bool:
    """Whether ``path`` is absent or the leftover of a store creation that did not finish.

    A leftover is an empty file, or an SQLite file that holds nothing but (some of) the store's
    own tables, all empty, and no marker: what an interrupted creation of an older qsatnet left.
    Any other file is somebody's data and is never replaced.
    """
    try:
        if path.stat().st_size == 0:
            return True
    except FileNotFoundError:
        return True
    try:
        db = sqlite3.connect(_uri(path, mode="ro"), uri=True)
    except sqlite3.Error:
        return False
    try:
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not tables <= _TABLES:
            return False
        return not any(db.execute(f"SELECT 1 FROM {t} LIMIT 1").fetchone() for t in tables)
    except sqlite3.Error:
        return False
    finally:
        db.close()


@contextlib.contextmanager
def _directory_lock(folder: Path):
    """An exclusive lock on a folder while a store is created in it (no-op where unsupported)."""
    fd = None
    if fcntl is not None:
        try:
            fd = os.open(folder, os.O_RDONLY)
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:
            if fd is not None:
                os.close(fd)
            fd = None
    try:
        yield
    finally:
        if fd is not None:
            os.close(fd)


class RunStore:
    """A qsatnet run store in one SQLite file.

    Args:
        path: the database file.
        create: create the store if it is missing (the default, for commands that run). With
            ``False`` the store must exist and is opened read-only, so a store on a read-only
            file or folder can still be listed and reported.

    Raises:
        QsatnetError: the file exists but is not a qsatnet store, is missing (``create=False``),
            or SQLite cannot open it.
    """

    def __init__(self, path: str | Path, create: bool = True):
        self.path = Path(path)
        self.readonly = not create
        self._locks: dict[str, tuple[int, Path]] = {}
        self._db = None
        if create:
            self._open_or_create()
        else:
            self._open_existing()

    # --- opening ---
    def _open_existing(self) -> None:
        if not self.path.is_file() or self.path.stat().st_size == 0:
            raise QsatnetError(
                f"no run store at '{self.path}'; give the path of an existing store (optimize, "
                "baseline and study create one)"
            )
        try:
            self._db = sqlite3.connect(_uri(self.path, mode="ro"), uri=True, timeout=BUSY_TIMEOUT_S)
            self._check_marker()
        except QsatnetError:
            self.close()
            raise
        except sqlite3.OperationalError:
            # A WAL store in a folder this process cannot write: read it as it is on disk.
            self.close()
            try:
                self._db = sqlite3.connect(_uri(self.path, mode="ro", immutable="1"), uri=True)
                self._check_marker()
            except sqlite3.Error as exc:
                self.close()
                raise _trouble(self.path, exc) from None
            except QsatnetError:
                self.close()
                raise

    def _open_or_create(self) -> None:
        folder = self.path.parent
        if not folder.exists():
            raise QsatnetError(f"store directory '{folder}' does not exist; create it first")
        try:
            if _failed_creation(self.path):
                with _directory_lock(folder):
                    if _failed_creation(self.path):  # another process may have just made it
                        self._create()
            self._db = sqlite3.connect(str(self.path), timeout=BUSY_TIMEOUT_S)
            self._check_marker()
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            with self._db:
                self._db.executescript(_SCHEMA)  # tables added by later versions
            self._migrate()
        except QsatnetError:
            self.close()
            raise
        except sqlite3.Error as exc:
            self.close()
            raise _trouble(self.path, exc) from None

    def _columns(self, table: str) -> tuple[str, ...]:
        return tuple(r[1] for r in self._db.execute(f"PRAGMA table_info({table})"))

    def _missing_columns(self) -> list[tuple[str, str, str]]:
        return [
            (table, name, kind)
            for table, columns in _ADDED_COLUMNS.items()
            for name, kind in columns
            if name not in self._columns(table)
        ]

    def _migrate(self) -> None:
        """Add the columns of later schemas to a store written before them (NULL: not known)."""
        if not self._missing_columns():
            return
        # Another process may be adding them too: look again once holding the write lock.
        self._db.execute("BEGIN IMMEDIATE")
        try:
            for table, name, kind in self._missing_columns():
                self._db.execute(f"ALTER TABLE {table} ADD COLUMN {name} {kind}")
            self._db.execute(
                "UPDATE meta SET value = ? WHERE key = 'schema'", (str(SCHEMA_VERSION),)
            )
            self._db.commit()
        except BaseException:
            self._db.rollback()
            raise

    def _create(self) -> None:
        """A fully initialised empty store at ``self.path``, made elsewhere and linked in."""
        prefix = f".{self.path.name}.creating-{socket.gethostname()}-"
        self._remove_dead_creations(prefix)
        tmp = self.path.with_name(f"{prefix}{os.getpid()}-{time.time_ns()}")
        try:
            db = sqlite3.connect(str(tmp))
            try:
                db.execute("PRAGMA journal_mode=WAL")
                with db:
                    db.executescript(_SCHEMA)
                    db.execute(
                        "INSERT INTO meta VALUES ('marker', ?), ('schema', ?)",
                        (_MARKER, str(SCHEMA_VERSION)),
                    )
            finally:
                db.close()  # the last connection folds the WAL into the file and removes it
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            # A leftover of a failed creation goes, with any journal files it left.
            for p in (self.path, Path(f"{self.path}-wal"), Path(f"{self.path}-shm")):
                with contextlib.suppress(FileNotFoundError):
                    p.unlink()
            try:
                os.link(tmp, self.path)  # never over a file that appeared meanwhile
            except FileExistsError:
                pass  # another process created it first: that store is used
            except OSError:
                os.replace(tmp, self.path)  # a file system without hard links
        except sqlite3.Error as exc:
            raise _trouble(self.path, exc) from None
        except OSError as exc:
            raise QsatnetError(f"cannot create the run store {self.path}: {exc}") from None
        finally:
            for p in (tmp, Path(f"{tmp}-wal"), Path(f"{tmp}-shm"), Path(f"{tmp}-journal")):
                with contextlib.suppress(OSError):
                    p.unlink()

    def _remove_dead_creations(self, prefix: str) -> None:
        """Remove what creations on this host by processes that no longer exist left behind."""
        for p in self.path.parent.glob(f"{glob.escape(prefix)}*"):
            try:
                pid = int(p.name[len(prefix):].split("-")[0])
                os.kill(pid, 0)
            except ProcessLookupError:
                with contextlib.suppress(OSError):
                    p.unlink()
            except (ValueError, OSError):
                continue

    def _check_marker(self) -> None:
        try:
            row = self._db.execute("SELECT value FROM meta WHERE key = 'marker'").fetchone()
        except sqlite3.DatabaseError as exc:
            text = str(exc).lower()
            if "malformed" in text or "corrupt" in text:
                raise _trouble(self.path, exc) from None
            if isinstance(exc, sqlite3.OperationalError) and "no such table" not in text:
                raise  # a file SQLite cannot open as it is; the caller decides
            row = None
        if row is None or row[0] != _MARKER:
            raise QsatnetError(
                f"'{self.path}' is not a qsatnet run store; give another --store path"
            )

    def close(self) -> None:
        for name in list(self._locks):
            self.release_run(name)
        if self._db is not None:
            with contextlib.suppress(sqlite3.Error):
                self._db.close()
            self._db = None

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- run locks ---
    def _lock_path(self, name: str) -> Path:
        digest = hashlib.sha256(name.encode("utf-8", "surrogateescape")).hexdigest()[:16]
        return self.path.with_name(f"{self.path.name}-run-{digest}.lock")

    def _lock_run(self, name: str) -> None:
        """Hold the run against other processes until :meth:`release_run` or :meth:`close`."""
        if fcntl is None or name in self._locks:
            return
        path = self._lock_path(name)
        while True:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise QsatnetError(
                    f"cannot lock run '{name}' beside the store {self.path} ({exc}); make the "
                    "store's folder writable, or give another --store"
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.read(fd, 200).decode("utf-8", "replace").strip() or "unknown"
                os.close(fd)
                raise QsatnetError(
                    f"run '{name}' in {self.path} is held by another process ({holder}); wait "
                    "for it to finish, or stop it, then re-run the same command"
                ) from None
            # A process that released the lock unlinks its file: lock the one at the path.
            try:
                current = os.stat(path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                current = False
            if current:
                break
            os.close(fd)
        self._locks[name] = (fd, path)
        with contextlib.suppress(OSError):  # who holds it is a courtesy to the next process
            os.ftruncate(fd, 0)
            os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}".encode())

    def run_is_held(self, name: str) -> bool:
        """True if a process may hold the run now (this store or another), False if none does.

        A run that is ``running`` in the store but held by no process was stopped, or its
        process died. Read without locking (a probe's lock could make a process that opens the
        run at that moment fail): a holder that released the run unlinked its lock file, and a
        live holder wrote ``pid N on HOST`` into it; a file whose process is gone from this host
        is held by no one. Anything else (another host, an unreadable file, no ``flock``) counts
        as held.
        """
        if fcntl is None or name in self._locks:
            return True
        try:
            text = self._lock_path(name).read_text("utf-8", "replace").split()
        except FileNotFoundError:
            return False
        except OSError:
            return True
        if len(text) != 4 or text[0] != "pid" or text[2] != "on" or not text[1].isdigit():
            return True  # written by no holder yet, or by another version: cannot tell
        if text[3] != socket.gethostname():
            return True
        try:
            os.kill(int(text[1]), 0)
        except ProcessLookupError:
            return False
        except OSError:
            return True  # alive, another user's
        return True

    def status_now(self, info: RunInfo) -> str:
        """``finished``; ``running`` if a process may hold the unfinished run now; ``stopped``
        if none does (:meth:`run_is_held`)."""
        if info.status == "running" and not self.run_is_held(info.name):
            return "stopped"
        return info.status

    def release_run(self, name: str) -> None:
        """Let other processes hold the run (no-op if this store does not hold it)."""
        held = self._locks.pop(name, None)
        if held is None:
            return
        fd, path = held
        with contextlib.suppress(OSError):
            path.unlink()
        os.close(fd)

    # --- runs ---
    @_guarded
    def open_run(
        self, name: str, method: str, orbits: int, stations: str, seed: int, budget: int,
        config: dict, station_list: list[dict],
    ) -> RunInfo:
        """Create the run, or return it if it exists with the same configuration.

        The configuration is stored with the digest of ``station_list`` (key ``stations_sha256``);
        its ``budget``, if any, does not count. A stored run without iterations whose
        configuration differs (it failed before its first iteration) is replaced. Opening a run
        holds it: another process that opens it fails until this store releases it.

        Raises:
            QsatnetError: another process holds the run, or the name exists with another
                configuration.
        """
        self._lock_run(name)
        config = {**config, STATIONS_KEY: station_digest(station_list)}
        row = self._db.execute(
            "SELECT config, station_list FROM runs WHERE name = ?", (name,)
        ).fetchone()
        if row is not None:
            old = _identity(json.loads(row[0]), json.loads(row[1]))
            new = _identity(config, station_list)
            if DEMAND_KEY not in old:  # stored before the digest existed: its path decides
                new.pop(DEMAND_KEY, None)
            if old == new:
                return self.run(name)
            if self.iteration_count(name) > 0:
                raise QsatnetError(
                    f"run '{name}' already exists in {self.path} with another configuration "
                    f"(differs in: {', '.join(_differences(old, new))}); run it with its stored "
                    "configuration, or choose another --run name or --store"
                )
        with self._db:
            if row is not None:  # no iteration was stored: nothing of it is worth keeping
                for table in ("runs", "simulations", "evaluations", "optimizer_state"):
                    column = "name" if table == "runs" else "run"
                    self._db.execute(f"DELETE FROM {table} WHERE {column} = ?", (name,))
            self._db.execute(
                "INSERT INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, 'running', ?, NULL)",
                (name, method, orbits, stations, seed, budget, canonical_json(config),
                 canonical_json(station_list), __version__, time.time()),
            )
        return self.run(name)

    @_guarded
    def run(self, name: str) -> RunInfo:
        row = self._db.execute(
            "SELECT name, method, orbits, stations, seed, budget, config, status, version "
            "FROM runs WHERE name = ?", (name,),
        ).fetchone()
        if row is None:
            raise QsatnetError(f"no run named '{name}' in {self.path}; see 'qsatnet runs'")
        config = json.loads(row[6])
        digest = config.get(STATIONS_KEY) or station_digest(self.station_list(name))
        return RunInfo(row[0], row[1], row[2], row[3], row[4], row[5], config, row[7], row[8],
                       digest)

    @_guarded
    def runs(self) -> list[RunInfo]:
        names = [r[0] for r in self._db.execute("SELECT name FROM runs ORDER BY created, name")]
        return [self.run(n) for n in names]

    @_guarded
    def station_list(self, name: str) -> list[dict]:
        row = self._db.execute("SELECT station_list FROM runs WHERE name = ?", (name,)).fetchone()
        return json.loads(row[0])

    @_guarded
    def set_budget(self, name: str, budget: int) -> None:
        """Record a new budget for the run (it is being extended or cut): it is running again."""
        with self._db:
            self._db.execute(
                "UPDATE runs SET budget = ?, status = 'running', finished = NULL WHERE name = ?",
                (budget, name),
            )

    @_guarded
    def mark_finished(self, name: str) -> None:
        with self._db:
            self._db.execute(
                "UPDATE runs SET status = 'finished', finished = ? WHERE name = ?", (time.time(), name)
            )

    # --- simulations (the evaluation cache) ---
    @_guarded
    def add_simulation(self, run: str, key: str, inclinations, counts, outcome,
                       seq: int | None = None, elements: dict | None = None) -> None:
        """Store one simulator call the moment it returns.

        Args:
            seq: the iteration that first asked for the design; default: the number of calls
                stored so far.
            elements: the design's varied elements (:meth:`qsatnet.search.space.Design.elements`).
        """
        if seq is None:
            seq = self._db.execute(
                "SELECT COUNT(*) FROM simulations WHERE run = ?", (run,)
            ).fetchone()[0]
        fid = outcome.mean_fidelity
        pairs = getattr(outcome, "pairs_served", None)
        handovers = getattr(outcome, "handovers", None)
        by_epoch = getattr(outcome, "rates_by_epoch", None)
        figures = getattr(outcome, "figures", None)
        with self._db:
            self._db.execute(
                "INSERT OR IGNORE INTO simulations (run, key, inclinations, counts, rate, "
                "fidelity, coverage, wall_s, seq, pairs_served, handovers, rates_by_epoch, "
                "elements, figures) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (run, key, json.dumps(list(inclinations)), json.dumps(list(counts)),
                 outcome.rate_epr_per_s, None if fid != fid else fid, outcome.coverage,
                 outcome.wall_s, seq, None if pairs is None else int(pairs),
                 None if handovers is None else int(handovers),
                 None if by_epoch is None else json.dumps([float(r) for r in by_epoch]),
                 None if elements is None else json.dumps(elements),
                 None if figures is None else json.dumps(figures)),
            )

    @_guarded
    def simulations(self, run: str) -> dict[str, dict]:
        """The run's simulator calls by cache key.

        Each is a dict of ``rate``, ``fidelity``, ``coverage``, ``wall_s``, ``pairs_served``,
        ``handovers``, ``rates_by_epoch`` (a list), ``elements`` and ``figures`` (a dict); the
        columns after ``wall_s`` are None where not known (rows of a store written before they
        were kept, which a read-only store still lacks the columns for).
        """
        have = set(self._columns("simulations"))
        extra = [c for c, _ in _ADDED_COLUMNS["simulations"]]
        picked = ", ".join(c if c in have else f"NULL AS {c}" for c in extra)
        rows = self._db.execute(
            f"SELECT key, rate, fidelity, coverage, wall_s, {picked} FROM simulations "
            "WHERE run = ?", (run,)
        )
        names = ("rate", "fidelity", "coverage", "wall_s", *extra)
        out = {row[0]: dict(zip(names, row[1:])) for row in rows}
        for sim in out.values():
            for name in ("rates_by_epoch", "elements", "figures"):
                if sim[name] is not None:
                    sim[name] = json.loads(sim[name])
        return out

    @_guarded
    def simulator_calls(self, run: str) -> int:
        return self._db.execute("SELECT COUNT(*) FROM simulations WHERE run = ?", (run,)).fetchone()[0]

    # --- iterations ---
    @_guarded
    def add_iterations(self, run: str, rows: list[dict], state: bytes | None) -> None:
        """Append iterations and the optimiser state after them, in one transaction."""
        with self._db:
            self._db.executemany(
                "INSERT INTO evaluations (run, iteration, x, label, inclinations, counts, "
                "feasible, cached, rate, score, elements, scores) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [
                    (run, r["iteration"], json.dumps(r["x"]), r.get("label"),
                     json.dumps(r["inclinations"]), json.dumps(r["counts"]), int(r["feasible"]),
                     int(r["cached"]), r["rate"], r["score"],
                     None if r.get("elements") is None else json.dumps(r["elements"]),
                     None if r.get("scores") is None else json.dumps(r["scores"]))
                    for r in rows
                ],
            )
            if state is not None:
                last = max(r["iteration"] for r in rows)
                self._db.execute(
                    "INSERT OR REPLACE INTO optimizer_state VALUES (?, ?, ?)", (run, last, state)
                )

    @_guarded
    def iterations(self, run: str) -> list[dict]:
        """Every stored iteration of the run, in order (``elements`` None where the design has
        no varied elements, or the store predates them; ``scores`` None but in a
        multi-objective run)."""
        have = set(self._columns("evaluations"))
        extra = ", ".join(c if c in have else "NULL" for c in ("elements", "scores"))
        rows = self._db.execute(
            "SELECT iteration, x, label, inclinations, counts, feasible, cached, rate, score, "
            f"{extra} FROM evaluations WHERE run = ? ORDER BY iteration", (run,),
        )
        return [
            {"iteration": i, "x": json.loads(x), "label": lab, "inclinations": json.loads(inc),
             "counts": json.loads(c), "feasible": bool(f), "cached": bool(ca), "rate": r,
             "score": s, "elements": None if e is None else json.loads(e),
             "scores": None if sc is None else json.loads(sc)}
            for i, x, lab, inc, c, f, ca, r, s, e, sc in rows
        ]

    @_guarded
    def iteration_count(self, run: str) -> int:
        return self._db.execute("SELECT COUNT(*) FROM evaluations WHERE run = ?", (run,)).fetchone()[0]

    @_guarded
    def optimizer_state(self, run: str) -> tuple[int, bytes] | None:
        row = self._db.execute(
            "SELECT iteration, state FROM optimizer_state WHERE run = ?", (run,)
        ).fetchone()
        return None if row is None else (row[0], row[1])
