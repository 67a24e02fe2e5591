"""The Sun inside the simulation: epochs, sky models, seasons (SPEC.md section 10).

The Sun's own geometry is tested in tests/test_sky.py; here, what the sky does to candidate
links, schedules and results, and how the scenario, the store and the command line carry it.
"""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

from qsatnet import Scenario, simulate, sky, source
from qsatnet.candidates import candidate_links, day_constellation, radiance_model
from qsatnet.errors import QsatnetError
from qsatnet.geometry import station_ecef_km
from qsatnet.orbits import Constellation, time_grid_s
from qsatnet.runs.store import RunStore
from qsatnet.scenario import OrbitPlane
from qsatnet.simulation import _epoch_constellation, scenario_stations
from qsatnet.stations import Stations

HOURS = 3600.0
# The reference day's rate (greedy-backoff) before the sky existed, printed by the code before it
# (on a CPU with AVX-512). NumPy's vector maths rounds by CPU, so another machine's day differs
# in the last digits (3318061.463451362 on an AVX2 one: 1.1e-15 of it): the pin allows a few
# ulps, and the pairs served and handovers, which a digit cannot move here, stay exact.
REFERENCE_RATE_BEFORE_SKY = 3318061.4634513585
ULPS_ACROSS_CPUS = 1e-14
WITHOUT_SUN = {"epoch": "none", "sky": "night-all-day"}


def _short(**kw) -> Scenario:
    return Scenario(duration_s=kw.pop("duration_s", 3 * HOURS), **kw)


def test_epoch_none_reproduces_the_model_before_the_sky():
    r = simulate(Scenario(**WITHOUT_SUN))
    assert r.rate_epr_per_s == pytest.approx(REFERENCE_RATE_BEFORE_SKY, rel=ULPS_ACROSS_CPUS, abs=0)
    assert (r.pairs_served, r.handovers) == (208, 273)
    assert r.epochs == ("none",) and r.sky == "night-all-day"
    assert r.station_dark_share is None and r.rate_lost_to_daylight_epr_per_s is None


def test_the_default_scenario_is_night_only_at_the_2025_march_equinox():
    sc = Scenario()
    assert (sc.epoch, sc.sky, sc.sun_max_elevation_deg, sc.epochs) == (
        "2025-03-20T09:01Z", "night-only", 0.0, ())
    assert sc.day_epochs == ("2025-03-20T09:01Z",)


def test_night_only_never_beats_night_all_day():
    rng = np.random.default_rng(11)
    for k in range(4):
        incs = rng.uniform(0.0, 180.0, 3)
        orbits = [OrbitPlane(float(i), 12) for i in incs]
        for scheduler, hours in (("greedy-backoff", 6), ("exact", 1)):
            kw = dict(orbits=orbits, scheduler=scheduler, duration_s=hours * HOURS,
                      epoch=sky.SEASONS[k])
            night = simulate(Scenario(sky="night-only", **kw))
            all_day = simulate(Scenario(sky="night-all-day", **kw))
            assert night.rate_epr_per_s <= all_day.rate_epr_per_s
            assert night.rate_epr_per_s < all_day.rate_epr_per_s  # a daylit station somewhere


def test_radiance_with_a_night_sky_by_day_equals_night_all_day_bit_for_bit():
    night = _short(sky="night-all-day")
    same = _short(sky="radiance", day_sky_radiance_uw_per_cm2_sr_nm=1e-3)
    a, b = simulate(night), simulate(same)
    for name in ("rate_epr_per_s", "mean_fidelity", "coverage", "pairs_served", "handovers"):
        assert getattr(a, name) == getattr(b, name), name
    assert np.array_equal(a.pair_rate_epr_per_s, b.pair_rate_epr_per_s)


def _sun_elevation_deg_at_links(sc: Scenario, links, t_s, stations):
    unit = station_ecef_km(stations.lat_deg, stations.lon_deg, stations.altitude_m)[0]
    const = day_constellation(sc)
    sun = sky.sun_earth_fixed(sky.sun_direction(sky.parse_epoch(sc.epoch), t_s), t_s,
                              const.greenwich0_rad)
    t = links.sample_of_link()
    return [np.degrees(np.arcsin(np.einsum("ij,ij->i", sun[t], unit[g])))
            for g in (links.sta_a, links.sta_b)]


