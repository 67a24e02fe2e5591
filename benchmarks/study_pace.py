"""The pace of a running study: iterations, simulator calls and simulator time per minute.

Run beside a study: ``python benchmarks/study_pace.py study-paper/runs.sqlite [--every 60]
[--for 7200]``. Every ``--every`` seconds it reads the store (read-only) and prints one line: the
time, the iterations and simulator calls stored since the last line, per minute, and the summed
wall time of those calls (worker time) per minute of wall. The ratio of that last figure to the
number of workers is the share of the workers' time spent simulating; the rest is waiting for
the main process (asks, tells, the store). A final line gives the totals over the whole watch.
"""

from __future__ import annotations

import argparse
import sqlite3
import time


def totals(path: str) -> tuple[int, int, float]:
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=30)
    try:
        its = con.execute("SELECT count(*) FROM evaluations").fetchone()[0]
        calls, wall = con.execute("SELECT count(*), coalesce(sum(wall_s), 0) FROM simulations").fetchone()
    finally:
        con.close()
    return int(its), int(calls), float(wall)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store")
    ap.add_argument("--every", type=float, default=60.0)
    ap.add_argument("--for", dest="duration", type=float, default=7200.0)
    args = ap.parse_args()
    t0 = last_t = time.time()
    first = last = totals(args.store)
    print("time      iterations/min  calls/min  simulator s per wall s", flush=True)
    while time.time() - t0 < args.duration:
        time.sleep(args.every)
        now, cur = time.time(), totals(args.store)
        minutes = (now - last_t) / 60.0
        print(f"{time.strftime('%H:%M:%S')}  {(cur[0] - last[0]) / minutes:14.1f}  "
              f"{(cur[1] - last[1]) / minutes:9.1f}  {(cur[2] - last[2]) / (now - last_t):.2f}",
              flush=True)
        last_t, last = now, cur
    minutes = (last_t - t0) / 60.0
    print(f"total over {minutes:.0f} min: {(last[0] - first[0]) / minutes:.1f} iterations/min, "
          f"{(last[1] - first[1]) / minutes:.1f} calls/min, "
          f"{(last[2] - first[2]) / (last_t - t0):.2f} simulator s per wall s", flush=True)


if __name__ == "__main__":
    main()
