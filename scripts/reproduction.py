"""The numbers of docs/reproduction.md: every published figure beside the study's.

Run: ``python scripts/reproduction.py [--store study-paper/runs.sqlite] [--workers 2]
[--no-resimulate] [--write docs/reproduction.md]``. With ``--write`` the tables replace those of
the page, between its two ``<!-- tables ... -->`` markers, instead of being printed.

Reads a ``qsatnet study --paper`` store (a copy is read, so a running study may go on writing),
or its xz archive (``runs.sqlite.xz``, made by ``scripts/store_archive.py``), and prints
markdown tables:

1. the published figures of the study against this store's (default sky: night-only at the
   March equinox), with the ratio ours / published;
2. the same figures under ``night-all-day``: the D = 1 sweep and the D = 5 equispaced readings
   are re-simulated in full, and every other figure is the store's best design of its cell
   re-simulated (a lower bound on what a search under that sky would find);
3. the headline figures under both click models (``spec``, the default, and ``authors``), under
   three skies (the study's, ``night-all-day`` and ``radiance``, the daylight sky), as
   re-simulations of the same designs;
4. the findings that hinge on the protocol: LCB against EI per cell, the call at which each
   search first reached its final best, and the GA's gains after call 1000.

Re-simulations are kept in ``<store dir>/resimulated.json`` (keyed by the scenario's digest), so a
second run only simulates what is new. Cells the store does not hold yet print "not run".
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import os
import statistics
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from store_archive import copy_store  # this script's folder is on sys.path

from qsatnet.search.baselines import brute_force_trials, equispaced_trials

# The published figures (the study this project reproduces; SPEC.md s.1-9), EPR pairs/s.
PUBLISHED = {
    "best single plane, population": 1.57e6,
    "best single plane, random-land": 5.22e5,
    "best two-plane design, population": 2.06e6,
    "best design, population": 2.09e6,
    "best design, random-land": 8.58e5,
    "five equispaced planes, population": 1.50e6,
    "population / random-land, best designs": 2.52,
}
PUBLISHED_BO_CALL = 404  # the call at which BO reached its best, population
PUBLISHED_GA_LATE = "GA's best came after call 1000"
PUBLISHED_LCB_EI = "LCB beats EI"
PUBLISHED_EQUISPACED_GAP = (0.28, 0.57)  # optimised designs over equispaced ones, D >= 2
SETS = ("population", "random-land")
# The skies of the click-model table: the study's, a night sky all day, and the daylight sky
# (where the two click models part).
SKIES = ("night-only", "night-all-day", "radiance")
SEARCHES = ("bo-lcb", "bo-ei", "ga")
REPRODUCED_WITHIN = 0.10  # a rate within 10% of the published one counts as reproduced
# The lines between which --write puts the tables.
BEGIN = "<!-- tables: written by scripts/reproduction.py --write; edit the script, not them -->"
END = "<!-- end of the tables -->"


def _results(store: Path):
    """The store's runs, read from a copy (a running study may go on writing the store)."""
    from qsatnet.report import load_results
    from qsatnet.runs.store import RunStore

    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "runs.sqlite"
        copy_store(store, copy)  # the store itself, or the repository's .xz archive of it
        with RunStore(copy) as s:
            results, _ = load_results(s)
    return results


def _design(r) -> list[list[float]]:
    return [[float(i), int(c)] for i, c in zip(r.best_inclinations_deg, r.best_counts) if c]


def _best(results, stations: str, orbits: int | None = None, methods=None):
    pool = [r for r in results if r.stations == stations and r.best_rate_epr_per_s is not None
            and r.method != "reference" and (orbits is None or r.orbits == orbits)
            and (methods is None or r.method in methods)]
    return max(pool, key=lambda r: r.best_rate_epr_per_s, default=None)


def _rate_job(job: str) -> tuple[str, float, float]:
    os.environ.setdefault("QSATNET_THREADS", "1")
    from qsatnet import Scenario, simulate

    res = simulate(Scenario.from_dict(json.loads(job)))
    return job, float(res.rate_epr_per_s), float(res.mean_fidelity)