def test_radiance_with_a_fidelity_floor_keeps_no_daylit_link():
    sc = _short(sky="radiance", min_fidelity=0.9, duration_s=24 * HOURS, step_s=300.0)
    stations = scenario_stations(sc)
    t = time_grid_s(sc.duration_s, sc.step_s)
    links = candidate_links(sc, stations, t, day_constellation(sc))
    ea, eb = _sun_elevation_deg_at_links(sc, links, t, stations)
    assert links.n_links > 1000
    assert np.max(np.maximum(ea, eb)) <= 0.0
    # without the floor, daylit links are candidates (and their noise counts as pairs)
    loose = candidate_links(sc.replace(min_fidelity=0.0), stations, t, day_constellation(sc))
    ea, eb = _sun_elevation_deg_at_links(sc, loose, t, stations)
    assert np.max(np.maximum(ea, eb)) > 30.0


def test_night_only_links_have_both_stations_dark_at_any_threshold():
    for limit in (0.0, -12.0):
        sc = _short(sun_max_elevation_deg=limit, duration_s=24 * HOURS, step_s=600.0)
        stations = scenario_stations(sc)
        t = time_grid_s(sc.duration_s, sc.step_s)
        links = candidate_links(sc, stations, t, day_constellation(sc))
        ea, eb = _sun_elevation_deg_at_links(sc, links, t, stations)
        assert links.n_links > 100
        assert np.max(np.maximum(ea, eb)) <= limit + 1e-9
        # and they are exactly the night-all-day links with both stations dark
        every = candidate_links(sc.replace(sky="night-all-day"), stations, t, day_constellation(sc))
        fa, fb = _sun_elevation_deg_at_links(sc, every, t, stations)
        keep = np.maximum(fa, fb) <= limit
        assert np.array_equal(every.rate_epr_per_s[keep], links.rate_epr_per_s)
        assert np.array_equal(every.sta_a[keep], links.sta_a)


def test_radiance_link_rates_follow_the_source_model_at_each_links_p_dark():
    sc = _short(sky="radiance", duration_s=24 * HOURS, step_s=900.0)
    stations = scenario_stations(sc)
    t = time_grid_s(sc.duration_s, sc.step_s)
    const = day_constellation(sc)
    links = candidate_links(sc, stations, t, const)
    ea, eb = _sun_elevation_deg_at_links(sc, links, t, stations)
    rad = radiance_model(sc)
    p_dark = np.maximum(*(sky.dark_click_probabilities(np.radians(e), rad.p_dark_night,
                                                      rad.p_dark_day) for e in (ea, eb)))
    assert p_dark.min() == rad.p_dark_night and p_dark.max() == pytest.approx(rad.p_dark_day)
    # every link's transmissivities, from its own geometry
    from qsatnet import link
    from qsatnet.geometry import elevation_and_range

    sat = const.positions_ecef_at_km(t[links.sample_of_link()], links.sat)
    unit, radius = station_ecef_km(stations.lat_deg, stations.lon_deg, stations.altitude_m)
    etas = []
    for g in (links.sta_a, links.sta_b):
        elev, slant = elevation_and_range(np.einsum("ij,ij->i", sat, unit[g]),
                                          const.semi_major_axis_km[links.sat], radius[g])
        etas.append(link.transmissivity(elev, slant, sc))
    for k in np.linspace(0, links.n_links - 1, 60).astype(int):
        model = source.SourceModel.from_parameters(
            sc.mean_photon_number, sc.amplitude_normalization, float(p_dark[k]),
            sc.repetition_rate_hz)
        rate, _ = model.rate_and_fidelity(etas[0][k], etas[1][k])
        assert_allclose(links.rate_epr_per_s[k], rate, rtol=1e-9)


def test_dark_polynomials_agree_with_the_pair_polynomials_at_any_p_dark():
    amps = source.fock_amplitudes(0.0078)
    succ3, phi3 = source.dark_polynomials(amps)
    assert succ3.shape == phi3.shape == (3, 5, 5)
    rng = np.random.default_rng(5)
    for p in (0.0, 1e-9, 1.2e-6, 3e-4, 0.02, 0.12, 0.4, 0.9):
        succ, phi = source.pair_polynomials(amps, p)
        ea, eb = rng.uniform(0.0, 1.0, (2, 50)) ** 4
        want = source.evaluate_pair(succ, phi, ea, eb)
        got = source.evaluate_pair_dark(succ3, phi3, ea, eb, p)
        assert_allclose(got[0], want[0], rtol=1e-13)
        assert_allclose(got[1], want[1], rtol=1e-13)


