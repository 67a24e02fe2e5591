"""Command line: each subcommand parses, calls one library function and prints.

Bad input raises :class:`qsatnet.errors.QsatnetError`; :func:`main` turns it into one line on
stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

from qsatnet.errors import MAX_ECHO_CHARS, QsatnetError, shorten
from qsatnet.scenario import MAX_BUDGET, MAX_SATELLITES, MAX_SEED

# Worker processes one run may start.
MAX_WORKERS = 256
# Seeds per cell of a study.
MAX_STUDY_SEEDS = 1000
# Finest brute-force step: 18,000 simulations over [0, 180] deg.
MIN_STEP_DEG = 0.01
# Kernel compilation on a cold cache (measured, 2 cores: README, Quick start).
COMPILE_S = 80
# Longest error line the command line prints.
_MAX_MESSAGE_CHARS = 4 * MAX_ECHO_CHARS


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2) instead of usage dumps."""

    def error(self, message: str):
        raise QsatnetError(f"{self.prog}: {message}; see '{self.prog} --help'")


def _whole(low: int | None, high: int | None, fix: str):
    """An argparse type: a whole number in [low, high] (a bound left None is the library's)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{shorten(text)} is not a whole number; {fix}"
            ) from None
        if (low is not None and value < low) or (high is not None and value > high):
            span = f"[{'-inf' if low is None else low}, {'inf' if high is None else high}]"
            raise argparse.ArgumentTypeError(f"{shorten(value)} is outside {span}; {fix}")
        return value

    return parse


def _real(text: str) -> float:
    """An argparse type: a number (its range is the library's to check)."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{shorten(text)} is not a number") from None


def _alpha(text: str) -> float:
    """``--alpha``: the proportional-fair exponent, a number >= 0."""
    value = _real(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(
            f"{shorten(text)} is below 0; give an exponent >= 0 (0 is plain greedy-backoff)")
    return value


def _altitude(text: str):
    """``KM`` (an altitude) or ``MIN:MAX`` (a search range), as a float or a pair."""
    parts = text.split(":")
    if len(parts) > 2:
        raise argparse.ArgumentTypeError(f"{shorten(text)} is not KM or MIN:MAX, e.g. 400:1200")
    values = tuple(_real(p) for p in parts)
    return values[0] if len(values) == 1 else values


def _one_line(message: str) -> str:
    """``message`` with unprintable characters escaped and its length bounded."""
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)
    if len(text) > _MAX_MESSAGE_CHARS:
        head = _MAX_MESSAGE_CHARS * 3 // 4
        text = f"{text[:head]}...{text[-(_MAX_MESSAGE_CHARS - head - 3):]}"
    return text


def _add_scenario_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scenario")
    g.add_argument("--config", metavar="FILE.toml", help="scenario TOML file; flags override it")
    g.add_argument("--stations", metavar="SET",
                   help="population (default), random-land (random-land-antarctica, "
                        "random-land-latlon: other readings) or FILE.csv")
    g.add_argument("--station-seed", type=_whole(0, MAX_SEED, "give a seed >= 0"), metavar="N",
                   help="seed of the random-land draw (0)")
    g.add_argument(
        "--orbit", action="append", metavar="INC:COUNT[:RAAN[:ALT[:PHASE]]]",
        help="an orbital plane (deg, satellites, deg, km, deg); repeat for several "
             "(default: 30,60,90,120,150 deg x 20)",
    )
    g.add_argument("--walker", metavar="I:T/P/F[@ALT]",
                   help="a Walker delta pattern: T satellites in P planes at I deg, phasing F")
    g.add_argument("--walker-star", metavar="I:T/P/F[@ALT]",
                   help="a Walker star pattern (RAANs over 180 deg)")
    g.add_argument("--altitude-km", type=_altitude, metavar="KM",
                   help="orbit altitude (550); optimize --vary altitude: the range MIN:MAX "
                        "(400:1200)")
    g.add_argument("--duration-h", type=_real, metavar="H", help="simulated time (24)")
    g.add_argument("--step-s", type=_real, metavar="S", help="sample spacing (30)")
    g.add_argument("--min-elevation-deg", type=_real, metavar="DEG",
                   help="visibility threshold (20)")
    g.add_argument(
        "--scheduler", metavar="NAME",
        help="greedy-backoff (default), global-greedy, exact or proportional-fair",
    )
    g.add_argument("--alpha", type=_alpha, metavar="A",
                   help="proportional-fair: weight each link by (R_p + 1)^-A (1)")
    _add_sky_flags(g)
    f = p.add_argument_group("figures")
    f.add_argument("--floor", metavar="F",
                   help="fidelity floor of goodput and pair-floor: qkd (0.835, default), chsh "
                        "(0.780), distill (0.811), teleport (0.5) or a fidelity")
    f.add_argument("--demand", metavar="SET",
                   help="station pairs of the fairness figures: servable (default), all or "
                        "FILE.csv (station_a,station_b[,weights])")
    f.add_argument("--demand-weights", metavar="W",
                   help="weights of the demand pairs: uniform (default), population or a "
                        "column of the demand CSV")
    f.add_argument("--served-min-rate", type=_real, metavar="R",
                   help="served-share counts pairs with at least R pairs/s (1)")
    f.add_argument("--finite-key", metavar="BOUND",
                   help="key: none (asymptotic, default) or tomamichel2012 (one day per pair)")
    f.add_argument("--eps-sec", type=_real, metavar="E", help="tomamichel2012: secrecy (1e-10)")
    f.add_argument("--eps-cor", type=_real, metavar="E", help="tomamichel2012: correctness (1e-15)")


def _add_sky_flags(g) -> None:
    """The flags of SPEC.md s.10 (simulate, optimize, baseline and study)."""
    g.add_argument("--epoch", metavar="ISO8601",
                   help="UTC time of t = 0 (2025-03-20T09:01Z), or none (with --sky night-all-day)")
    g.add_argument("--sky", metavar="MODEL",
                   help="night-only (default), night-all-day or radiance")
    g.add_argument("--sun-max-elevation-deg", type=_real, metavar="DEG",
                   help="night-only: a station is dark with the Sun at or below this (0)")
    g.add_argument("--seasons", action="store_true",
                   help="average four days: the 2025 equinoxes and solstices")
    g.add_argument("--epochs", metavar="A,B,...", help="average the days of these UTC epochs")
    g.add_argument("--j2", action="store_true", default=None,
                   help="J2 drift of the planes (within a day and between epochs)")


def sky_changes(args: argparse.Namespace) -> dict:
    """The scenario fields the sky flags set (:func:`_add_sky_flags`).

    Raises:
        QsatnetError: flags that contradict each other.
    """
    given = [f for f, v in (("--epoch", args.epoch), ("--seasons", args.seasons or None),
                            ("--epochs", args.epochs)) if v is not None]
    if len(given) > 1:
        raise QsatnetError(
            f"{' and '.join(given)} both choose the days; give one of --epoch, --seasons, --epochs"
        )
    changes: dict = {}
    if args.epoch is not None:
        changes.update(epoch=args.epoch, epochs=())
    if args.seasons:
        changes["epochs"] = "seasons"
    if args.epochs is not None:
        changes["epochs"] = args.epochs
    for flag, name in (("sky", "sky"), ("sun_max_elevation_deg", "sun_max_elevation_deg"),
                       ("j2", "j2")):
        value = getattr(args, flag)
        if value is not None:
            changes[name] = value
    if changes.get("epoch", "").strip().lower() == "none" and "sky" not in changes:
        changes["sky"] = "night-all-day"  # the only sky without a date
    return changes


def scenario_from_args(args: argparse.Namespace):
    """The :class:`qsatnet.Scenario` described by ``--config`` and the scenario flags."""
    from qsatnet.scenario import OrbitPlane, Scenario, parse_floor, walker_planes

    base = Scenario.from_toml(args.config) if args.config else Scenario()
    changes = {}
    if args.stations is not None:
        changes["stations"] = args.stations
    if args.station_seed is not None:
        changes["station_seed"] = args.station_seed
    planes = [OrbitPlane.parse(o) for o in args.orbit or ()]
    for spec, star in ((getattr(args, "walker", None), False),
                       (getattr(args, "walker_star", None), True)):
        if spec is not None:
            planes += walker_planes(spec, star)
    if planes:
        changes["orbits"] = tuple(planes)
    altitude = args.altitude_km
    if isinstance(altitude, tuple):
        if args.command != "optimize":
            raise QsatnetError(
                f"--altitude-km {altitude[0]:g}:{altitude[1]:g} is a search range (optimize "
                "--vary altitude); give one altitude in km here"
            )
    elif altitude is not None:
        changes["altitude_km"] = altitude
    for flag, name in (
        ("step_s", "step_s"),
        ("min_elevation_deg", "min_elevation_deg"),
        ("scheduler", "scheduler"),
        ("alpha", "fair_alpha"),
        ("demand", "demand"),
        ("demand_weights", "demand_weights"),
        ("served_min_rate", "served_min_rate_epr_per_s"),
        ("finite_key", "finite_key"),
        ("eps_sec", "eps_sec"),
        ("eps_cor", "eps_cor"),
    ):
        value = getattr(args, flag, None)
        if value is not None:
            changes[name] = value
    if getattr(args, "floor", None) is not None:
        changes["fidelity_floor"] = parse_floor(args.floor)
    if args.duration_h is not None:
        changes["duration_s"] = args.duration_h * 3600.0
    changes.update(sky_changes(args))
    scenario = base.replace(**changes) if changes else base
    if getattr(args, "alpha", None) is not None and scenario.scheduler != "proportional-fair":
        raise QsatnetError(
            f"--alpha {args.alpha:g} weights the proportional-fair scheduler, not "
            f"{scenario.scheduler}; add --scheduler proportional-fair"
        )
    return scenario


# The modules with compiled kernels that a default simulation uses.
_DEFAULT_PATH_MODULES = (
    "qsatnet.geometry", "qsatnet.candidates", "qsatnet.schedule.backoff",
    "qsatnet.schedule.components", "qsatnet.matching.subset_dp", "qsatnet.matching.fractional",
    "qsatnet.matching.blossom",
)


def _kernels_cold() -> bool:
    """Whether numba's on-disk cache holds no compiled kernel of a module of the default path.

    Reads the cache index of every cached kernel of the modules the default simulation
    (greedy-backoff) compiles most of its time in (an index whose source stamp no longer matches
    reads as empty, as numba itself treats it). The other schedulers' modules hold one small
    kernel each and are left out, so a default run makes the cache warm. Any failure to read
    counts as warm: the notice is a courtesy, never an error.
    """
    try:
        import importlib

        from numba.core.registry import CPUDispatcher

        for name in _DEFAULT_PATH_MODULES:
            module = importlib.import_module(name)
            kernels = [
                v for v in vars(module).values()
                if isinstance(v, CPUDispatcher) and getattr(v, "__module__", None) == name
                and hasattr(getattr(v, "_cache", None), "_cache_file")
            ]
            if kernels and not any(k._cache._cache_file._load_index() for k in kernels):
                return True
    except Exception:  # noqa: BLE001 - any failure means: no notice
        return False
    return False


_NOTICE_SHOWN = False


def _compile_notice() -> None:
    """Say once on stderr that the kernels are being compiled, when the cache is cold."""
    global _NOTICE_SHOWN
    if not _NOTICE_SHOWN and _kernels_cold():
        _NOTICE_SHOWN = True
        print(f"qsatnet: compiling kernels once, about {COMPILE_S} s "
              "(later runs start at once)", file=sys.stderr, flush=True)


def _sample_bar():
    """A tqdm progress callback (samples done, total) on stderr, shown after 2 s on a terminal."""
    from tqdm import tqdm

    # Made now, so that its clock (the delay, the rate) starts with the simulation.
    bar = tqdm(total=None, desc="simulate", unit="sample", leave=False, delay=2.0,
               disable=None, file=sys.stderr)

    def update(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    return update


def _shell_of(args):
    """The satellites of ``--omm`` or ``--tle`` (None without either), checked against the
    flag's format."""
    from qsatnet.shells import read_shell

    if args.omm and args.tle:
        raise QsatnetError("--omm and --tle both given; give one file of satellites")
    path, flag, suffixes = ((args.omm, "--omm", (".csv", ".xml")) if args.omm
                            else (args.tle, "--tle", (".tle", ".txt")))
    if path is None:
        return None
    if Path(path).suffix.lower() not in suffixes:
        raise QsatnetError(
            f"{flag} {shorten(path)}: the file's suffix must be {' or '.join(suffixes)} "
            f"({'CCSDS OMM as CSV or XML' if flag == '--omm' else 'two- or three-line elements'})"
        )
    return read_shell(path)


def _shell_epoch(args, scenario, shell):
    """The scenario with t = 0 at the shell's newest element epoch (to the second), unless an
    epoch was given (a flag or the config's ``epoch``/``epochs``)."""
    from datetime import timedelta

    from sgp4.conveniences import sat_epoch_datetime

    from qsatnet import sky

    given = args.epoch is not None or args.epochs is not None or args.seasons
    if given or (args.config and any(k in _toml_keys(args.config) for k in ("epoch", "epochs"))):
        return scenario
    newest = max(sat_epoch_datetime(s.satrec) for s in shell)
    newest = (newest + timedelta(microseconds=500_000)).replace(microsecond=0)
    return scenario.replace(epoch=sky.format_epoch(newest))


def _toml_keys(path: str) -> set:
    import tomllib

    try:
        return set(tomllib.loads(Path(path).read_text(encoding="utf-8")))
    except (OSError, ValueError):
        return set()


def _write_trace(path: str, result) -> None:
    """``simulate --trace``: one CSV row per scheduled link (SimulationResult.trace)."""
    import csv

    tr, names = result.trace, result.station_names
    try:
        with open(path, "w", encoding="utf-8", newline="") as f:
            w = csv.writer(f)
            w.writerow(["epoch", "t_s", "satellite", "station_a", "station_b", "eta_a", "eta_b",
                        "p_dark", "rate_epr_per_s", "fidelity"])
            for k in range(tr["t_s"].shape[0]):
                w.writerow([result.epochs[tr["day"][k]], repr(float(tr["t_s"][k])),
                            int(tr["satellite"][k]), names[tr["station_a"][k]],
                            names[tr["station_b"][k]]]
                           + [repr(float(tr[c][k])) for c in ("eta_a", "eta_b", "p_dark",
                                                               "rate_epr_per_s", "fidelity")])
    except OSError as exc:
        raise QsatnetError(f"cannot write '{path}' ({exc.strerror}); give a writable path") from None


def _cmd_simulate(args) -> int:
    from qsatnet.simulation import check_size, scenario_stations, simulate
    from qsatnet.sky import days_text

    scenario = scenario_from_args(args)
    shell = _shell_of(args)
    if shell is not None:
        scenario = _shell_epoch(args, scenario, shell)
        if scenario.epoch == "none":
            raise QsatnetError(
                "a shell of real satellites needs a date: epoch 'none' cannot place them; give "
                "--epoch YYYY-MM-DDTHH:MMZ"
            )
    n_sat = scenario.n_satellites if shell is None else len(shell)
    check_size(n_sat, len(scenario_stations(scenario)))
    if args.trace:
        _write_text(args.trace, "")  # a path that cannot be written fails before the day
    _compile_notice()
    result = simulate(scenario, progress=_sample_bar(), shell=shell, trace=bool(args.trace))
    if args.trace:
        _write_trace(args.trace, result)
    if args.json:
        print(json.dumps({**result.summary(), "station_dark_share": result.dark_shares()}))
    else:
        s = result.summary()
        fid = "n/a" if s["mean_fidelity"] is None else f"{s['mean_fidelity']:.5f}"
        print(
            f"{s['satellites']} satellites, {s['stations']} stations, {s['samples']} samples, "
            f"scheduler {s['scheduler']}\n"
            f"  sky           {days_text(result.sky, result.epochs)}\n"
            f"  rate          {s['rate_epr_per_s']:.1f} EPR pairs/s ({_average_of(scenario)})\n"
            + "".join(f"    {e}  {r:.1f}\n" for e, r in zip(s["epochs"], s["rates_by_epoch"])
                      if len(s["epochs"]) > 1)
            + _daylight_lines(s)
            + _close_lines(s)
            + f"  mean fidelity {fid}\n"
            f"  coverage      {100 * s['coverage']:.1f}% of samples\n"
            f"  pairs served  {s['pairs_served']}\n"
            f"  handovers     {s['handovers']}\n"
            + figure_lines(s)
            + f"  wall time     {s['wall_s']:.3f} s"
        )
        if scenario.sky == "radiance" and scenario.min_fidelity == 0.0:
            print("  note: the radiance sky counts daylight noise coincidences (F ~ 0.25-0.5) as "
                  "pairs; set min_fidelity to keep them out", file=sys.stderr)
    return 0


def figure_lines(s: dict) -> str:
    """The figures of SPEC.md s.12 of a ``simulate`` summary, as terminal lines."""
    key = "asymptotic" if s["finite_key"] == "none" else f"finite key {s['finite_key']}"
    return (
        f"  goodput       {s['goodput_epr_per_s']:.1f} EPR pairs/s at F >= "
        f"{s['fidelity_floor']:g} (per link)\n"
        f"  pair floor    {s['pair_floor_rate_epr_per_s']:.1f} EPR pairs/s (pairs whose day "
        f"fidelity >= {s['fidelity_floor']:g})\n"
        f"  fairness over {s['demand_pairs']} demand pairs: alpha-1 {s['alpha_1']:.4g}, "
        f"alpha-2 {s['alpha_2']:.4g}, max-min {s['max_min_epr_per_s']:.4g} EPR pairs/s, "
        f"Jain {s['jain']:.4f}, served share {100 * s['served_share']:.1f}%\n"
        f"  key rate      {s['key_rate_bps']:.1f} bit/s (BBM92, {key})\n"
    )


def _close_lines(s: dict) -> str:
    first = s["first_close_approach"]
    if first is None:
        return ""
    return (
        f"  close approaches  {s['close_approaches']} (satellites of different planes within "
        f"1 km at a sample); first at {first['epoch']} + {first['t_s']:g} s: satellites "
        f"{first['sat_i']} and {first['sat_j']}, {first['distance_km']:.3f} km apart\n"
    )


def _daylight_lines(s: dict) -> str:
    if s["mean_dark_share"] is None:
        return ""
    return (f"  dark share    {100 * s['mean_dark_share']:.1f}% of station-samples\n"
            f"  daylight cost {s['rate_lost_to_daylight_epr_per_s']:.1f} EPR pairs/s (estimate)\n")


def _average_of(scenario) -> str:
    """What the printed rate is the average of: a day, or the simulated span."""
    if scenario.duration_s == 86400.0:
        return "day average"
    return f"average over {scenario.duration_s / 3600.0:g} h"


def _cmd_export(args) -> int:
    from qsatnet.export import write_design

    scenario = scenario_from_args(args)
    path = write_design(scenario, args.out)
    print(f"wrote {path} ({scenario.n_satellites} satellites, {len(scenario.orbits)} planes)")
    return 0


def _cmd_stations(args) -> int:
    from qsatnet.stations import load_stations

    stations = load_stations(args.set, seed=args.station_seed)
    sys.stdout.write(stations.to_csv())
    return 0


def _progress_bar(label: str):
    """A tqdm progress callback (calls done, best rate, time left) on stderr."""
    from tqdm import tqdm

    bar = None

    def update(done: int, total: int, best: float | None) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, desc=label, unit="it", initial=0, leave=False,
                       disable=None, file=sys.stderr)
        bar.n = done
        if best is not None:
            bar.set_postfix_str(f"best {best:.4g} EPR/s", refresh=False)
        bar.refresh()
        if done >= total:
            bar.close()

    return update


def _executor(args):
    """The executor the flags ask for: Dask (--dask), worker processes (--workers N) or serial."""
    from qsatnet.runs.executors import make_executor

    if getattr(args, "dask", None):
        _require_dask()
        from qsatnet.runs.dask_executor import make_dask_executor

        return make_dask_executor(args.dask)
    return make_executor(args.workers or 1)


def _require_dask() -> None:
    """Refuse --dask, naming the install command, when the dask extra is missing."""
    try:
        import dask  # noqa: F401
        import distributed  # noqa: F401
    except ImportError as exc:
        missing = getattr(exc, "name", None) or "dask"
        raise QsatnetError(
            f"--dask needs the dask extra ({missing} is not installed); install it with "
            "pip install \"qsatnet[dask]\" (or pip install -e \".[dask]\" in a clone)"
        ) from None


def _batch_size(args, executor) -> int:
    # One point per worker unless --workers says otherwise; results depend on it, not on where
    # the evaluations run.
    return args.workers or executor.workers


def _check_stations(scenario) -> None:
    """Load the scenario's stations (bad files fail here) and check the size of its simulations."""
    from qsatnet.simulation import check_size, scenario_stations

    check_size(scenario.n_satellites, len(scenario_stations(scenario)))


def _open_store(path: str, create: bool = True):
    from qsatnet.runs.store import RunStore

    return RunStore(path, create=create)


def _cmd_optimize(args) -> int:
    from qsatnet.figures import check_objective, parse_objectives
    from qsatnet.runs.driver import OptimizeConfig, optimize
    from qsatnet.search.space import ALTITUDE_BOUNDS_KM, check_vary

    scenario = scenario_from_args(args)
    bounds = args.altitude_km if isinstance(args.altitude_km, tuple) else None
    vary = check_vary(args.vary or "")
    if bounds is not None and "altitude" not in vary:
        raise QsatnetError(
            f"--altitude-km {bounds[0]:g}:{bounds[1]:g} bounds a search over altitude; add "
            "--vary altitude (or give one altitude, e.g. --altitude-km 550)"
        )
    config = OptimizeConfig(
        method=args.method, n_planes=args.orbits, budget=args.budget, seed=args.seed,
        batch_size=args.workers or 1, min_sats=args.min_sats, allocation=args.allocation,
        vary=vary, altitude_bounds_km=bounds or ALTITUDE_BOUNDS_KM,
        objective=check_objective(args.objective),
        objectives=parse_objectives(args.objectives) if args.objectives else (),
        total_bounds=args.satellites,
        protocol="paper" if args.paper else "default",
        budget_unit=args.budget_unit,
    )
    config.space(scenario)  # validate D, min_sats, allocation before any work
    _check_stations(scenario)
    executor = _executor(args)
    _compile_notice()
    config = dataclasses.replace(config, batch_size=_batch_size(args, executor))
    try:
        with _open_store(args.store) as store:
            summary = optimize(scenario, config, store, run=args.run, executor=executor,
                               progress=_progress_bar(f"{args.method} D={args.orbits}"))
    finally:
        executor.close()
    _print_summary(summary, args.json)
    return 0


def _cmd_baseline(args) -> int:
    from qsatnet.figures import check_objective
    from qsatnet.runs.driver import baseline, check_baseline
    from qsatnet.search.baselines import DEFAULT_STEP_DEG

    scenario = scenario_from_args(args)
    check_baseline(args.kind, args.orbits)  # before the store is opened
    check_objective(args.objective)
    if args.kind == "equispaced" and args.orbits is None:
        raise QsatnetError("baseline equispaced needs --orbits D, e.g. --orbits 3")
    if args.kind == "equispaced" and not 1 <= args.orbits <= scenario.n_satellites:
        raise QsatnetError(
            f"--orbits {args.orbits} is outside [1, {scenario.n_satellites}] (one plane at least, "
            "at most one per satellite); give e.g. --orbits 3"
        )
    if args.paper and args.step_deg not in (None, 1.0) and args.kind == "brute-force":
        raise QsatnetError(
            f"--paper sweeps brute force in the published 1 deg steps, not --step-deg "
            f"{args.step_deg:g}; drop one of them")
    if args.step_deg is None:
        args.step_deg = DEFAULT_STEP_DEG.get(args.kind, 1.0)
    if not MIN_STEP_DEG <= args.step_deg <= 180.0:
        raise QsatnetError(
            f"--step-deg {args.step_deg!r} is outside [{MIN_STEP_DEG}, 180]; the {args.kind} "
            "sweep takes 180 / step simulations per pattern (1 deg is the published brute-force "
            "grid, 5 deg the walker default)"
        )
    _check_stations(scenario)
    executor = _executor(args)
    _compile_notice()
    try:
        with _open_store(args.store) as store:
            summary = baseline(scenario, args.kind, store, n_planes=args.orbits,
                               step_deg=args.step_deg, run=args.run, executor=executor,
                               objective=args.objective,
                               protocol="paper" if args.paper else "default",
                               progress=_progress_bar(args.kind))
    finally:
        executor.close()
    if args.json:
        labels = [t["label"] for t in summary.trials
                  if t["rate_epr_per_s"] == summary.best_rate_epr_per_s]
        best = {"label": labels[0] if labels else None,
                "rate_epr_per_s": summary.best_rate_epr_per_s,
                "inclinations_deg": summary.best_inclinations_deg, "counts": summary.best_counts,
                "raan_deg": summary.best_raan_deg, "altitude_km": summary.best_altitude_km,
                "phase_deg": summary.best_phase_deg}
        print(json.dumps({"best": best, "trials": summary.trials, "run": summary.run,
                          "objective": summary.objective, "best_value": summary.best_value,
                          "protocol": summary.protocol, "wall_s": summary.wall_s}))
    else:
        for t in summary.trials if len(summary.trials) <= 10 else []:
            print(f"  {t['label']:>10}: {t['rate_epr_per_s']:.6g} EPR/s  "
                  f"inclinations {t['inclinations_deg']} counts {t['counts']}")
        if args.kind == "walker" and summary.trials:
            top = sorted(summary.trials, key=lambda t: -t["rate_epr_per_s"])[:5]
            print("  best patterns " + ", ".join(
                f"{t['label']} ({t['rate_epr_per_s']:.4g})" for t in top))
        _print_summary(summary, False)
    return 0


def _print_summary(summary, as_json: bool) -> None:
    if as_json:
        data = summary.to_json()
        data.pop("trials")
        print(json.dumps(data))
        return
    incs = ", ".join(f"{i:.2f}" for i in summary.best_inclinations_deg)
    rate = "none" if summary.best_rate_epr_per_s is None else f"{summary.best_rate_epr_per_s:.6g}"
    elements = ""
    if any(summary.best_raan_deg) or any(summary.best_phase_deg) or (
            len(set(summary.best_altitude_km)) > 1):
        elements = (
            f"  RAAN          [{', '.join(f'{v:.2f}' for v in summary.best_raan_deg)}] deg\n"
            f"  altitude      [{', '.join(f'{v:.1f}' for v in summary.best_altitude_km)}] km\n"
            f"  phase         [{', '.join(f'{v:.2f}' for v in summary.best_phase_deg)}] deg\n"
        )
    objective = ""
    if summary.objective != "rate":
        value = "none" if summary.best_value is None else f"{summary.best_value:.6g}"
        objective = f"  objective     {summary.objective}: best {value}\n"
    if summary.front is not None:
        objective = _front_text(summary)
    print(
        f"run {summary.run}: {summary.method}, D = {summary.orbits}\n"
        + objective +
        f"  best rate     {rate} EPR pairs/s\n"
        f"  inclinations  [{incs}] deg, counts {summary.best_counts}\n"
        + elements +
        f"  sky           {summary.sky}, epoch {summary.epoch}"
        f"{_epochs_text(summary.rates_by_epoch)}\n"
        f"  iterations    {summary.iterations} ({summary.infeasible} infeasible), "
        f"simulator calls {summary.simulator_calls}, best first at iteration "
        f"{summary.first_iteration_of_best}\n"
        f"  wall time     {summary.wall_s:.1f} s"
    )


def _front_text(summary) -> str:
    """The front of a multi-objective run, one line per point, sorted by its first figure."""
    names = [o.split(":")[0] for o in summary.objectives]
    points = sorted(summary.front, key=lambda p: p["objectives"][names[0]])
    lines = [f"  front         {len(points)} designs over {', '.join(summary.objectives)}\n"]
    for p in points:
        values = ", ".join(f"{n} {p['objectives'][n]:.5g}" for n in names)
        planes = "; ".join(f"{i:.1f} x {c}" for i, c in zip(p["inclinations_deg"], p["counts"])
                           if c)
        lines.append(f"    {values}  [{planes}] (iteration {p['iteration']})\n")
    return "".join(lines)


def _epochs_text(rates: list[float] | None) -> str:
    """The best design's rate per epoch, where it averages several."""
    if not rates or len(rates) < 2:
        return ""
    return " (rates by epoch " + ", ".join(f"{r:.4g}" for r in rates) + ")"


def _cmd_runs(args) -> int:
    from qsatnet.runs.driver import summarize

    if (args.export or args.csv) and not args.run:
        flag = "--export" if args.export else "--csv"
        raise QsatnetError(
            f"{flag} needs the run to write: add --run NAME (the names are listed by "
            f"'qsatnet runs --store {args.store}')"
        )
    with _open_store(args.store, create=False) as store:
        if args.run:
            return _one_run(store, args)
        infos = store.runs()
        if args.json:
            print(json.dumps([summarize(store, i.name).to_json() | {"status": store.status_now(i),
                              "budget": i.budget, "stations": i.stations, "seed": i.seed}
                              for i in infos]))
            return 0
        print(f"{'run':<40} {'method':<12} {'D':>2} {'stations':<12} {'seed':>4} "
              f"{'progress':>11} {'best EPR/s':>12}  objective (best)")
        for i in infos:
            s = summarize(store, i.name)
            best = "-" if s.best_rate_epr_per_s is None else f"{s.best_rate_epr_per_s:.5g}"
            value = "" if s.best_value is None or s.objective == "rate" else f" ({s.best_value:.5g})"
            objective = f"{s.objective}{value}"
            if s.objectives:
                objective = f"front of {','.join(s.objectives)} ({len(s.front)} designs)"
            print(f"{i.name:<40} {i.method:<12} {i.orbits:>2} {i.stations:<12} {i.seed:>4} "
                  f"{s.iterations:>5}/{i.budget:<5} {best:>12}  {objective}")
    return 0


def _one_run(store, args) -> int:
    """``runs --run NAME``: the run's summary, and its exports (--export TOML, --csv FILE)."""
    from qsatnet.runs.driver import summarize
    from qsatnet.runs.history import export_design, iterations_csv, load_iterations

    summary = summarize(store, args.run)
    written = {}
    if args.export:
        text, warning = export_design(store, args.run)
        if Path(args.export).suffix.lower() == ".toml":
            _write_text(args.export, text)
        else:
            import tomllib

            from qsatnet.export import write_design
            from qsatnet.scenario import Scenario

            write_design(Scenario.from_dict(tomllib.loads(text)), args.export)
        written["design"] = args.export
        if warning:
            print(f"qsatnet: warning: {warning}", file=sys.stderr)
    if args.csv:
        _write_text(args.csv, iterations_csv(load_iterations(store, args.run)))
        written["iterations"] = args.csv
    if args.json:
        data = summary.to_json() | {"written": written}
        data.pop("trials")
        print(json.dumps(data))
        return 0
    _print_summary(summary, False)
    if summary.best_rate_epr_per_s is not None:
        print(f"  best rate (exact) {summary.best_rate_epr_per_s!r} EPR pairs/s")
    if "design" in written:
        how = ("--config" if Path(args.export).suffix.lower() == ".toml"
               else "--tle" if Path(args.export).suffix.lower() == ".tle" else "--omm")
        print(f"  wrote design  {args.export} (qsatnet simulate {how} {args.export})")
    if "iterations" in written:
        print(f"  wrote CSV     {args.csv} ({summary.iterations} iterations)")
    return 0


def _write_text(path: str, text: str) -> None:
    try:
        Path(path).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise QsatnetError(
            f"cannot write '{path}' ({exc.strerror}); give a writable path"
        ) from None


def _csv(flag: str, text: str | None, kind=str, example: str = "") -> tuple | None:
    """The values of a comma list flag, or None if the flag is absent; an empty list is an error."""
    if text is None:
        return None
    try:
        values = tuple(kind(v.strip()) for v in text.split(",") if v.strip())
    except ValueError:
        raise QsatnetError(
            f"{flag} {shorten(text)} is not a comma list of {kind.__name__} values, "
            f"e.g. {flag} {example}"
        ) from None
    if not values:
        raise QsatnetError(f"{flag} {shorten(text)} lists nothing; give e.g. {flag} {example}")
    return values


def _cmd_study(args) -> int:
    from qsatnet.report import write_report
    from qsatnet.study import PAPER_METHODS, StudyConfig, run_study

    changes = {
        "stations": _csv("--stations", args.stations, example="population,random-land"),
        "orbits": _csv("--orbits", args.orbits, int, example="1,2,3,5"),
        "methods": _csv("--methods", args.methods, example="bo-lcb,ga"),
        "seeds": args.seeds,
        "budget": args.budget,
    }
    for value in changes["stations"] or ():
        _check_text("--stations", value)
    for value in changes["orbits"] or ():
        if not 1 <= value <= 1000:
            raise QsatnetError(f"--orbits value {value} is outside [1, 1000]; give e.g. 1,2,3,5")
    overrides = sky_changes(args)
    if overrides:
        from qsatnet.scenario import Scenario

        Scenario().replace(**overrides)  # refuse a bad value before anything starts
        changes["scenario_overrides"] = overrides
    executor = _executor(args)
    changes["batch_size"] = _batch_size(args, executor)
    if args.paper:
        changes["protocol"] = "paper"
        if changes["methods"] is None:
            changes["methods"] = PAPER_METHODS
    if args.quick:
        config = StudyConfig.quick(**changes)
    else:
        config = StudyConfig(**{k: v for k, v in changes.items() if v is not None})
    bar = _progress_bar("study")
    _compile_notice()
    try:
        summaries = run_study(args.out, config, executor=executor,
                              progress=lambda done, total, label: bar(done, total, None),
                              concurrent_cells=executor.workers)
    finally:
        executor.close()
    files = write_report(args.out)
    print(f"study: {len(summaries)} cells in {Path(args.out) / 'runs.sqlite'}")
    print(f"report: {files.index_html} ({len(files.paths)} files)")
    return 0


def _cmd_report(args) -> int:
    from qsatnet.report import write_report

    files = write_report(args.dir)
    print(f"report: {files.index_html} ({len(files.paths)} files)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from qsatnet import __version__

    parser = _Parser(prog="qsatnet", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"qsatnet {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("simulate", help="simulate one day and print the EPR rate")
    _add_scenario_flags(p)
    p.add_argument("--omm", metavar="FILE", help="fly the satellites of a CCSDS OMM file (.csv or "
                   ".xml), propagated with SGP4, instead of the orbits")
    p.add_argument("--tle", metavar="FILE", help="fly the satellites of a TLE file (.tle, .txt)")
    p.add_argument("--trace", metavar="FILE.csv",
                   help="write every scheduled link (time, satellite, stations, eta, P_d, rate, "
                        "fidelity)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("export", help="write a design to TOML, TLE or OMM (.csv, .xml)")
    _add_scenario_flags(p)
    p.add_argument("--out", required=True, metavar="FILE",
                   help="the file; its suffix picks the format: .toml, .tle, .csv or .xml")
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("stations", help="print a station set as name,lat_deg,lon_deg")
    p.add_argument("set", metavar="SET", help="population, random-land or FILE.csv")
    p.add_argument("--station-seed", type=_whole(0, MAX_SEED, "give a seed >= 0"), default=0,
                   metavar="N")
    p.set_defaults(func=_cmd_stations)

    p = sub.add_parser("optimize", help="search constellations with an optimiser (resumable)")
    p.add_argument("--method", required=True, metavar="NAME",
                   help="bo-lcb, bo-ei, ga or random; nsga2 or parego for a front (--objectives)")
    p.add_argument("--orbits", type=_ORBITS, required=True, metavar="D", help="number of planes")
    p.add_argument("--budget", type=_BUDGET, default=1200, help="optimiser iterations (1200)")
    p.add_argument("--seed", type=_whole(0, MAX_SEED, "give a seed >= 0"), default=0)
    _add_run_flags(p)
    p.add_argument("--allocation", default="penalty", help="penalty (published) or largest-remainder")
    p.add_argument("--min-sats", type=_whole(0, MAX_SATELLITES, "give a count >= 0"), default=0,
                   metavar="N", help="least satellites per plane")
    p.add_argument("--vary", metavar="LIST",
                   help="elements to search besides inclination and allocation: raan, altitude, "
                        "phase (comma-separated)")
    p.add_argument("--objective", metavar="NAME", default="rate", help=_OBJECTIVE_HELP)
    p.add_argument("--objectives", metavar="LIST",
                   help="a Pareto front of two or three figures (with --method nsga2 or "
                        "parego), e.g. rate,jain; NAME:min or NAME:max sets the sense")
    p.add_argument("--paper", action="store_true", help=_PAPER_HELP)
    p.add_argument("--budget-unit", default="iterations", metavar="UNIT",
                   help="what --budget counts: iterations (default; penalised and cached points "
                        "included) or calls (simulator calls only)")
    p.add_argument("--satellites", metavar="MIN:MAX",
                   help="free the total number of satellites within MIN:MAX (a front may "
                        "minimise satellites)")
    p.add_argument("--json", action="store_true")
    _add_scenario_flags(p)
    p.set_defaults(func=_cmd_optimize)

    p = sub.add_parser("baseline",
                       help="equispaced, brute-force, walker or reference baseline (resumable)")
    p.add_argument("kind", choices=("equispaced", "brute-force", "walker", "reference"))
    p.add_argument("--orbits", type=_ORBITS, metavar="D",
                   help="planes (equispaced); brute-force, walker and reference have their own")
    p.add_argument("--step-deg", type=_real, default=None,
                   help="inclination step (brute-force 1, walker 5)")
    p.add_argument("--objective", metavar="NAME", default="rate", help=_OBJECTIVE_HELP)
    p.add_argument("--paper", action="store_true",
                   help="the published baselines (brute force in 1 deg steps; every equispaced "
                        "reading)")
    _add_run_flags(p)
    p.add_argument("--json", action="store_true")
    _add_scenario_flags(p)
    p.set_defaults(func=_cmd_baseline)

    p = sub.add_parser("study", help="the whole evaluation grid, then the report (resumable)")
    p.add_argument("--out", default="study", metavar="DIR", help="study folder (study)")
    p.add_argument("--stations", metavar="LIST", help="station sets (population,random-land)")
    p.add_argument("--orbits", metavar="LIST", help="values of D (1,2,3,5)")
    p.add_argument("--methods", metavar="LIST", help="optimisers (bo-lcb,bo-ei,ga,random)")
    p.add_argument("--seeds", type=_whole(1, MAX_STUDY_SEEDS, "give a count >= 1"), metavar="N",
                   help="seeds per cell (1)")
    p.add_argument("--budget", type=_BUDGET, metavar="N", help="iterations per cell (1200)")
    p.add_argument("--workers", type=_WORKERS, metavar="N", help=_WORKERS_HELP)
    p.add_argument("--dask", metavar="ADDRESS", help="Dask scheduler address, or local:N")
    p.add_argument("--quick", action="store_true", help="small preset: budget 60, one seed")
    p.add_argument("--paper", action="store_true", help=_PAPER_HELP +
                   "; methods bo-lcb,bo-ei,ga unless --methods says otherwise")
    _add_sky_flags(p.add_argument_group("sky"))
    p.set_defaults(func=_cmd_study)

    p = sub.add_parser("report", help="draw the figures, maps and tables of a study folder")
    p.add_argument("dir", metavar="DIR")
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser("runs", help="list the runs of a store, or show and export one (--run)")
    p.add_argument("--store", default="runs.sqlite", metavar="FILE")
    p.add_argument("--run", metavar="NAME", help="show this run only")
    p.add_argument("--export", metavar="FILE",
                   help="write the run's scenario flying its best design (needs --run); the "
                        "suffix picks the format: .toml, .tle, .csv or .xml (OMM)")
    p.add_argument("--csv", metavar="FILE", help="write every iteration of the run (needs --run)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_runs)
    return parser


# Lower bounds of D and budget are the library's (DesignSpace, OptimizeConfig, StudyConfig).
_ORBITS = _whole(None, MAX_SATELLITES, "give a number of planes >= 1")
_PAPER_HELP = ("the published protocol (SPEC.md s.8): the GA and BO variants 'paper' (the GA "
               "of the paper's Algorithm 1, a BO that fits the penalty value)")
_OBJECTIVE_HELP = ("the figure to maximise: rate (default, the published metric), goodput, "
                   "pair-floor, alpha-1, alpha-2, max-min, jain, served-share or key")
_BUDGET = _whole(None, MAX_BUDGET, "give a number of iterations >= 1")
_WORKERS = _whole(1, MAX_WORKERS, "give a number of worker processes >= 1")
_WORKERS_HELP = (
    "worker processes, and points per optimiser step (1); random search gives the same run for "
    "any N, and so does ga (a step stops at the end of a generation); bo-lcb and bo-ei "
    "propose N points per step, so their run differs by design"
)

# Flags whose value is a path or a name that ends up in a store, a report or on the terminal.
_TEXT_FLAGS = {"config": "--config", "store": "--store", "out": "--out", "dir": "DIR",
               "run": "--run", "set": "SET"}


def _check_text(flag: str, value: str) -> None:
    from qsatnet.scenario import check_text

    check_text(flag, value, "use a name of printable UTF-8 characters")


def _add_run_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--store", default="runs.sqlite", metavar="FILE", help="run store (runs.sqlite)")
    p.add_argument("--run", metavar="NAME", help="run name (default: from method, D, stations, seed)")
    p.add_argument("--workers", type=_WORKERS, metavar="N", help=_WORKERS_HELP)
    p.add_argument("--dask", metavar="ADDRESS",
                   help="run evaluations on a Dask cluster: tcp://host:8786, or local:N")


class _Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP, stopping a command as Ctrl-C does."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _stop(signum, frame):
    import signal

    # One stop is enough: a repeated signal must not interrupt the cleanup it started.
    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    raise _Stopped(signum)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (130 after Ctrl-C, 128 + N after signal N)."""
    import signal
    import threading

    caught = {}
    if threading.current_thread() is threading.main_thread():
        for name in ("SIGTERM", "SIGHUP"):
            if hasattr(signal, name):
                caught[name] = signal.signal(getattr(signal, name), _stop)
    try:
        args = build_parser().parse_args(argv)
        for attr, flag in _TEXT_FLAGS.items():
            if getattr(args, attr, None) is not None:
                _check_text(flag, getattr(args, attr))
        if isinstance(getattr(args, "stations", None), str) and args.command != "study":
            _check_text("--stations", args.stations)
        return args.func(args)
    except QsatnetError as exc:
        print(f"qsatnet: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print("qsatnet: interrupted; everything finished so far is stored, re-run the same "
              "command to resume", file=sys.stderr)
        return 128 + exc.signum if isinstance(exc, _Stopped) else 130
    finally:
        for name, handler in caught.items():
            if handler is not None:
                signal.signal(getattr(signal, name), handler)


def entry() -> None:
    """Console-script entry point."""
    try:
        code = main()
        sys.stdout.flush()
    except BrokenPipeError:
        # The reader went away (`qsatnet runs | head -1`): stop quietly as Unix tools do, with
        # the status a shell reports for a tool ended by SIGPIPE (128 + 13). Point stdout at
        # /dev/null so that the interpreter's final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 141
    sys.exit(code)
