"""Ground-station sets (SPEC section 2).

Three sources give a :class:`Stations` list:

- ``population``: the 100 most populous GeoNames cities (CC-BY 4.0), after merging every city that
  lies within 50 km of a more populous one; shipped as ``data/population_cities.csv``.
- ``random-land``: points uniform on the sphere, kept if on land (Natural Earth 1:110m, public
  domain; ``data/land_110m.geojson``) and not below -60 deg latitude by default.
- a CSV file ``name,lat_deg,lon_deg`` with an optional ``altitude_m`` column.

``data/README.md`` gives the provenance of both data files and the command that regenerates them.
Station positions are geodetic degrees here; the geometry module turns them into vectors.
"""

from __future__ import annotations

import csv
import functools
import io
import json
import math
import os
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np
import shapely
import shapely.geometry

from qsatnet.errors import QsatnetError, shorten
from qsatnet.scenario import MAX_STATIONS

__all__ = [
    "Stations",
    "is_on_land",
    "land_geometry",
    "load_station_csv",
    "load_stations",
    "population_stations",
    "random_land_stations",
]

_POPULATION_CSV = "population_cities.csv"
# Readings of "random points on land" (station set name -> lowest latitude, what is uniform):
# uniform in area without Antarctica (the default), with Antarctica, and uniform in latitude
# and longitude (the naive sampler) over all land.
RANDOM_LAND_READINGS = {
    "random-land": (-60.0, "area"),
    "random-land-antarctica": (-90.0, "area"),
    "random-land-latlon": (-90.0, "latlon"),
}
_LAND_GEOJSON = "land_110m.geojson"
_DEFAULT_COUNT = 100
_DEFAULT_MIN_LAT_DEG = -60.0
# Fixed, so that the first k stations of a seed do not depend on how many are asked for.
_BATCH_SIZE = 4096
# ~4e6 candidate points: enough for any latitude cut that leaves land (84 deg N still has some),
# a bound that turns an impossible request into an error instead of an endless loop.
_MAX_BATCHES = 1000
_CSV_REQUIRED = ("name", "lat_deg", "lon_deg")
_CSV_OPTIONAL = ("altitude_m",)
# Station heights: the shore of the Dead Sea (-430 m) to above the highest observatories (the
# model's atmosphere starts at the station; an altitude of -6371000 m would put it at the centre).
ALTITUDE_RANGE_M = (-500.0, 9000.0)