class Resimulator:
    """Re-simulations of designs under other sky or click models, cached in a JSON file.

    A job is the scenario of one day as JSON text (sorted keys); the file keeps each day's
    ``[rate, mean fidelity]`` under the SHA-256 of that text.
    """

    ABOUT = ("re-simulated days of scripts/reproduction.py: 'days' maps the SHA-256 of each "
             "day's scenario JSON (json.dumps, sorted keys) to [rate EPR/s, mean fidelity]")

    def __init__(self, path: Path, workers: int, enabled: bool) -> None:
        self.path, self.workers, self.enabled = path, workers, enabled
        stored = json.loads(path.read_text()) if path.exists() else {"days": {}}
        if "days" not in stored:  # the first format: keyed by the scenario text itself
            stored = {"days": {self.digest(k): v for k, v in stored.items()}}
        self.cache = stored["days"]

    @staticmethod
    def key(scenario: dict, orbits, **changes) -> str:
        return json.dumps({**scenario, **changes, "orbits": orbits}, sort_keys=True)

    @staticmethod
    def digest(job: str) -> str:
        return hashlib.sha256(job.encode("utf-8")).hexdigest()

    def run(self, jobs: list[str]) -> None:
        todo = sorted({j for j in jobs if self.digest(j) not in self.cache})
        if todo and self.enabled:
            print(f"re-simulating {len(todo)} designs ...", file=sys.stderr, flush=True)
            with ProcessPoolExecutor(self.workers) as pool:
                for job, rate, fid in pool.map(_rate_job, todo, chunksize=2):
                    self.cache[self.digest(job)] = [rate, fid]
        if self.enabled:
            self.path.write_text(json.dumps({"about": self.ABOUT, "days": self.cache}, indent=0,
                                            sort_keys=True))

    def rate(self, job: str) -> float | None:
        got = self.cache.get(self.digest(job))
        return None if got is None else got[0]


def _fmt(v: float | None) -> str:
    return "not run" if v is None else f"{v:.3g}" if v < 100 else f"{v:.3e}"


def _row(name: str, ours: float | None, published: float, where: str = "") -> str:
    if ours is None:
        return f"| {name} | {_fmt(published)} | not run | | |"
    ratio = ours / published
    verdict = "reproduced" if abs(ratio - 1) <= REPRODUCED_WITHIN else "not reproduced"
    return f"| {name} | {_fmt(published)} | {_fmt(ours)}{where} | {ratio:.2f} | {verdict} |"


def _where(r) -> str:
    if r is None:
        return ""
    planes = "; ".join(f"{i:.1f} x {c}" for i, c in _design(r))
    return f" ({r.method}, {planes})"


def headline(results, rate_of) -> list[tuple[str, float | None, str]]:
    """The published rate figures: ``(name, ours, where)``; ``rate_of(run, kind)`` gives a run's
    rate under the table's model (None: not available)."""
    out = []
    for st in SETS:
        bf = next((r for r in results if r.stations == st and r.method == "brute-force"), None)
        out.append((f"best single plane, {st}", rate_of(bf, "sweep"), _where_sweep(bf, rate_of)))
    two = _best(results, "population", 2)
    out.append(("best two-plane design, population", rate_of(two, "design"), _where(two)))
    bests = {st: _best(results, st) for st in SETS}
    for st in SETS:
        out.append((f"best design, {st}", rate_of(bests[st], "design"), _where(bests[st])))
    eq = next((r for r in results if r.stations == "population" and r.method == "equispaced"
               and r.orbits == 5), None)
    out.append(("five equispaced planes, population", rate_of(eq, "equispaced"), ""))
    pop, rnd = (rate_of(bests[st], "design") for st in SETS)
    out.append(("population / random-land, best designs",
                None if pop is None or rnd is None else pop / rnd, ""))
    return out


def _where_sweep(bf, rate_of) -> str:
    inc = rate_of(bf, "sweep-at")
    return "" if inc is None else f" (at {inc:g} deg)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", default="study-paper/runs.sqlite.xz")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-resimulate", action="store_true",
                    help="print what the cache holds; simulate nothing")
    ap.add_argument("--write", metavar="PAGE", type=Path,
                    help="replace the tables of PAGE (between its markers) instead of printing")
    args = ap.parse_args()
    if args.write is None:
        tables(args)
        return
    page = args.write.read_text(encoding="utf-8")
    if page.count(BEGIN) != 1 or page.count(END) != 1 or page.index(BEGIN) > page.index(END):
        raise SystemExit(f"{args.write} needs one {BEGIN!r} line and, after it, one {END!r} line")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        tables(args)
    head, rest = page.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    args.write.write_text(f"{head}{BEGIN}\n{out.getvalue().strip()}\n\n{END}{tail}",
                          encoding="utf-8")
    print(f"wrote the tables of {args.write}", file=sys.stderr)