def test_seasons_average_the_days_of_their_epochs():
    kw = dict(duration_s=2 * HOURS, orbits=[OrbitPlane(53.0, 20), OrbitPlane(97.6, 20)])
    seasons = simulate(Scenario(epochs="seasons", **kw))
    days = [simulate(Scenario(epoch=e, **kw)) for e in sky.SEASONS]
    assert seasons.epochs == sky.SEASONS
    assert seasons.rates_by_epoch == tuple(d.rate_epr_per_s for d in days)
    assert_allclose(seasons.rate_epr_per_s, np.mean([d.rate_epr_per_s for d in days]), rtol=1e-12)
    assert seasons.samples == 4 * days[0].samples
    assert_allclose(seasons.coverage, np.mean([d.coverage for d in days]), rtol=1e-12)
    assert seasons.handovers == sum(d.handovers for d in days)
    assert_allclose(seasons.station_dark_share,
                    np.mean([d.station_dark_share for d in days], axis=0), rtol=1e-12)
    assert len(set(seasons.rates_by_epoch)) == 4  # the seasons differ


def test_j2_across_the_seasons_keeps_a_sun_synchronous_plane_at_its_local_time():
    sc = Scenario(epochs="seasons", j2=True, orbits=[OrbitPlane(97.6, 4, 30.0),
                                                     OrbitPlane(53.0, 4, 30.0)])
    first = _epoch_constellation(sc, 0)
    for k in (1, 2, 3):
        later = _epoch_constellation(sc, k)
        days = (sky.parse_epoch(sky.SEASONS[k]) - sky.parse_epoch(sky.SEASONS[0])).days + (
            (sky.parse_epoch(sky.SEASONS[k]) - sky.parse_epoch(sky.SEASONS[0])).seconds / 86400)
        drift_deg_per_day = np.degrees(later.raan_rad - first.raan_rad) / days
        assert_allclose(drift_deg_per_day[:4], 0.9856, atol=0.01)  # sun-synchronous
        assert drift_deg_per_day[4] < -3.0  # 53 deg regresses ~ -4.5 deg/day at 550 km
        assert later.greenwich0_rad == pytest.approx(sky.greenwich_angle_of(sky.SEASONS[k]))
    # without j2 each epoch starts from the configured elements
    plain = _epoch_constellation(sc.replace(j2=False), 3)
    assert np.array_equal(plain.raan_rad, first.raan_rad)


def test_greenwich_angle_rotates_the_earth_fixed_positions():
    planes = [OrbitPlane(53.0, 5, 20.0)]
    c0 = Constellation.from_planes(planes, 550.0)
    g = 1.234
    c1 = Constellation.from_planes(planes, 550.0, g)
    t = np.array([0.0, 600.0])
    p0, p1 = c0.positions_ecef_km(t), c1.positions_ecef_km(t)
    rot = np.array([[np.cos(g), np.sin(g), 0], [-np.sin(g), np.cos(g), 0], [0, 0, 1]])
    assert_allclose(p1, p0 @ rot.T, atol=1e-8)


def test_equator_stations_are_dark_half_the_equinox_day_in_the_result():
    lon = np.linspace(-180.0, 180.0, 12, endpoint=False)
    stations = Stations(tuple(f"eq{k}" for k in range(12)), np.zeros(12), lon)
    r = simulate(Scenario(duration_s=24 * HOURS, step_s=120.0), stations)
    assert r.station_dark_share.shape == (12,)
    assert_allclose(r.station_dark_share, 0.5, atol=0.02)
    assert set(r.dark_shares()) == {f"eq{k}" for k in range(12)}


def test_the_daylight_cost_is_the_same_number_under_every_sky_and_vanishes_in_the_dark():
    kw = dict(duration_s=4 * HOURS)
    night = simulate(Scenario(**kw))
    all_day = simulate(Scenario(sky="night-all-day", **kw))
    assert night.rate_lost_to_daylight_epr_per_s == all_day.rate_lost_to_daylight_epr_per_s
    assert night.rate_lost_to_daylight_epr_per_s > 0.0
    # an estimate of what the night rule removes: within a third of the true difference here
    true_loss = all_day.rate_epr_per_s - night.rate_epr_per_s
    assert_allclose(night.rate_lost_to_daylight_epr_per_s, true_loss, rtol=0.35)
    dark_always = simulate(Scenario(sun_max_elevation_deg=90.0, **kw))
    assert dark_always.rate_lost_to_daylight_epr_per_s == 0.0
    assert dark_always.rate_epr_per_s == all_day.rate_epr_per_s
    assert np.all(dark_always.station_dark_share == 1.0)


