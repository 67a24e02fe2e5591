"""Tests of the ground-station sets (SPEC section 2)."""

from __future__ import annotations

import csv
import io
import json
import math
from importlib import resources

import numpy as np
import pytest
import shapely.geometry
from numpy.testing import assert_allclose, assert_array_equal

import qsatnet.stations as stations_module
from qsatnet.errors import QsatnetError
from qsatnet.stations import (
    Stations,
    is_on_land,
    land_geometry,
    load_station_csv,
    load_stations,
    population_stations,
    random_land_stations,
)

EARTH_RADIUS_KM = 6371.0
# to_csv writes 6 decimals: half a unit of the last place.
csv_rounding_deg = 5e-7


def great_circle_km(lat1, lon1, lat2, lon2):
    """Spherical law of cosines, written apart from the haversine the data script uses."""
    p1, p2, dl = math.radians(lat1), math.radians(lat2), math.radians(lon2 - lon1)
    c = math.sin(p1) * math.sin(p2) + math.cos(p1) * math.cos(p2) * math.cos(dl)
    return EARTH_RADIUS_KM * math.acos(max(-1.0, min(1.0, c)))


def test_great_circle_reference():
    # One degree of arc on the 6371 km sphere is 111.195 km.
    assert_allclose(great_circle_km(0.0, 10.0, 1.0, 10.0), 111.195, atol=1e-3)


def shipped_population_rows():
    text = resources.files("qsatnet").joinpath("data", "population_cities.csv").read_text("utf-8")
    return list(csv.DictReader(io.StringIO(text)))


def raw_land_polygons():
    text = resources.files("qsatnet").joinpath("data", "land_110m.geojson").read_text("utf-8")
    return shapely.geometry.shape(json.loads(text)["features"][0]["geometry"])


# --- population ---------------------------------------------------------------------------------


def test_population_csv_has_100_distinct_cities_most_populous_first():
    rows = shipped_population_rows()
    assert list(rows[0]) == [
        "name",
        "lat_deg",
        "lon_deg",
        "population",
        "country_code",
        "geonameid",
    ]
    assert len(rows) == 100
    assert len({r["geonameid"] for r in rows}) == 100
    assert len({r["name"] for r in rows}) == 100
    population = [int(r["population"]) for r in rows]
    assert population == sorted(population, reverse=True)


def test_population_no_two_cities_within_50_km():
    rows = shipped_population_rows()
    coords = [(float(r["lat_deg"]), float(r["lon_deg"])) for r in rows]
    closest = min(
        great_circle_km(*coords[i], *coords[j])
        for i in range(len(coords))
        for j in range(i + 1, len(coords))
    )
    assert closest >= 50.0


def test_population_districts_are_merged_into_their_metropolis():
    rows = shipped_population_rows()
    names = [r["name"] for r in rows]
    # GeoNames lists Shanghai (24.9 M) first; Puxi, Pudong and Bao'an are districts.
    assert rows[0]["name"] == "Shanghai" and rows[0]["geonameid"] == "1796236"
    assert names[:5] == ["Shanghai", "Beijing", "Shenzhen", "Guangzhou", "Kinshasa"]
    for district in ("Puxi", "Pudong", "Bao'an"):
        assert district not in names
    for city in ("Tokyo", "Delhi", "New York City", "London", "São Paulo", "Lagos"):
        assert city in names


def test_population_stations_match_the_shipped_file():
    rows = shipped_population_rows()
    stations = population_stations()
    assert len(stations) == 100
    assert stations.source == "population"
    assert stations.names == tuple(r["name"] for r in rows)
    assert_allclose(stations.lat_deg, [float(r["lat_deg"]) for r in rows], atol=0)
    assert_allclose(stations.lon_deg, [float(r["lon_deg"]) for r in rows], atol=0)
    assert_array_equal(stations.altitude_m, np.zeros(100))
    assert np.all(np.abs(stations.lat_deg) <= 90) and np.all(np.abs(stations.lon_deg) <= 180)


def test_population_stations_count_is_a_prefix():
    ten = population_stations(10)
    assert ten.names == population_stations().names[:10]
    assert ten.source == "population(count=10)"


@pytest.mark.parametrize("count", [0, 101, -1, 2.5, True])
def test_population_stations_bad_count(count):
    with pytest.raises(QsatnetError, match="count"):
        population_stations(count)


def test_population_cities_are_on_land_mostly():
    # Coastal cities can fall in the sea at 1:110m; most inland cities must not.
    stations = population_stations()
    on_land = is_on_land(stations.lat_deg, stations.lon_deg)
    assert on_land.sum() >= 70


# --- land ---------------------------------------------------------------------------------------