def _read_only_floats(values: Any) -> np.ndarray:
    array = np.array(values, dtype=np.float64)
    # Shared, cached station lists must not be changed behind a caller's back.
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Stations:
    """An ordered list of ground stations.

    The arrays are float64 copies made read-only, so a :class:`Stations` can be shared and cached.
    Two lists are equal when names, coordinates, altitudes and source are all equal.

    Attributes:
        names: ``(n,)`` unique, non-empty station names.
        lat_deg: ``(n,)`` geodetic latitudes, degrees in [-90, 90].
        lon_deg: ``(n,)`` longitudes, degrees in [-180, 180].
        altitude_m: ``(n,)`` heights above the sphere, metres; zeros when not given.
        source: where the list came from, e.g. ``"population"``, ``"random-land(seed=0)"`` or a
            CSV path.

    Raises:
        QsatnetError: if the arrays differ in length, a coordinate is out of range or not finite,
            or a name is empty or repeated.
    """

    names: tuple[str, ...]
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    altitude_m: np.ndarray | None = None
    source: str = "custom"

    def __post_init__(self) -> None:
        names = tuple(str(name) for name in self.names)
        lat = _read_only_floats(self.lat_deg)
        lon = _read_only_floats(self.lon_deg)
        n = len(names)
        alt = np.zeros(n) if self.altitude_m is None else self.altitude_m
        alt = _read_only_floats(alt)
        for label, array in (("lat_deg", lat), ("lon_deg", lon), ("altitude_m", alt)):
            if array.shape != (n,):
                raise QsatnetError(
                    f"stations: {label} has shape {array.shape} but there are {n} names; "
                    f"give one value per station"
                )
            if not np.all(np.isfinite(array)):
                i = int(np.flatnonzero(~np.isfinite(array))[0])
                raise QsatnetError(
                    f"stations: {label} of {shorten(names[i])} is {array[i]}; give a finite number"
                )
        _check_range(names, lat, "lat_deg", -90.0, 90.0)
        _check_range(names, lon, "lon_deg", -180.0, 180.0)
        _check_range(names, alt, "altitude_m", *ALTITUDE_RANGE_M)
        if n > MAX_STATIONS:
            raise QsatnetError(
                f"stations: {n} stations are above the limit of {MAX_STATIONS}; give fewer stations"
            )
        seen: set[str] = set()
        for name in names:
            if not name.strip():
                raise QsatnetError("stations: a station has an empty name; name every station")
            if name in seen:
                raise QsatnetError(f"stations: name {shorten(name)} is repeated; give unique names")
            seen.add(name)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "lat_deg", lat)
        object.__setattr__(self, "lon_deg", lon)
        object.__setattr__(self, "altitude_m", alt)
        object.__setattr__(self, "source", str(self.source))

    def __len__(self) -> int:
        return len(self.names)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Stations):
            return NotImplemented
        return (
            self.names == other.names
            and self.source == other.source
            and np.array_equal(self.lat_deg, other.lat_deg)
            and np.array_equal(self.lon_deg, other.lon_deg)
            and np.array_equal(self.altitude_m, other.altitude_m)
        )

    def to_csv(self) -> str:
        """The stations as CSV text that :func:`load_station_csv` reads back.

        Columns ``name,lat_deg,lon_deg`` with 6 decimals (~0.1 m), plus ``altitude_m`` (2 decimals)
        only if some altitude is non-zero, so that a round trip loses nothing beyond rounding.

        Returns:
            The CSV text, header first, ``\\n`` line endings.
        """
        with_altitude = bool(np.any(self.altitude_m != 0.0))
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(_CSV_REQUIRED + (_CSV_OPTIONAL if with_altitude else ()))
        for i, name in enumerate(self.names):
            row = [name, f"{self.lat_deg[i]:.6f}", f"{self.lon_deg[i]:.6f}"]
            if with_altitude:
                row.append(f"{self.altitude_m[i]:.2f}")
            writer.writerow(row)
        return out.getvalue()

    def to_records(self) -> list[dict[str, Any]]:
        """The stations as JSON-ready dicts, one per station, in order.

        Returns:
            ``[{"name": str, "lat_deg": float, "lon_deg": float, "altitude_m": float}, ...]``;
            floats are exact (JSON keeps every digit of a Python float). The source is not in the
            records: store it beside them and pass it to :meth:`from_records`.
        """
        return [
            {
                "name": name,
                "lat_deg": float(self.lat_deg[i]),
                "lon_deg": float(self.lon_deg[i]),
                "altitude_m": float(self.altitude_m[i]),
            }
            for i, name in enumerate(self.names)
        ]

    @classmethod
    def from_records(cls, records: list[dict[str, Any]], source: str = "records") -> Stations:
        """Rebuild stations from :meth:`to_records` output.

        Args:
            records: dicts with keys ``name``, ``lat_deg``, ``lon_deg`` and optionally
                ``altitude_m`` (metres, 0 if absent).
            source: the source to record, e.g. the one stored beside the records.

        Returns:
            The stations, in record order.

        Raises:
            QsatnetError: if a record lacks a key or holds a bad value.
        """
        names, lat, lon, alt = [], [], [], []
        for i, record in enumerate(records):
            missing = [key for key in _CSV_REQUIRED if key not in record]
            if missing:
                raise QsatnetError(
                    f"station record {i} lacks {', '.join(missing)}; give name, lat_deg and lon_deg"
                )
            try:
                lat.append(float(record["lat_deg"]))
                lon.append(float(record["lon_deg"]))
                alt.append(float(record.get("altitude_m", 0.0)))
            except (TypeError, ValueError) as exc:
                raise QsatnetError(
                    f"station record {i}: {exc}; give numbers in degrees and metres"
                ) from None
            names.append(record["name"])
        return cls(tuple(names), np.array(lat), np.array(lon), np.array(alt), source=source)