def tables(args) -> None:
    """Print every table of the page."""
    print('Rates in EPR pairs/s; "ours" names the design and the method that found it. An '
          "unfinished cell (running, or stopped) contributes its best so far to the first three "
          "tables; with several seeds, a best is the best of every seed.")
    store = Path(args.store)
    results = _results(store)
    resim = Resimulator(store.parent / "resimulated.json", args.workers, not args.no_resimulate)

    # --- what to re-simulate: night-all-day sweeps and readings, each cell's best design under
    # each (sky, click model) ---
    variants = {f"{sky}/{cm}": {**({} if sky == "night-only" else {"sky": sky}),
                                 **({} if cm == "spec" else {"click_model": cm})}
                for sky in SKIES for cm in ("spec", "authors")}
    keys = []
    sweeps = {}
    for r in results:
        if r.method == "brute-force":
            incs = [d.inclinations_deg[0] for _, d in brute_force_trials(r.n_satellites,
                                                                          r.step_deg or 1.0)]
            sweeps[r.name] = incs
            keys += [resim.key(r.scenario, [[inc, r.n_satellites]], sky="night-all-day")
                     for inc in incs]
        elif r.method == "equispaced" and r.orbits == 5:
            keys += [resim.key(r.scenario, _equispaced_orbits(label, r), sky="night-all-day")
                     for label, _ in r.trials]
    for st in SETS:
        for d in sorted({r.orbits for r in results}):
            b = _best(results, st, d)
            if b is not None:
                keys += [resim.key(b.scenario, _design(b), **ch) for ch in variants.values()
                         if ch]
    resim.run(keys)

    def rate_under(changes: dict):
        def rate_of(r, kind):
            if r is None:
                return None
            if kind in ("sweep", "sweep-at"):
                if not changes:
                    return r.best_inclinations_deg[0] if kind == "sweep-at" else r.best_rate_epr_per_s
                pairs = [(inc, resim.rate(resim.key(r.scenario, [[inc, r.n_satellites]], **changes)))
                         for inc in sweeps[r.name]]
                pairs = [p for p in pairs if p[1] is not None]
                if len(pairs) < len(sweeps[r.name]):
                    return None
                inc, best = max(pairs, key=lambda p: p[1])
                return inc if kind == "sweep-at" else best
            if kind == "equispaced":
                if not changes:
                    return r.best_rate_epr_per_s
                vals = [resim.rate(resim.key(r.scenario, _equispaced_orbits(label, r), **changes))
                        for label, _ in r.trials]
                return None if None in vals else max(vals)
            if not changes:
                return r.best_rate_epr_per_s
            return resim.rate(resim.key(r.scenario, _design(r), **changes))
        return rate_of

    for title, changes in (("default sky (night-only at the March equinox), from the store", {}),
                           ("night-all-day (sweeps re-simulated; designs are the default sky's "
                            "bests, re-simulated)", {"sky": "night-all-day"})):
        print(f"\n#### Published against ours: {title}\n")
        print("| figure | published | ours | ours / published | verdict (within 10%) |")
        print("|---|---|---|---|---|")
        for name, ours, where in headline(results, rate_under(changes)):
            print(_row(name, ours, PUBLISHED[name], where))

    print("\n#### The headline figures under both click models (re-simulated designs)\n")
    print("| figure | " + " | ".join(f"{sky}: spec | {sky}: authors | authors / spec"
                                      for sky in SKIES) + " |")
    print("|---|" + "---|" * (3 * len(SKIES)))
    for st in SETS:
        for d in sorted({r.orbits for r in results}):
            b = _best(results, st, d)
            if b is None:
                continue
            cells = []
            for sky in SKIES:
                pair = [b.best_rate_epr_per_s if not variants[f"{sky}/{cm}"] else resim.rate(
                        resim.key(b.scenario, _design(b), **variants[f"{sky}/{cm}"]))
                        for cm in ("spec", "authors")]
                ratio = ("not run" if None in pair else f"{pair[1] / pair[0]:.4f}")
                cells += [_fmt(pair[0]), _fmt(pair[1]), ratio]
            print(f"| best D = {d}, {st} | " + " | ".join(cells) + " |")

    protocol_findings(results)
    equispaced_readings(results)