def test_land_geometry_is_valid_and_covers_29_percent_of_the_sphere():
    land = land_geometry()
    assert land.is_valid
    assert land is land_geometry()  # loaded once per process
    # Area fraction by a cos(lat)-weighted grid; the Earth's land cover is ~29%.
    lat = np.arange(-89.75, 90, 0.5)
    lon = np.arange(-179.75, 180, 0.5)
    lon_g, lat_g = np.meshgrid(lon, lat)
    weight = np.cos(np.radians(lat_g))
    fraction = (is_on_land(lat_g, lon_g) * weight).sum() / weight.sum()
    assert_allclose(fraction, 0.29, atol=0.01)


def test_is_on_land_known_points_and_wrapping():
    # Paris, Sahara, Amazon, Antarctic plateau; mid-Pacific, mid-Atlantic, Arctic Ocean.
    lat = np.array([48.85, 23.0, -5.0, -80.0, 0.0, 30.0, 88.0])
    lon = np.array([2.35, 10.0, -60.0, 0.0, -150.0, -40.0, 0.0])
    assert_array_equal(is_on_land(lat, lon), [True, True, True, True, False, False, False])
    # Longitude 300 E is 60 W (the Amazon point).
    assert is_on_land(-5.0, 300.0)
    assert is_on_land(np.zeros((2, 3)), np.zeros((2, 3))).shape == (2, 3)


# --- random-land --------------------------------------------------------------------------------


def test_random_land_points_are_on_land_by_point_in_polygon():
    stations = random_land_stations(100, seed=0)
    land = raw_land_polygons()
    assert len(stations) == 100
    for lat, lon in zip(stations.lat_deg, stations.lon_deg):
        assert land.contains(shapely.geometry.Point(lon, lat)), (lat, lon)


def test_random_land_excludes_antarctica_by_default():
    stations = random_land_stations(500, seed=3)
    assert stations.lat_deg.min() >= -60.0
    assert stations.lon_deg.min() >= -180.0 and stations.lon_deg.max() < 180.0
    # With the cut lowered, Antarctica (~3% of the sphere, ~9% of land) must appear.
    with_antarctica = random_land_stations(500, seed=3, min_lat_deg=-90.0)
    assert with_antarctica.lat_deg.min() < -60.0


def test_random_land_same_seed_same_stations():
    a, b = random_land_stations(100, seed=7), random_land_stations(100, seed=7)
    assert a == b
    assert a.names[:3] == ("land-000", "land-001", "land-002")
    assert a.source == "random-land(seed=7)"


def test_random_land_latitudes_are_correctly_rounded_on_every_cpu():
    # Latitude is degrees(asin(u)) with the C library's asin, correctly rounded for these draws;
    # NumPy's AVX-512 arcsin put land-008 of seed 0 one ulp lower (17.512781863204562).
    s = random_land_stations(100, seed=0)
    assert s.lat_deg[8] == 17.512781863204566 and s.lon_deg[8] == -8.336404853841742
    rng = np.random.default_rng(0)
    sin_lat, lon = rng.uniform(-1.0, 1.0, 4096), rng.uniform(-180.0, 180.0, 4096)
    where = {x: i for i, x in enumerate(lon)}
    for lat_deg, lon_deg in zip(s.lat_deg, s.lon_deg):
        assert lat_deg == np.degrees(math.asin(sin_lat[where[lon_deg]]))


def test_random_land_different_seed_different_stations():
    a, b = random_land_stations(100, seed=0), random_land_stations(100, seed=1)
    assert not np.any(np.isclose(a.lat_deg, b.lat_deg) & np.isclose(a.lon_deg, b.lon_deg))


def test_random_land_prefix_does_not_depend_on_count():
    few, many = random_land_stations(10, seed=5), random_land_stations(5000, seed=5)
    assert_array_equal(few.lat_deg, many.lat_deg[:10])
    assert_array_equal(few.lon_deg, many.lon_deg[:10])
    assert many.names[-1] == "land-4999"


def test_random_land_is_uniform_over_land_area():
    # Reference: land-area shares of latitude bands from a cos(lat)-weighted 0.25 deg grid.
    lat = np.arange(-59.875, 90, 0.25)
    lon = np.arange(-179.875, 180, 0.25)
    lon_g, lat_g = np.meshgrid(lon, lat)
    area = is_on_land(lat_g, lon_g) * np.cos(np.radians(lat_g))
    bands = [(-60, -20), (-20, 20), (20, 50), (50, 90)]
    expected = [area[(lat_g >= lo) & (lat_g < hi)].sum() / area.sum() for lo, hi in bands]
    stations = random_land_stations(4000, seed=11)
    observed = [np.mean((stations.lat_deg >= lo) & (stations.lat_deg < hi)) for lo, hi in bands]
    # 4000 draws: binomial standard error <= 0.008 per band; 3 sigma.
    assert_allclose(observed, expected, atol=0.025)
    # Sanity: outside Antarctica, ~74% of the land lies north of the equator.
    assert_allclose(area[lat_g > 0].sum() / area.sum(), 0.74, atol=0.02)