def test_night_only_results_do_not_depend_on_threads():
    sc = _short(duration_s=6 * HOURS, epochs="2025-06-21T02:42Z,2025-12-21T15:03Z")
    a, b = simulate(sc, threads=1), simulate(sc, threads=2)
    assert a.rate_epr_per_s == b.rate_epr_per_s
    assert a.rates_by_epoch == b.rates_by_epoch
    assert np.array_equal(a.station_dark_share, b.station_dark_share)


def test_progress_counts_the_samples_of_every_epoch():
    seen = []
    simulate(_short(duration_s=1 * HOURS, epochs="seasons"), progress=lambda d, n: seen.append((d, n)))
    assert seen[-1] == (480, 480)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"epoch": "2054-01-01"}, "outside the DE421 ephemeris"),
        ({"epoch": "2025-13-01"}, "not a valid date"),
        ({"epoch": "yesterday"}, "not an ISO 8601"),
        ({"epoch": "none"}, "has no Sun"),
        ({"epoch": "none", "sky": "radiance"}, "has no Sun"),
        ({"sky": "dusk"}, "unknown sky"),
        ({"sun_max_elevation_deg": 91.0}, r"outside \[-90, 90\]"),
        ({"sun_max_elevation_deg": -90.5}, r"outside \[-90, 90\]"),
        ({"epochs": "2025-01-01,,2025-02-01"}, "empty entry"),
        ({"epochs": ["2025-01-01", 7]}, "must be a string"),
        ({"epochs": ["none"]}, "allowed only with"),
        ({"day_sky_radiance_uw_per_cm2_sr_nm": 0.0}, "day_sky_radiance"),
    ],
)
def test_bad_sky_fields_are_one_clear_error(fields, match):
    with pytest.raises(QsatnetError, match=match):
        Scenario(**fields)


def test_epochs_are_canonical_and_round_trip_through_the_mapping():
    sc = Scenario(epochs=["2025-06-21T02:42:00+00:00", "2025-12-21 15:03Z"])
    assert sc.epochs == ("2025-06-21T02:42Z", "2025-12-21T15:03Z")
    assert sc.epoch == "2025-06-21T02:42Z"
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert Scenario(epoch="2025-03-20T09:01:30.25").epoch == "2025-03-20T09:01:30.25Z"
    assert Scenario(epoch="2025-03-20T09:01:00Z") == Scenario()


def test_toml_keys_of_the_sky(tmp_path):
    path = tmp_path / "sky.toml"
    path.write_text('sky = "radiance"\nepochs = "seasons"\nsun_max_elevation_deg = -6\n'
                    "day_sky_radiance_uw_per_cm2_sr_nm = 5.0\nj2 = true\n")
    sc = Scenario.from_toml(path)
    assert (sc.sky, sc.epochs, sc.sun_max_elevation_deg, sc.day_sky_radiance_uw_per_cm2_sr_nm,
            sc.j2) == ("radiance", sky.SEASONS, -6.0, 5.0, True)
    path.write_text('epochs = 2025\n')
    with pytest.raises(QsatnetError, match="epochs"):
        Scenario.from_toml(path)