def _check_range(names, values: np.ndarray, label: str, low: float, high: float) -> None:
    bad = np.flatnonzero((values < low) | (values > high))
    if bad.size:
        i = int(bad[0])
        raise QsatnetError(
            f"stations: {label} of {shorten(names[i])} is {values[i]}, outside [{low:g}, {high:g}]"
        )


def _check_count(count: Any, available: int | None = None) -> int:
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)):
        raise QsatnetError(
            f"station count {shorten(count)} is not an integer; give a whole number >= 1"
        )
    upper = MAX_STATIONS if available is None else min(available, MAX_STATIONS)
    if count < 1 or count > upper:
        raise QsatnetError(
            f"station count {shorten(count)} is out of range; give a number in [1, {upper}]"
        )
    return int(count)


def _data_text(filename: str) -> str:
    return resources.files("qsatnet").joinpath("data", filename).read_text(encoding="utf-8")


@functools.cache
def _population_table() -> Stations:
    rows = list(csv.DictReader(io.StringIO(_data_text(_POPULATION_CSV))))
    return Stations(
        names=tuple(row["name"] for row in rows),
        lat_deg=np.array([float(row["lat_deg"]) for row in rows]),
        lon_deg=np.array([float(row["lon_deg"]) for row in rows]),
        source="population",
    )


@functools.cache
def city_populations() -> dict[str, int]:
    """The population of every city of the ``population`` set, by station name (GeoNames)."""
    rows = csv.DictReader(io.StringIO(_data_text(_POPULATION_CSV)))
    return {row["name"]: int(row["population"]) for row in rows}


def population_stations(count: int = _DEFAULT_COUNT) -> Stations:
    """The most populous cities, after merging districts within 50 km of a larger city.

    Data: GeoNames (CC-BY 4.0, attribution required), selected by
    ``scripts/make_station_data.py``; see ``data/README.md``.

    Args:
        count: how many cities, most populous first; 1 to 100.

    Returns:
        ``count`` stations at altitude 0, source ``"population"`` (``"population(count=k)"`` if
        fewer than all).

    Raises:
        QsatnetError: if ``count`` is not in [1, 100].
    """
    table = _population_table()
    count = _check_count(count, len(table))
    if count == len(table):
        return table
    return Stations(
        names=table.names[:count],
        lat_deg=table.lat_deg[:count],
        lon_deg=table.lon_deg[:count],
        source=f"population(count={count})",
    )


@functools.cache
def land_geometry() -> shapely.MultiPolygon:
    """The land of the Earth, Natural Earth 1:110m (public domain), loaded once per process.

    The geometry is prepared (``shapely.prepare``) for fast point queries and is also what maps
    draw as coastlines. Coordinates are (longitude, latitude) in degrees, longitudes in
    [-180, 180]; Antarctica is included.

    Returns:
        A shapely MultiPolygon.
    """
    doc = json.loads(_data_text(_LAND_GEOJSON))
    land = shapely.geometry.shape(doc["features"][0]["geometry"])
    shapely.prepare(land)
    return land


def is_on_land(lat_deg: Any, lon_deg: Any) -> np.ndarray:
    """Whether points lie on land (strictly inside the 1:110m land polygons).

    Args:
        lat_deg: latitudes, degrees, any shape broadcastable with ``lon_deg``.
        lon_deg: longitudes, degrees, any range (wrapped into [-180, 180)).

    Returns:
        Boolean array of the broadcast shape; points on a coastline count as sea.
    """
    lat = np.asarray(lat_deg, dtype=np.float64)
    lon = (np.asarray(lon_deg, dtype=np.float64) + 180.0) % 360.0 - 180.0
    return np.asarray(shapely.contains_xy(land_geometry(), lon, lat), dtype=bool)