@pytest.mark.parametrize("kwargs", [{"count": 0}, {"min_lat_deg": 95.0}, {"min_lat_deg": 89.5}])
def test_random_land_bad_arguments(kwargs):
    with pytest.raises(QsatnetError):
        random_land_stations(**kwargs)


def test_random_land_gives_up_with_an_error_not_a_hang(monkeypatch):
    monkeypatch.setattr(stations_module, "_MAX_BATCHES", 2)
    with pytest.raises(QsatnetError, match=r"only \d+ land points .* among 8192 draws"):
        random_land_stations(10**5)  # the most a set may hold


# --- CSV files ----------------------------------------------------------------------------------


def write(tmp_path, text, name="stations.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_load_csv_without_altitude(tmp_path):
    path = write(
        tmp_path, 'name,lat_deg,lon_deg\nDelft,52.0116,4.3571\n\n"Vienna, AT",48.2,16.37\n'
    )
    stations = load_station_csv(path)
    assert stations.names == ("Delft", "Vienna, AT")
    assert_allclose(stations.lat_deg, [52.0116, 48.2], atol=0)
    assert_allclose(stations.lon_deg, [4.3571, 16.37], atol=0)
    assert_array_equal(stations.altitude_m, [0.0, 0.0])
    assert stations.source == str(path)


def test_load_csv_with_altitude_and_any_column_order(tmp_path):
    path = write(tmp_path, "lon_deg,altitude_m,name,lat_deg\n-17.88,2396,Teide,28.30\n0,0,Null,0\n")
    stations = load_station_csv(path)
    assert stations.names == ("Teide", "Null")
    assert_allclose(stations.lat_deg, [28.30, 0.0], atol=0)
    assert_allclose(stations.altitude_m, [2396.0, 0.0], atol=0)


GOOD = "name,lat_deg,lon_deg\nA,10,20\nB,11,21\n"


@pytest.mark.parametrize(
    ("bad_line", "message"),
    [
        ("C,12", r"line 4: 2 fields but the header has 3"),
        ("C,12,22,7", r"line 4: 4 fields"),
        ("C,abc,22", r"line 4: lat_deg 'abc' is not a number; give degrees in \[-90, 90\]"),
        ("C,12,east", r"line 4: lon_deg 'east' is not a number"),
        ("C,nan,22", r"line 4: lat_deg 'nan' is not a number"),
        ("C,,22", r"line 4: lat_deg '' is not a number"),
        ("C,90.5,22", r"line 4: lat_deg 90.5 is outside \[-90, 90\]"),
        ("C,-91,22", r"line 4: lat_deg -91 is outside"),
        ("C,12,181", r"line 4: lon_deg 181 is outside \[-180, 180\]; .*subtract 360"),
        ("C,12,-180.1", r"line 4: lon_deg -180.1 is outside"),
        (",12,22", r"line 4: empty name"),
        ("A,12,22", r"line 4: name 'A' already used on line 2"),
        ('"C,12,22', r"line 4: 1 fields .*runs on to line 5: close its quote"),
    ],
)
def test_load_csv_bad_row_names_file_and_line(tmp_path, bad_line, message):
    path = write(tmp_path, GOOD + bad_line + "\nD,13,23\n")
    with pytest.raises(QsatnetError, match=r"stations\.csv line") as info:
        load_station_csv(path)
    assert str(path) in str(info.value)
    assert info.match(message)


def test_load_csv_bad_altitude_names_the_line(tmp_path):
    path = write(tmp_path, "name,lat_deg,lon_deg,altitude_m\nA,1,2,3\nB,1,2,high\n")
    with pytest.raises(
        QsatnetError, match=r"line 3: altitude_m 'high' is not a number; give metres"
    ):
        load_station_csv(path)


def test_load_csv_line_numbers_count_blank_lines(tmp_path):
    path = write(tmp_path, "name,lat_deg,lon_deg\n\nA,1,2\n\n\nB,x,2\n")
    with pytest.raises(QsatnetError, match=r"line 6: lat_deg 'x'"):
        load_station_csv(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", r"is empty"),
        ("\n\n", r"is empty"),
        ("name,lat_deg,lon_deg\n", r"has a header but no stations"),
        ("Delft,52.0,4.3\n", r"line 1: no header found"),
        ("name,lat_deg,lon_deg,altitude\nA,1,2,3\n", r"unknown column\(s\) 'altitude'"),
        ("name,lat_deg\nA,1\n", r"header lacks lon_deg"),
        ("name,lat_deg,lat_deg,lon_deg\nA,1,1,2\n", r"'lat_deg' appears twice"),
    ],
)
def test_load_csv_bad_file(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(QsatnetError, match=message) as info:
        load_station_csv(path)
    assert str(path) in str(info.value)


def test_load_csv_missing_file(tmp_path):
    path = tmp_path / "nowhere.csv"
    with pytest.raises(QsatnetError, match=r"nowhere\.csv does not exist"):
        load_station_csv(path)


def test_load_csv_accepts_byte_order_mark(tmp_path):
    path = tmp_path / "bom.csv"
    path.write_bytes("\ufeffname,lat_deg,lon_deg\nA,1,2\n".encode())
    assert load_station_csv(path).names == ("A",)


# --- round trips --------------------------------------------------------------------------------


def test_to_csv_round_trip(tmp_path):
    original = random_land_stations(50, seed=2)
    text = original.to_csv()
    assert text.splitlines()[0] == "name,lat_deg,lon_deg"
    assert text.splitlines()[1].count(".") == 2 and len(text.splitlines()[1].split(".")[1]) >= 6
    back = load_station_csv(write(tmp_path, text))
    assert back.names == original.names
    assert_allclose(back.lat_deg, original.lat_deg, rtol=0, atol=csv_rounding_deg)
    assert_allclose(back.lon_deg, original.lon_deg, rtol=0, atol=csv_rounding_deg)


def test_to_csv_round_trip_keeps_altitude_and_quoted_names(tmp_path):
    original = Stations(("Teide, ES", 'Odd "one"'), [28.3, -33.9], [-16.5, 18.4], [2396.0, 0.0])
    back = load_station_csv(write(tmp_path, original.to_csv()))
    assert back.names == original.names
    assert_allclose(back.altitude_m, original.altitude_m, rtol=0, atol=0.005)


def test_records_round_trip_through_json():
    original = population_stations(20)
    records = json.loads(json.dumps(original.to_records()))
    back = Stations.from_records(records, source=original.source)
    assert back == original


def test_from_records_rejects_missing_keys():
    with pytest.raises(QsatnetError, match=r"record 1 lacks lon_deg"):
        Stations.from_records(
            [{"name": "A", "lat_deg": 1, "lon_deg": 2}, {"name": "B", "lat_deg": 1}]
        )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((("A", "B"), [1.0], [2.0, 3.0]), r"shape"),
        ((("A", "A"), [1.0, 2.0], [2.0, 3.0]), r"repeated"),
        ((("A",), [91.0], [2.0]), r"lat_deg of 'A' is 91.0, outside"),
        ((("A",), [1.0], [np.inf]), r"finite"),
        ((("",), [1.0], [2.0]), r"empty name"),
    ],
)
def test_stations_validate(args, message):
    with pytest.raises(QsatnetError, match=message):
        Stations(*args)