def test_a_run_stored_before_the_sky_resumes_only_under_the_sky_it_had(tmp_path):
    path = tmp_path / "runs.sqlite"
    stations = scenario_stations(Scenario())
    old = Scenario(**WITHOUT_SUN).to_dict()
    for key in ("epoch", "sky", "sun_max_elevation_deg", "epochs",
                "day_sky_radiance_uw_per_cm2_sr_nm"):
        old.pop(key)
    old.pop("orbits")
    with RunStore(path) as store:
        store.open_run("r", "random", 2, "population", 0, 5, {"scenario": old},
                       stations.to_records())
        store.add_iterations("r", [{"iteration": 0, "x": [0.0], "label": None,
                                    "inclinations": [1.0], "counts": [1], "feasible": False,
                                    "cached": False, "rate": None, "score": -1.0}], None)
    def identity(**fields):
        data = Scenario(**fields).to_dict()
        data.pop("orbits")
        return {"scenario": data}

    with RunStore(path) as store:
        store.open_run("r", "random", 2, "population", 0, 5, identity(**WITHOUT_SUN),
                       stations.to_records())
    with RunStore(path) as store, pytest.raises(QsatnetError, match="scenario.epoch, scenario.sky"):
        store.open_run("r", "random", 2, "population", 0, 5, identity(), stations.to_records())
    # the old row reads back without per-epoch rates (not known), never as zeros
    with sqlite3.connect(path) as db:
        cols = [r[1] for r in db.execute("PRAGMA table_info(simulations)")]
    assert "rates_by_epoch" in cols


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "qsatnet", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_cli_sky_flags_and_json(tmp_path):
    out = _cli("simulate", "--duration-h", "1", "--seasons", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["epoch"] == sky.SEASONS[0] and data["sky"] == "night-only"
    assert data["epochs"] == list(sky.SEASONS) and len(data["rates_by_epoch"]) == 4
    assert len(data["station_dark_share"]) == 100
    out = _cli("simulate", "--duration-h", "1", "--epoch", "none", "--json", cwd=tmp_path)
    data = json.loads(out.stdout)
    assert (data["epoch"], data["sky"], data["station_dark_share"]) == ("none", "night-all-day",
                                                                        None)
    out = _cli("optimize", "--method", "random", "--orbits", "2", "--budget", "2",
               "--duration-h", "1", "--sky", "radiance", "--epoch", "2025-06-21T02:42Z",
               "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert (data["epoch"], data["sky"]) == ("2025-06-21T02:42Z", "radiance")
    assert data["rates_by_epoch"] == [data["best_rate_epr_per_s"]]


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("simulate", "--epoch", "2099-01-01"), "outside the DE421 ephemeris"),
        (("simulate", "--epoch", "noon"), "not an ISO 8601"),
        (("simulate", "--sky", "bright"), "unknown sky"),
        (("simulate", "--sun-max-elevation-deg", "100"), "sun_max_elevation_deg"),
        (("simulate", "--epoch", "2025-01-01", "--seasons"), "--epoch and --seasons"),
        (("simulate", "--epochs", "2025-01-01,x"), "epoch 'x'"),
        (("baseline", "reference", "--sky", "bright"), "unknown sky"),
        (("optimize", "--method", "ga", "--orbits", "2", "--epoch", "1800-01-01"), "DE421"),
        (("study", "--sky", "bright"), "unknown sky"),
    ],
)
def test_cli_bad_sky_input_is_one_line_and_exit_2(tmp_path, args, match):
    out = _cli(*args, cwd=tmp_path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("qsatnet: error:")
    assert match in lines[0]
    assert not any(tmp_path.iterdir())  # nothing was started


def test_study_flags_reach_every_cell(tmp_path, monkeypatch):
    import qsatnet.report
    import qsatnet.study
    from qsatnet.cli import main

    seen = {}

    def fake_study(out, config, **kwargs):
        seen["config"] = config
        return []

    monkeypatch.setattr(qsatnet.study, "run_study", fake_study)
    monkeypatch.setattr(qsatnet.report, "write_report", lambda out: type(
        "Files", (), {"index_html": "x", "paths": []})())
    assert main(["study", "--out", str(tmp_path), "--seasons", "--sky", "radiance",
                 "--sun-max-elevation-deg", "-6", "--j2"]) == 0
    assert seen["config"].scenario_overrides == {
        "epochs": "seasons", "sky": "radiance", "sun_max_elevation_deg": -6.0, "j2": True}
    # and run_study applies them to the scenario of every cell
    monkeypatch.undo()
    from qsatnet.study import StudyConfig, run_study

    cfg = StudyConfig(stations=("population",), orbits=(1,), methods=("random",), budget=1,
                      brute_force_step_deg=90.0,
                      scenario_overrides={"sky": "night-all-day", "epoch": "2025-06-21T02:42Z"})
    run_study(tmp_path / "s", cfg, scenario=Scenario(duration_s=1800.0, step_s=300.0))
    with RunStore(tmp_path / "s" / "runs.sqlite", create=False) as store:
        infos = store.runs()
    assert len(infos) >= 3
    for info in infos:
        assert info.config["scenario"]["sky"] == "night-all-day"
        assert info.config["scenario"]["epoch"] == "2025-06-21T02:42Z"
