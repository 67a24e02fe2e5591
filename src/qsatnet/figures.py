"""The figures of a simulated day beyond the pair rate (SPEC.md s.12).

Every simulated day carries the whole vector, so that any figure can be optimised, or several
at once, without simulating again:

- ``goodput_epr_per_s``: the day-average rate of the scheduled links whose fidelity is at least
  the scenario's floor F* (``fidelity_floor``; presets in
  :data:`qsatnet.scenario.FLOOR_PRESETS`).
- ``pair_floor_rate_epr_per_s``: the summed day-average rate of the station pairs whose
  rate-weighted day fidelity is at least F* (fidelity is linear in the state, so the pooled
  state of a pair's day has exactly that fidelity).
- Fairness over the demand set P (:func:`demand_set`), with weights w_p and the day-average pair
  rates r_p (0 for a pair never served), eps = 1 pair/s: ``alpha_1`` = sum w_p log(r_p + eps),
  ``alpha_2`` = -sum w_p / (r_p + eps) (the alpha-fair utility sum w (r + eps)^(1 - alpha) /
  (1 - alpha) at alpha = 1 and 2), ``max_min_epr_per_s`` = min_p r_p, ``jain`` =
  (sum r_p)^2 / (|P| sum r_p^2) (0 when nothing in P is served), ``served_share`` = the share
  of P with r_p >= ``served_min_rate_epr_per_s``.
- ``key_rate_bps``: the BBM92 secret-key rate summed over the pairs (:mod:`qsatnet.key`).

With several epochs each figure is the mean of the days' figures, as the rate is.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qsatnet import constants as C
from qsatnet import key as keys
from qsatnet.errors import QsatnetError, shorten
from qsatnet.scenario import DEMAND_WEIGHTS, DEMANDS, Scenario
from qsatnet.stations import Stations, city_populations

# The eps of the alpha-fair utilities, pairs/s (SPEC.md s.12).
FAIRNESS_EPS = 1.0

# The figures of every evaluation, by the key the JSON of ``simulate`` and the store use.
FIGURE_KEYS = (
    "rate_epr_per_s",
    "goodput_epr_per_s",
    "pair_floor_rate_epr_per_s",
    "alpha_1",
    "alpha_2",
    "max_min_epr_per_s",
    "jain",
    "served_share",
    "key_rate_bps",
    "mean_fidelity",
    "coverage",
    "satellites",
    "demand_pairs",
)

# Objective names (``--objective``, ``--objectives``) -> figure key and whether larger is better.
OBJECTIVES = {
    "rate": ("rate_epr_per_s", True),
    "goodput": ("goodput_epr_per_s", True),
    "pair-floor": ("pair_floor_rate_epr_per_s", True),
    "alpha-1": ("alpha_1", True),
    "alpha-2": ("alpha_2", True),
    "max-min": ("max_min_epr_per_s", True),
    "jain": ("jain", True),
    "served-share": ("served_share", True),
    "key": ("key_rate_bps", True),
}
# What a front may also trade against (``--objectives``), besides the objectives.
FRONT_FIGURES = {
    **OBJECTIVES,
    "mean-fidelity": ("mean_fidelity", True),
    "coverage": ("coverage", True),
    "satellites": ("satellites", False),
}


def check_objective(name: str) -> str:
    """``name`` if it is one of :data:`OBJECTIVES`; a one-line error otherwise."""
    if name not in OBJECTIVES:
        raise QsatnetError(
            f"unknown objective {shorten(name)}; use one of {', '.join(OBJECTIVES)}"
        )
    return name


def parse_objectives(text: str) -> tuple[tuple[str, bool], ...]:
    """``--objectives``: two or three comma-separated figures of :data:`FRONT_FIGURES`, each
    optionally suffixed ``:max`` or ``:min``; returns ``((name, maximise), ...)``."""
    out = []
    for item in str(text).split(","):
        name, _, sense = item.strip().partition(":")
        if name not in FRONT_FIGURES:
            raise QsatnetError(
                f"unknown objective {shorten(name)} in --objectives {shorten(text)}; use "
                f"{', '.join(FRONT_FIGURES)}"
            )
        if sense not in ("", "max", "min"):
            raise QsatnetError(
                f"--objectives {shorten(text)}: {shorten(item)} has sense {shorten(sense)}; "
                "write NAME, NAME:max or NAME:min"
            )
        out.append((name, FRONT_FIGURES[name][1] if not sense else sense == "max"))
    if not 2 <= len(out) <= 3:
        raise QsatnetError(
            f"--objectives {shorten(text)} names {len(out)} figure(s); a front needs two or "
            "three, e.g. rate,jain"
        )
    if len({n for n, _ in out}) != len(out):
        raise QsatnetError(f"--objectives {shorten(text)} names a figure twice")
    return tuple(out)


def servable_angle_rad(altitude_km: float, min_elevation_deg: float) -> float:
    """lambda_max: the Earth-central angle from a sub-satellite point to the edge of its
    footprint at the minimum elevation, arccos(R_E cos E_min / (R_E + h)) - E_min."""
    e = math.radians(min_elevation_deg)
    return math.acos(C.EARTH_RADIUS_KM * math.cos(e) / (C.EARTH_RADIUS_KM + altitude_km)) - e


@dataclass(frozen=True)
class Demand:
    """The station pairs the fairness figures are taken over.

    Attributes:
        a, b: ``(|P|,)`` station indices, a < b, sorted by (a, b).
        weight: ``(|P|,)`` the weights w_p.
        kind: what the set is (``servable``, ``all`` or the CSV path).
    """

    a: np.ndarray
    b: np.ndarray
    weight: np.ndarray
    kind: str

    @property
    def size(self) -> int:
        return int(self.a.shape[0])


def demand_set(scenario: Scenario, stations: Stations) -> Demand:
    """The demand set of a scenario over a station set (SPEC.md s.12).

    ``servable``: the pairs whose great-circle distance is at most 2 R_E lambda_max at the
    scenario's ``altitude_km`` (1,068 of the 4,950 pairs of the 100 populous cities at 550 km).
    It is fixed by the scenario, not by a design's own altitudes, so that every design of a
    search is scored over the same set. ``all``: every pair. Otherwise the path of a CSV file
    with columns ``station_a`` and ``station_b`` (station names) and any weight columns.

    Weights (``demand_weights``): ``uniform`` (1), ``population`` (the product of the two
    cities' populations, scaled to mean 1), or the name of a column of the demand CSV.

    Raises:
        QsatnetError: a CSV that cannot be read, names an unknown station or lacks the weight
            column; ``population`` weights over stations that are not populous cities.
    """
    key = (scenario.demand, scenario.demand_weights, scenario.altitude_km,
           scenario.min_elevation_deg, tuple(stations.names), stations.lat_deg.tobytes(),
           stations.lon_deg.tobytes())
    found = _DEMANDS.get(key)
    if found is None:
        found = _build_demand(scenario.demand, scenario.demand_weights, scenario.altitude_km,
                              scenario.min_elevation_deg, stations)
        if len(_DEMANDS) >= 16:
            _DEMANDS.pop(next(iter(_DEMANDS)))
        _DEMANDS[key] = found
    return found


# Demand sets built in this process, by what they depend on (a search scores every design
# over one set).
_DEMANDS: dict[tuple, Demand] = {}


def _build_demand(demand, weights, altitude_km, min_elevation_deg, stations) -> Demand:
    n = len(stations)
    columns: dict[str, np.ndarray] = {}
    if demand in DEMANDS:
        a, b = np.triu_indices(n, 1)
        if demand == "servable":
            lat, lon = np.radians(stations.lat_deg), np.radians(stations.lon_deg)
            cos_d = (np.sin(lat[a]) * np.sin(lat[b])
                     + np.cos(lat[a]) * np.cos(lat[b]) * np.cos(lon[a] - lon[b]))
            angle = np.arccos(np.clip(cos_d, -1.0, 1.0))
            keep = angle <= 2.0 * servable_angle_rad(altitude_km, min_elevation_deg)
            a, b = a[keep], b[keep]
    else:
        a, b, columns = _read_demand_csv(demand, stations)
    a, b = a.astype(np.int32), b.astype(np.int32)
    if weights == "uniform":
        w = np.ones(a.shape[0])
    elif weights == "population":
        people = city_populations()
        missing = [name for name in stations.names if name not in people]
        if missing:
            raise QsatnetError(
                f"population weights need the populous cities; station {shorten(missing[0])} "
                "is not one; use --demand-weights uniform or a column of a demand CSV"
            )
        pop = np.array([people[name] for name in stations.names], dtype=np.float64)
        w = pop[a] * pop[b]
        w = w / w.mean() if w.size else w
    elif weights in columns:
        w = columns[weights]
    else:
        where = (f"the demand CSV {shorten(demand)} has no column {shorten(weights)}"
                 if demand not in DEMANDS else
                 f"demand weights {shorten(weights)} are neither {' nor '.join(DEMAND_WEIGHTS)}")
        raise QsatnetError(f"{where}; give {', '.join(DEMAND_WEIGHTS)} or a weight column "
                           "of a demand CSV")
    return Demand(a, b, np.ascontiguousarray(w, dtype=np.float64), demand)


def _demand_text(path: str) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise QsatnetError(
            f"demand {shorten(path)}: no such file; give servable, all or a CSV of pairs"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise QsatnetError(f"demand {shorten(path)} cannot be read: {exc}") from None


def demand_digest(path: str) -> str:
    """SHA-256 of a demand CSV's text: a run's configuration holds it, so that a run resumes
    only on the pairs and weights it began with, whatever the file's path."""
    return hashlib.sha256(_demand_text(path).encode("utf-8")).hexdigest()


def _read_demand_csv(path: str, stations: Stations):
    """(a, b, weight columns) of a demand CSV: one row per pair, ``station_a,station_b`` plus
    any numeric weight columns."""
    text = _demand_text(path)
    reader = csv.DictReader(io.StringIO(text))
    header = reader.fieldnames or []
    if "station_a" not in header or "station_b" not in header:
        raise QsatnetError(
            f"demand {shorten(path)}: the header needs columns station_a and station_b "
            f"(it has {shorten(','.join(header))})"
        )
    index = {name: i for i, name in enumerate(stations.names)}
    weight_names = [h for h in header if h not in ("station_a", "station_b")]
    seen: dict[tuple[int, int], int] = {}
    values: dict[str, list[float]] = {h: [] for h in weight_names}
    for line, row in enumerate(reader, start=2):
        ends = []
        for col in ("station_a", "station_b"):
            name = (row.get(col) or "").strip()
            if name not in index:
                raise QsatnetError(
                    f"demand {shorten(path)} line {line}: unknown station {shorten(name)}; "
                    "name stations of the scenario's station set"
                )
            ends.append(index[name])
        a, b = min(ends), max(ends)
        if a == b:
            raise QsatnetError(
                f"demand {shorten(path)} line {line}: a pair needs two different stations"
            )
        if (a, b) in seen:
            raise QsatnetError(
                f"demand {shorten(path)} line {line}: pair {stations.names[a]}-"
                f"{stations.names[b]} is listed twice (first on line {seen[(a, b)]})"
            )
        seen[(a, b)] = line
        for h in weight_names:
            try:
                v = float(row.get(h) or "")
            except ValueError:
                v = math.nan
            if not (math.isfinite(v) and v >= 0.0):
                raise QsatnetError(
                    f"demand {shorten(path)} line {line}: weight {h} = "
                    f"{shorten(row.get(h))} must be a number >= 0"
                )
            values[h].append(v)
    if not seen:
        raise QsatnetError(f"demand {shorten(path)} lists no pair; give at least one row")
    order = sorted(seen)
    rank = {p: i for i, p in enumerate(seen)}
    a = np.array([p[0] for p in order], dtype=np.int64)
    b = np.array([p[1] for p in order], dtype=np.int64)
    columns = {h: np.array([values[h][rank[p]] for p in order]) for h in weight_names}
    return a, b, columns


def fairness(demand: Demand, n_stations: int, pair_key: np.ndarray, pair_rate: np.ndarray,
             served_min_rate: float) -> dict[str, float]:
    """The fairness figures of one day over the demand set.

    Args:
        demand: the demand set.
        n_stations: stations of the set (pair keys are a * n_stations + b).
        pair_key: ``(n,)`` sorted keys of the pairs served that day.
        pair_rate: ``(n,)`` their day-average rates, pairs/s.
        served_min_rate: r_min of ``served_share``.
    """
    r = _rates_over(demand, n_stations, pair_key, pair_rate)
    w = demand.weight
    if demand.size == 0:
        return {"alpha_1": 0.0, "alpha_2": 0.0, "max_min_epr_per_s": 0.0, "jain": 0.0,
                "served_share": 0.0}
    square = float(np.sum(r * r))
    return {
        "alpha_1": float(np.sum(w * np.log(r + FAIRNESS_EPS))),
        "alpha_2": float(-np.sum(w / (r + FAIRNESS_EPS))),
        "max_min_epr_per_s": float(r.min()),
        "jain": float(np.sum(r) ** 2 / (demand.size * square)) if square > 0.0 else 0.0,
        "served_share": float(np.mean(r >= served_min_rate)),
    }


def _rates_over(demand: Demand, n_stations: int, pair_key, pair_rate) -> np.ndarray:
    """r_p of every demand pair (0 where not served)."""
    want = demand.a.astype(np.int64) * n_stations + demand.b
    if pair_key.shape[0] == 0:
        return np.zeros(want.shape[0])
    at = np.minimum(np.searchsorted(pair_key, want), pair_key.shape[0] - 1)
    return np.where(pair_key[at] == want, pair_rate[at], 0.0)


def lower_bound(objective: str, demand: Demand) -> float:
    """A value below every value the objective can take over the demand set (the penalty of
    an infeasible design must rank below every feasible one)."""
    figure = OBJECTIVES[check_objective(objective)][0]
    if figure == "alpha_2":
        return -float(np.sum(demand.weight)) / FAIRNESS_EPS - 1.0
    return -1.0


def day_figures(scenario: Scenario, demand: Demand, n_stations: int, n_samples: int,
                links: dict[str, np.ndarray]) -> dict[str, float]:
    """The figures of one day from its scheduled links.

    Args:
        scenario: the scenario (floor, r_min, key settings, day length).
        demand: its demand set.
        n_stations: stations of the set.
        n_samples: samples of the day.
        links: ``(n,)`` arrays of the day's scheduled links: ``a``, ``b`` (stations),
            ``rate`` (pairs/s), ``fidelity``, ``e_z`` and ``e_x`` (the QBERs of the heralded
            state in the Z and X bases).

    Returns:
        ``goodput_epr_per_s``, ``pair_floor_rate_epr_per_s``, the :func:`fairness` figures and
        ``key_rate_bps``.
    """
    r, fid = links["rate"], links["fidelity"]
    floor = scenario.fidelity_floor
    pair_key = links["a"].astype(np.int64) * n_stations + links["b"]
    uniq, inverse = np.unique(pair_key, return_inverse=True)
    served = np.bincount(inverse, weights=r, minlength=uniq.size)
    pair_rate = served / n_samples
    with np.errstate(invalid="ignore", divide="ignore"):
        pair_fid = np.bincount(inverse, weights=r * fid, minlength=uniq.size) / served
        e_z = np.bincount(inverse, weights=r * links["e_z"], minlength=uniq.size) / served
        e_x = np.bincount(inverse, weights=r * links["e_x"], minlength=uniq.size) / served
    key_rates = keys.pair_key_rates(
        pair_rate, e_z, e_x, block_s=n_samples * scenario.step_s,
        finite_key=scenario.finite_key, eps_sec=scenario.eps_sec, eps_cor=scenario.eps_cor,
    ) if uniq.size else np.zeros(0)
    return {
        "goodput_epr_per_s": float(r[fid >= floor].sum()) / n_samples,
        "pair_floor_rate_epr_per_s": float(pair_rate[pair_fid >= floor].sum()),
        **fairness(demand, n_stations, uniq, pair_rate, scenario.served_min_rate_epr_per_s),
        "key_rate_bps": float(np.sum(key_rates)),
    }