def random_land_stations(
    count: int = _DEFAULT_COUNT, seed: int = 0, min_lat_deg: float = _DEFAULT_MIN_LAT_DEG,
    uniform: str = "area",
) -> Stations:
    """Random stations uniform over the land, from a seeded generator.

    Points are drawn uniform on the sphere in batches of 4096 from
    ``numpy.random.default_rng(seed)``: per batch, 4096 values of sin(latitude) uniform in
    [-1, 1) (taken to latitudes by the C library's ``asin``, the same on every CPU), then 4096
    longitudes uniform in [-180, 180). A point is kept if it is on land
    (:func:`is_on_land`) and its latitude is >= ``min_lat_deg``; the first ``count`` kept points,
    in draw order, are the stations. The batch size is fixed, so the first k stations of a seed
    are the same whatever ``count`` is. With ``uniform = "latlon"`` the latitudes themselves are
    uniform in [-90, 90) instead (uniform in latitude and longitude, not in area: the naive
    sampler, which crowds the high latitudes).

    Args:
        count: number of stations, >= 1.
        seed: seed of the generator; the same seed gives the same stations.
        min_lat_deg: lowest latitude kept, degrees; -60 leaves Antarctica out, -90 keeps it.
        uniform: ``"area"`` (default) or ``"latlon"``.

    Returns:
        ``count`` stations named ``land-000``, ``land-001``, ... at altitude 0, source
        ``"random-land(seed=s)"`` (non-default ``count`` and ``min_lat_deg`` are added).

    Raises:
        QsatnetError: if ``count`` < 1, ``min_lat_deg`` is outside [-90, 90], or too little land
            lies above ``min_lat_deg`` to find ``count`` points.
    """
    count = _check_count(count)
    min_lat_deg = float(min_lat_deg)
    if not -90.0 <= min_lat_deg <= 90.0:
        raise QsatnetError(f"min_lat_deg {min_lat_deg} is outside [-90, 90]; give degrees")
    top_lat_deg = land_geometry().bounds[3]
    if min_lat_deg >= top_lat_deg:
        raise QsatnetError(
            f"min_lat_deg {min_lat_deg} leaves no land (the northernmost is at "
            f"{top_lat_deg:.2f} deg); lower it"
        )
    if uniform not in ("area", "latlon"):
        raise QsatnetError(f"uniform {uniform!r} is unknown; use area or latlon")
    rng = np.random.default_rng(seed)
    lat_parts, lon_parts = [], []
    found = 0
    for _ in range(_MAX_BATCHES):
        if uniform == "area":
            # The C library's asin, one value at a time: NumPy's vector arcsin can round
            # differently on CPUs with AVX-512, and a seed must draw the same stations
            # on every machine.
            sin_lat = rng.uniform(-1.0, 1.0, _BATCH_SIZE)
            lat = np.degrees(np.fromiter(map(math.asin, sin_lat), float, _BATCH_SIZE))
        else:
            lat = rng.uniform(-90.0, 90.0, _BATCH_SIZE)
        lon = rng.uniform(-180.0, 180.0, _BATCH_SIZE)
        keep = (lat >= min_lat_deg) & is_on_land(lat, lon)
        lat_parts.append(lat[keep])
        lon_parts.append(lon[keep])
        found += int(keep.sum())
        if found >= count:
            break
    else:
        raise QsatnetError(
            f"only {found} land points at latitude >= {min_lat_deg} deg among "
            f"{_MAX_BATCHES * _BATCH_SIZE} draws; lower min_lat_deg or ask for fewer stations"
        )
    source = f"random-land(seed={seed}" if uniform == "area" else f"random-land-latlon(seed={seed}"
    if count != _DEFAULT_COUNT:
        source += f",count={count}"
    if min_lat_deg != _DEFAULT_MIN_LAT_DEG:
        source += f",min_lat_deg={min_lat_deg:g}"
    return Stations(
        names=tuple(f"land-{i:03d}" for i in range(count)),
        lat_deg=np.concatenate(lat_parts)[:count],
        lon_deg=np.concatenate(lon_parts)[:count],
        source=source + ")",
    )