def test_stations_arrays_are_read_only():
    stations = population_stations()
    with pytest.raises(ValueError):
        stations.lat_deg[0] = 0.0


# --- load_stations ------------------------------------------------------------------------------


def test_load_stations_dispatch(tmp_path):
    assert load_stations("population", count=5) == population_stations(5)
    assert load_stations("random-land", seed=4, count=30) == random_land_stations(30, seed=4)
    path = write(tmp_path, GOOD)
    assert load_stations(str(path)).names == ("A", "B")
    no_suffix = write(tmp_path, GOOD, name="mysites")
    assert load_stations(str(no_suffix)).names == ("A", "B")


def test_load_stations_missing_csv_names_it(tmp_path):
    with pytest.raises(QsatnetError, match=r"gone\.csv does not exist"):
        load_stations(str(tmp_path / "gone.csv"))


def test_load_stations_unknown_set():
    with pytest.raises(
        QsatnetError,
        match=r"^unknown station set 'foo'; use population, random-land \(or its readings "
              r"random-land-antarctica, random-land-latlon\) or a CSV file path$",
    ):
        load_stations("foo")


def test_readings_of_random_land():
    from qsatnet.stations import RANDOM_LAND_READINGS, load_stations, random_land_stations

    default = load_stations("random-land", seed=4)
    np.testing.assert_array_equal(default.lat_deg, random_land_stations(100, seed=4).lat_deg)
    assert default.lat_deg.min() >= -60.0
    south = load_stations("random-land-antarctica", seed=4)
    assert south.lat_deg.min() < -60.0  # Antarctica is 9% of the land: some of 100 points
    naive = load_stations("random-land-latlon", seed=4)
    # Uniform in latitude crowds the high latitudes (where little area holds much land).
    assert np.median(np.abs(naive.lat_deg)) > np.median(np.abs(south.lat_deg)) + 10.0
    assert set(RANDOM_LAND_READINGS) == {"random-land", "random-land-antarctica",
                                         "random-land-latlon"}
    for s in (default, south, naive):
        assert len(s) == 100 and np.all(is_on_land(s.lat_deg, s.lon_deg))
