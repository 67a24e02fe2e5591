"""Candidate links against the source model's reference, and the CandidateLinks record.

Reference: :func:`qsatnet.source.success_and_fidelity_reference` (the heralded state built
literally, SPEC.md section 4) at transmissivities from an elevation and range computed here
from the satellite and station positions; visibility is elevation >= min_elevation_deg.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from qsatnet import source
from qsatnet.candidates import CandidateLinks, candidate_links, source_model
from qsatnet.errors import QsatnetError
from qsatnet.link import transmissivity
from qsatnet.orbits import Constellation, time_grid_s
from qsatnet.scenario import OrbitPlane, Scenario
from qsatnet.stations import Stations

rate_tol = 1e-9  # relative: both paths evaluate the same polynomial model in float64

# One plane over four stations close enough to share satellites (western Europe).
STATIONS = Stations(("Paris", "Munich", "Milan", "London"), [48.9, 48.1, 45.5, 51.5],
                    [2.35, 11.6, 9.2, -0.13])
DAY = Scenario(orbits=(OrbitPlane(53.0, 8, 10.0),), step_s=120.0, epoch="none", sky="night-all-day")


def _elevation_and_range(sat_km, sta_km):
    los = sat_km - sta_km
    rng = np.linalg.norm(los, axis=-1)
    up = sta_km / np.linalg.norm(sta_km, axis=-1, keepdims=True)
    return np.arcsin(np.sum(los * up, axis=-1) / rng), rng


def _station_km(stations, earth_radius_km=6371.0):
    lat, lon = np.radians(stations.lat_deg), np.radians(stations.lon_deg)
    r = earth_radius_km + stations.altitude_m / 1e3
    return r[:, None] * np.stack(
        [np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=1
    )


def _reference_links(sc, stations):
    """Every visible (t, sat, a < b) with its reference rate and fidelity."""
    const = Constellation.from_planes(sc.orbits, sc.altitude_km)
    t_s = time_grid_s(sc.duration_s, sc.step_s)
    sat = const.positions_ecef_km(t_s, sc.j2)  # (n_t, n_sat, 3)
    sta = _station_km(stations)
    elev, rng = _elevation_and_range(sat[:, :, None, :], sta[None, None, :, :])
    eta = transmissivity(elev, rng, sc)
    seen = elev >= np.radians(sc.min_elevation_deg)
    p_dark = source.dark_click_probability(
        sc.sky_radiance_uw_per_cm2_sr_nm * 1e-6 / 1e-4 / 1e-9, sc.fov_sr, sc.rx_radius_m,
        sc.filter_bandwidth_nm * 1e-9, sc.detection_window_ns * 1e-9, sc.wavelength_nm * 1e-9,
    )
    amp = source.fock_amplitudes(sc.mean_photon_number, sc.amplitude_normalization)
    out = {}
    n = len(stations)
    for t, s in zip(*np.nonzero(seen.sum(axis=2) >= 2)):
        for a in range(n):
            for b in range(a + 1, n):
                if seen[t, s, a] and seen[t, s, b]:
                    p, f = source.success_and_fidelity_reference(
                        eta[t, s, a], eta[t, s, b], p_dark, amp
                    )
                    out[(t, s, a, b)] = (sc.repetition_rate_hz * p, f)
    return out


def _keyed(links):
    t = links.sample_of_link()
    return {
        (int(t[i]), int(links.sat[i]), int(links.sta_a[i]), int(links.sta_b[i])): float(
            links.rate_epr_per_s[i]
        )
        for i in range(links.n_links)
    }


@pytest.fixture(scope="module")
def reference():
    return _reference_links(DAY.replace(min_rate_epr_per_s=0.0), STATIONS)


def test_rates_and_rate_threshold_equal_the_reference(reference):
    rates = np.array([r for r, _ in reference.values()])
    assert len(reference) > 50
    threshold = float(np.median(rates))  # half the visible links fall below it
    sc = DAY.replace(min_rate_epr_per_s=threshold)
    got = _keyed(candidate_links(sc, STATIONS, time_grid_s(sc.duration_s, sc.step_s)))
    expect = {k: r for k, (r, _) in reference.items() if r >= threshold}
    assert 0 < len(expect) < len(reference)
    assert set(got) == set(expect)
    keys = sorted(expect)
    assert_allclose([got[k] for k in keys], [expect[k] for k in keys], rtol=rate_tol)


def test_fidelity_filter_equals_the_reference(reference):
    fid = np.array([f for _, f in reference.values()])
    threshold = float(np.median(fid))
    sc = DAY.replace(min_rate_epr_per_s=1.0, min_fidelity=threshold)
    got = _keyed(candidate_links(sc, STATIONS, time_grid_s(sc.duration_s, sc.step_s)))
    expect = {k for k, (r, f) in reference.items() if f >= threshold and r >= 1.0}
    assert 0 < len(expect) < len(reference)
    near = {k for k, (_, f) in reference.items() if abs(f - threshold) < 1e-12}
    assert set(got) - near == expect - near


def test_source_model_is_the_scenario_model():
    model = source_model(DAY)
    assert isinstance(model, source.SourceModel)
    assert model is source_model(DAY.replace(step_s=60.0))  # cached on the source fields only
    assert model.repetition_rate_hz == DAY.repetition_rate_hz


def test_candidate_links_validate_once_and_slice_whole_samples():
    offsets = np.array([0, 2, 2, 3])
    links = CandidateLinks(offsets, [0, 1, 1], [0, 0, 1], [1, 2, 2], [5.0, 4.0, 3.0], 2, 3)
    assert links.sat.dtype == np.int32 and links.offsets.dtype == np.int64
    np.testing.assert_array_equal(links.sample_of_link(), [0, 0, 2])
    np.testing.assert_array_equal(links.sample_of_link(np.array([2, 1, 0])), [2, 0, 0])
    part = links.samples(1, 3)
    np.testing.assert_array_equal(part.offsets, [0, 0, 1])
    np.testing.assert_array_equal(part.rate_epr_per_s, [3.0])
    assert links.samples(0, 3) is links
    with pytest.raises(QsatnetError, match="satellite indices"):
        CandidateLinks(offsets, [0, 1, 2], [0, 0, 1], [1, 2, 2], [5.0, 4.0, 3.0], 2, 3)
    with pytest.raises(QsatnetError, match="offsets must rise"):
        CandidateLinks([0, 2], [0, 1, 1], [0, 0, 1], [1, 2, 2], [5.0, 4.0, 3.0], 2, 3)