def load_station_csv(path: str | os.PathLike[str]) -> Stations:
    """Read stations from a CSV file.

    The first line is a header naming the columns, in any order: ``name``, ``lat_deg`` and
    ``lon_deg`` are required, ``altitude_m`` (metres) is optional and 0 when absent. Any other
    column is an error, so that a misspelt ``altitude_m`` cannot be ignored unnoticed. Fields are
    parsed with the csv module (quote names that hold commas); surrounding spaces are stripped.
    Wholly blank lines are skipped; every other line must be a valid station, nothing is dropped.
    The file is read as UTF-8 (a byte-order mark is allowed).

    Args:
        path: the CSV file.

    Returns:
        The stations in file order, with ``source`` the path as given.

    Raises:
        QsatnetError: if the file is missing, unreadable or empty, the header is wrong, there are
            no stations, or a line has the wrong number of fields, a value that is not a finite
            number, a latitude outside [-90, 90], a longitude outside [-180, 180], an empty name or
            a name already used. The message names the file and line, e.g.
            ``stations.csv line 4: lat_deg 'abc' is not a number; give degrees in [-90, 90]``.
    """
    source = os.fspath(path)
    label = shorten(source)[1:-1] if isinstance(source, str) else shorten(source)
    try:
        with open(path, encoding="utf-8-sig", newline="") as f:
            text = f.read()
    except FileNotFoundError:
        raise QsatnetError(
            f"station file {label} does not exist; give the path of a CSV file with columns "
            f"name,lat_deg,lon_deg"
        ) from None
    except UnicodeDecodeError as exc:
        raise QsatnetError(f"{label}: not UTF-8 text ({exc.reason}); save it as UTF-8") from None
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise QsatnetError(f"station file {label} cannot be read: {reason}") from None

    reader = csv.reader(io.StringIO(text))
    header: list[str] | None = None
    columns: dict[str, int] = {}
    names: list[str] = []
    lat: list[float] = []
    lon: list[float] = []
    alt: list[float] = []
    first_line: dict[str, int] = {}
    line = 0
    try:
        while True:
            # A record starts on the line after the previous one ended (blank lines are records
            # too); reader.line_num alone would name the end of a multi-line quoted record.
            line = reader.line_num + 1
            fields = next(reader, None)
            if fields is None:
                break
            if not any(field.strip() for field in fields):
                continue
            fields = [field.strip() for field in fields]
            if header is None:
                header = fields
                columns = _parse_header(label, line, header)
                continue
            if len(fields) != len(header):
                quote = ""
                if reader.line_num > line:
                    quote = f" (a quoted field runs on to line {reader.line_num}: close its quote)"
                raise QsatnetError(
                    f"{label} line {line}: {len(fields)} fields but the header has "
                    f"{len(header)} ({shorten(','.join(header))}){quote}; give one value per column"
                )
            name = fields[columns["name"]]
            if not name:
                raise QsatnetError(f"{label} line {line}: empty name; name every station")
            if name in first_line:
                raise QsatnetError(
                    f"{label} line {line}: name {shorten(name)} already used on line "
                    f"{first_line[name]}; give every station a unique name"
                )
            lat_value = _number(label, line, "lat_deg", fields[columns["lat_deg"]], -90.0, 90.0)
            lon_value = _number(label, line, "lon_deg", fields[columns["lon_deg"]], -180.0, 180.0)
            alt_value = 0.0
            if "altitude_m" in columns:
                alt_value = _number(
                    label, line, "altitude_m", fields[columns["altitude_m"]], *ALTITUDE_RANGE_M
                )
            first_line[name] = line
            names.append(name)
            lat.append(lat_value)
            lon.append(lon_value)
            alt.append(alt_value)
    except csv.Error as exc:
        raise QsatnetError(f"{label} line {line}: {exc}; check the quoting") from None

    if header is None:
        raise QsatnetError(
            f"{label} is empty; write a header line name,lat_deg,lon_deg and one station per line"
        )
    if not names:
        raise QsatnetError(f"{label} has a header but no stations; add one station per line")
    return Stations(tuple(names), np.array(lat), np.array(lon), np.array(alt), source=source)


