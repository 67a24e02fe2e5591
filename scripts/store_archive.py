"""Pack a run store into the xz archive the repository keeps, or unpack it to resume or report.

Run: ``python scripts/store_archive.py pack study-paper/runs.sqlite`` writes
``study-paper/runs.sqlite.xz``; ``python scripts/store_archive.py unpack
study-paper/runs.sqlite.xz`` writes ``study-paper/runs.sqlite`` (refusing to overwrite one
unless ``--force``).

A study store grows by about 27 MB per seed of ``study --paper`` (about 23,000 simulations
with their figures as JSON text, and 28,800 iterations), which xz shrinks four to five times
(three seeds: 84 MB, 18.2 MB as xz). The
repository keeps the archive only; ``pack`` reads the store through SQLite's backup, so a study
may be running while it is packed (the archive then holds what was stored at that moment).
"""

from __future__ import annotations

import argparse
import lzma
import shutil
import sqlite3
import sys
import tempfile
from contextlib import closing
from pathlib import Path

PRESET = 9  # xz -9: the archive is written once per session and read rarely


def _fail(message: str):
    """Bad input: one line on stderr, exit code 2."""
    print(f"store_archive: {message}", file=sys.stderr)
    raise SystemExit(2)


def copy_store(source: Path, target: Path) -> None:
    """Write at ``target`` a plain store of ``source``: a run store (read by SQLite's backup,
    so a writer may be running) or its ``.xz`` archive (decompressed)."""
    if source.suffix == ".xz":
        with lzma.open(source, "rb") as fin, target.open("wb") as fout:
            shutil.copyfileobj(fin, fout, 1 << 20)
    else:
        with closing(sqlite3.connect(source)) as src, closing(sqlite3.connect(target)) as out:
            src.backup(out)


def pack(store: Path) -> Path:
    """Write ``store.xz`` from a consistent copy of ``store``; return the archive's path."""
    if not store.is_file():
        _fail(f"no run store at {store}: give the path of a runs.sqlite")
    target = store.with_name(store.name + ".xz")
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / store.name
        copy_store(store, copy)
        partial = target.with_name(target.name + ".part")
        with copy.open("rb") as fin, lzma.open(partial, "wb", preset=PRESET) as fout:
            shutil.copyfileobj(fin, fout, 1 << 20)
        partial.replace(target)
    return target


def unpack(archive: Path, force: bool) -> Path:
    """Write the store of ``archive`` (``X.sqlite.xz`` gives ``X.sqlite``); return its path."""
    if archive.suffix != ".xz" or not archive.is_file():
        _fail(f"no .xz archive at {archive}: give the path of a runs.sqlite.xz")
    target = archive.with_suffix("")
    if target.exists() and not force:
        _fail(f"{target} exists: add --force to replace it with the archive's store")
    partial = target.with_name(target.name + ".part")
    copy_store(archive, partial)
    partial.replace(target)
    return target


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=("pack", "unpack"))
    ap.add_argument("path", type=Path, help="the store to pack, or the archive to unpack")
    ap.add_argument("--force", action="store_true", help="unpack over an existing store")
    args = ap.parse_args()
    done = pack(args.path) if args.action == "pack" else unpack(args.path, args.force)
    print(f"wrote {done} ({done.stat().st_size / 1e6:.1f} MB)", file=sys.stderr)


if __name__ == "__main__":
    main()