def equispaced_readings(results) -> None:
    """Each equispaced reading's rate, and the best search's gain over it (the published gap of
    optimised over equispaced designs is 28-57%)."""
    print("\n#### The equispaced readings (default sky, from the store)\n")
    print("| station set | D | endpoints | interior | mid | grid | best search | its gain over "
          "each reading |")
    print("|---|---|---|---|---|---|---|---|")
    for st in SETS:
        for d in sorted({r.orbits for r in results if r.stations == st}):
            eq = next((r for r in results if r.stations == st and r.orbits == d
                       and r.method == "equispaced"), None)
            if eq is None:
                continue
            rates = dict(eq.trials)
            top = _best(results, st, d, methods=SEARCHES)
            names = ("endpoints", "interior", "mid", "grid")
            gains = ", ".join(f"{n} {top.best_rate_epr_per_s / rates[n] - 1:+.0%}" for n in names
                              if top and rates.get(n)) or "no search yet"
            best = f"{_fmt(top.best_rate_epr_per_s)} ({top.method})" if top else "not run"
            print(f"| {st} | {d} | " + " | ".join(_fmt(rates.get(n)) for n in names)
                  + f" | {best} | {gains} |")
    print(f"\nPublished: five equispaced planes {PUBLISHED['five equispaced planes, population']:.3g}"
          f" (population); optimised designs {PUBLISHED_EQUISPACED_GAP[0]:.0%}-"
          f"{PUBLISHED_EQUISPACED_GAP[1]:.0%} over equispaced ones.")


def _equispaced_orbits(label: str, r) -> list[list[float]]:
    for name, d in equispaced_trials(r.orbits, r.n_satellites):
        if name == label:
            return [[float(i), int(c)] for i, c in zip(d.inclinations_deg, d.counts) if c]
    raise SystemExit(f"equispaced reading {label!r} unknown to qsatnet.search.baselines")


def _seeds_cell(runs) -> str:
    """The median best of a cell's finished seeds, with their number and range if several."""
    rates = sorted(r.best_rate_epr_per_s for r in runs)
    if len(rates) <= 1:
        return _fmt(rates[0] if rates else None)
    return (f"{_fmt(statistics.median(rates))} ({len(rates)} seeds: {_fmt(rates[0])}-"
            f"{_fmt(rates[-1])})")


def protocol_findings(results) -> None:
    print("\n#### The findings that hinge on the protocol (default sky, from the store)\n")
    print("| station set | D | bo-lcb | bo-ei | ga | best search | LCB / EI | equispaced or "
          "sweep | gain over it |")
    print("|---|---|---|---|---|---|---|---|---|")
    for st in SETS:
        for d in sorted({r.orbits for r in results if r.stations == st}):
            runs = {m: [r for r in results if r.stations == st and r.orbits == d
                        and r.method == m and r.best_rate_epr_per_s is not None
                        and r.finished] for m in SEARCHES}
            med = {m: statistics.median([r.best_rate_epr_per_s for r in v]) if v else None
                   for m, v in runs.items()}
            base = next((r for r in results if r.stations == st and r.orbits == d
                         and r.method in ("equispaced", "brute-force")), None)
            done = {m: v for m, v in med.items() if v is not None}
            if not done:
                continue
            top = max(done, key=done.get)
            lcb_ei = (f"{med['bo-lcb'] / med['bo-ei']:.3f}" if med["bo-lcb"] and med["bo-ei"]
                      else "")
            gain = (f"{done[top] / base.best_rate_epr_per_s - 1:+.1%}" if base
                    and base.best_rate_epr_per_s else "")
            print(f"| {st} | {d} | " + " | ".join(_seeds_cell(runs[m]) for m in SEARCHES)
                  + f" | {top} | {lcb_ei} | {_fmt(base.best_rate_epr_per_s if base else None)} |"
                  f" {gain} |")
    print("\nFinished searches only (an unfinished cell is left out); with several seeds each "
          "cell is the median of the seeds' bests, with their number and range.\n")
    print("| run | simulator calls | iterations without a call (penalised or cached) | first "
          "call of the final best | first call within 0.1% of it | best at call 1000 | final "
          "best | gain after call 1000 |")
    print("|---|---|---|---|---|---|---|---|")
    for r in results:
        if r.method not in SEARCHES or r.best_rate_epr_per_s is None or not r.finished:
            continue
        curve = r.best_so_far_epr_per_s
        at1000 = curve[min(999, len(curve) - 1)]
        late = r.best_rate_epr_per_s / at1000 - 1
        near = next(k + 1 for k, v in enumerate(curve) if v >= 0.999 * r.best_rate_epr_per_s)
        print(f"| {r.name} | {r.simulator_calls} | {r.iterations - r.simulator_calls} | "
              f"{r.first_call_of_best} | {near} | {at1000:.4e} | {r.best_rate_epr_per_s:.4e} | "
              f"{late:+.2%} |")
    print(f"\nPublished: BO reached its best at call {PUBLISHED_BO_CALL} (population); "
          f"{PUBLISHED_GA_LATE}; {PUBLISHED_LCB_EI}; optimised designs "
          f"{PUBLISHED_EQUISPACED_GAP[0]:.0%}-{PUBLISHED_EQUISPACED_GAP[1]:.0%} over equispaced "
          "ones.")


if __name__ == "__main__":
    main()
