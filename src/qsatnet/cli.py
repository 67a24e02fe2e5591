"""Command line: each subcommand parses, calls one library function and prints.

Bad input raises :class:`qsatnet.errors.QsatnetError`; :func:`main` turns it into one line on
stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys

from qsatnet.errors import QsatnetError


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2) instead of usage dumps."""

    def error(self, message: str):  # noqa: D401 - argparse hook
        raise QsatnetError(f"{self.prog}: {message}; see '{self.prog} --help'")


def _add_scenario_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scenario")
    g.add_argument("--config", metavar="FILE.toml", help="scenario TOML file; flags override it")
    g.add_argument("--stations", metavar="SET", help="population (default), random-land or FILE.csv")
    g.add_argument("--station-seed", type=int, metavar="N", help="seed of the random-land draw (0)")
    g.add_argument(
        "--orbit", action="append", metavar="INC_DEG:COUNT[:RAAN_DEG]",
        help="an orbital plane; repeat for several (default: 30,60,90,120,150 deg x 20)",
    )
    g.add_argument("--altitude-km", type=float, metavar="KM", help="orbit altitude (550)")
    g.add_argument("--duration-h", type=float, metavar="H", help="simulated time (24)")
    g.add_argument("--step-s", type=float, metavar="S", help="sample spacing (30)")
    g.add_argument("--min-elevation-deg", type=float, metavar="DEG", help="visibility threshold (20)")
    g.add_argument(
        "--scheduler", metavar="NAME",
        help="greedy-backoff (default), global-greedy or exact",
    )


def scenario_from_args(args: argparse.Namespace):
    """The :class:`qsatnet.Scenario` described by ``--config`` and the scenario flags."""
    from qsatnet.scenario import OrbitPlane, Scenario

    base = Scenario.from_toml(args.config) if args.config else Scenario()
    changes = {}
    if args.stations is not None:
        changes["stations"] = args.stations
    if args.station_seed is not None:
        changes["station_seed"] = args.station_seed
    if args.orbit:
        changes["orbits"] = tuple(OrbitPlane.parse(o) for o in args.orbit)
    for flag, name in (
        ("altitude_km", "altitude_km"),
        ("step_s", "step_s"),
        ("min_elevation_deg", "min_elevation_deg"),
        ("scheduler", "scheduler"),
    ):
        value = getattr(args, flag)
        if value is not None:
            changes[name] = value
    if args.duration_h is not None:
        changes["duration_s"] = args.duration_h * 3600.0
    return base.replace(**changes) if changes else base


def _cmd_simulate(args) -> int:
    from qsatnet.simulation import simulate

    result = simulate(scenario_from_args(args))
    if args.json:
        print(json.dumps(result.summary()))
    else:
        s = result.summary()
        fid = "n/a" if s["mean_fidelity"] is None else f"{s['mean_fidelity']:.5f}"
        print(
            f"{s['satellites']} satellites, {s['stations']} stations, {s['samples']} samples, "
            f"scheduler {s['scheduler']}\n"
            f"  rate          {s['rate_epr_per_s']:.1f} EPR pairs/s (day average)\n"
            f"  mean fidelity {fid}\n"
            f"  coverage      {100 * s['coverage']:.1f}% of samples\n"
            f"  pairs served  {s['pairs_served']}\n"
            f"  handovers     {s['handovers']}\n"
            f"  wall time     {s['wall_s']:.3f} s"
        )
    return 0


def _cmd_stations(args) -> int:
    from qsatnet.stations import load_stations

    stations = load_stations(args.set, seed=args.station_seed)
    sys.stdout.write(stations.to_csv())
    return 0


def build_parser() -> argparse.ArgumentParser:
    from qsatnet import __version__

    parser = _Parser(prog="qsatnet", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"qsatnet {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("simulate", help="simulate one day and print the EPR rate")
    _add_scenario_flags(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("stations", help="print a station set as name,lat_deg,lon_deg")
    p.add_argument("set", metavar="SET", help="population, random-land or FILE.csv")
    p.add_argument("--station-seed", type=int, default=0, metavar="N")
    p.set_defaults(func=_cmd_stations)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except QsatnetError as exc:
        print(f"qsatnet: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("qsatnet: interrupted; everything finished so far is kept", file=sys.stderr)
        return 130


def entry() -> None:
    """Console-script entry point."""
    sys.exit(main())