def _parse_header(label: str, line: int, header: list[str]) -> dict[str, int]:
    expected = "name,lat_deg,lon_deg (optionally altitude_m)"
    columns: dict[str, int] = {}
    for i, column in enumerate(header):
        if column in columns:
            raise QsatnetError(
                f"{label} line {line}: column {shorten(column)} appears twice in the header"
            )
        columns[column] = i
    unknown = [c for c in header if c not in _CSV_REQUIRED + _CSV_OPTIONAL]
    missing = [c for c in _CSV_REQUIRED if c not in columns]
    if missing and len(unknown) == len(header):
        raise QsatnetError(
            f"{label} line {line}: no header found (got {shorten(','.join(header))}); "
            f"make the first line {expected}"
        )
    if unknown:
        raise QsatnetError(
            f"{label} line {line}: unknown column(s) {', '.join(shorten(c, 60) for c in unknown[:5])}; "
            f"the columns are {expected}"
        )
    if missing:
        raise QsatnetError(
            f"{label} line {line}: header lacks {', '.join(missing)}; the columns are {expected}"
        )
    return columns


def _number(
    label: str, line: int, column: str, text: str, low: float = -math.inf, high: float = math.inf
) -> float:
    unit = f"metres in [{low:g}, {high:g}]" if column == "altitude_m" else (
        f"degrees in [{low:g}, {high:g}]"
    )
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise QsatnetError(
            f"{label} line {line}: {column} {shorten(text)} is not a number; give {unit}"
        )
    if not low <= value <= high:
        hint = "give degrees, south negative"
        if column == "lon_deg":
            hint = "give degrees, west negative (subtract 360 from longitudes above 180)"
        if column == "altitude_m":
            hint = "give the height above sea level in metres"
        raise QsatnetError(
            f"{label} line {line}: {column} {shorten(text)[1:-1]} is outside "
            f"[{low:g}, {high:g}]; {hint}"
        )
    return value


def load_stations(spec: str, seed: int = 0, count: int = _DEFAULT_COUNT) -> Stations:
    """The station set a run names.

    Args:
        spec: ``"population"``, ``"random-land"`` (or another reading of
            :data:`RANDOM_LAND_READINGS`), or the path of a CSV file (a name ending in ``.csv``,
            or any existing file). The set names win over files of the same name.
        seed: generator seed for ``random-land``; ignored otherwise.
        count: number of stations for ``population`` (1..100) and ``random-land``; a CSV file
            gives all its stations and ignores it.

    Returns:
        The stations.

    Raises:
        QsatnetError: if ``spec`` is none of these, or the chosen loader rejects its input.
    """
    if spec == "population":
        return population_stations(count)
    if spec in RANDOM_LAND_READINGS:
        min_lat_deg, uniform = RANDOM_LAND_READINGS[spec]
        return random_land_stations(count, seed=seed, min_lat_deg=min_lat_deg, uniform=uniform)
    if str(spec).lower().endswith(".csv") or os.path.isfile(spec):
        return load_station_csv(spec)
    raise QsatnetError(
        f"unknown station set {shorten(spec)}; use population, random-land (or its readings "
        "random-land-antarctica, random-land-latlon) or a CSV file path"
    )
