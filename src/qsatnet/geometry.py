"""Station geometry, visibility, elevation and slant range on a spherical Earth.

For a satellite at radius a and a station at radius r_g with radial unit vector u_g, let
p = r_sat . u_g (the projection of the satellite on the station's zenith). Then
d^2 = a^2 + r_g^2 - 2 r_g p and sin E = (p - r_g) / d, so for E_min >= 0 the test E >= E_min is
q = p - r_g >= 0 and q^2 >= sin^2 E_min d^2, exact at any satellite radius (the non-circular
orbits of SGP4). Since sin E grows with p, at a fixed radius a the test is the projection
threshold p >= p*_g(a) of :func:`projection_threshold_km`: the visibility pass of circular orbits
(one threshold row per altitude) needs one dot product and one comparison per (sample,
satellite, station), and no trigonometry.
"""

from __future__ import annotations

import numba
import numpy as np

from qsatnet import constants as C


def station_ecef_km(lat_deg: np.ndarray, lon_deg: np.ndarray, altitude_m: np.ndarray | None = None):
    """Earth-fixed station positions on the spherical Earth.

    Args:
        lat_deg, lon_deg: ``(n_sta,)`` geocentric latitude and longitude, deg.
        altitude_m: ``(n_sta,)`` height above the sphere, m (zeros if None).

    Returns:
        ``(unit, radius_km)``: ``(n_sta, 3)`` radial unit vectors and ``(n_sta,)`` radii, km.
    """
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    unit = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=-1)
    alt_km = np.zeros_like(lat) if altitude_m is None else np.asarray(altitude_m, float) * 1e-3
    return unit, C.EARTH_RADIUS_KM + alt_km


def projection_threshold_km(orbit_radius_km: float, station_radius_km: np.ndarray, min_elevation_rad: float):
    """Smallest projection p = r_sat . u_g at which the elevation reaches ``min_elevation_rad``.

    Solves (p - r)^2 = sin^2 E (a^2 + r^2 - 2 r p) for p > r:
    with q = p - r, q = -r s^2 + sqrt(r^2 s^4 + s^2 (a^2 - r^2)), s = sin E_min.

    Returns:
        ``(n_sta,)`` thresholds, km.
    """
    r = np.asarray(station_radius_km, dtype=float)
    s2 = np.sin(min_elevation_rad) ** 2
    a = orbit_radius_km
    q = -r * s2 + np.sqrt(r**2 * s2**2 + s2 * (a**2 - r**2))
    return r + q


def elevation_and_range(p_km: np.ndarray, orbit_radius_km, station_radius_km: np.ndarray):
    """Elevation and slant range from the zenith projection p.

    Args:
        p_km: ``(...)`` projections r_sat . u_g, km.
        orbit_radius_km: satellite distances from the Earth's centre, km (a number or an
            array that broadcasts with p).
        station_radius_km: ``(...)`` station distance from the centre, km (broadcasts with p).

    Returns:
        ``(elevation_rad, slant_km)``, each shaped like ``p_km``.
    """
    r = station_radius_km
    d = np.sqrt(orbit_radius_km**2 + r**2 - 2.0 * r * p_km)
    return np.arcsin(np.clip((p_km - r) / d, -1.0, 1.0)), d


def slant_range_km(elevation_rad, altitude_km: float, earth_radius_km: float = C.EARTH_RADIUS_KM):
    """Closed form d(E) = sqrt((R+h)^2 - R^2 cos^2 E) - R sin E (SPEC.md s.1), km."""
    r = earth_radius_km
    return np.sqrt((r + altitude_km) ** 2 - (r * np.cos(elevation_rad)) ** 2) - r * np.sin(elevation_rad)


# Samples that share one list of candidate stations per satellite in the visibility pass.
_VISIBLE_WINDOW = 6
# Added to the radius of a window's candidate cap, rad: far above the rounding of its angles.
_CAP_MARGIN_RAD = 1e-6


@numba.njit(cache=True, nogil=True)
def _visible_pass(sat_ecef_km, sta_unit, sta_radius, sin2_min, p_min, group, lat_order,
                  lat_sorted, band_rad, capacity):
    # Samples are taken in windows of _VISIBLE_WINDOW. Per window and satellite, the candidate
    # stations are those within band + delta of the satellite's direction at the window's middle
    # sample, delta being the widest angle the satellite moves from there within the window: a
    # station that sees it at any sample of the window is within band of it then (band bounds
    # the Earth-central angle of visibility), so within band + delta of the middle. They are
    # found in the latitude strip of that radius (bisection in the sorted latitudes) and kept in
    # station order, so each (t, s) group is written sorted by station index. The output grows
    # by doubling. A satellite of radius group k >= 0 is tested against the thresholds
    # p_min[k]; group -1 (a radius that changes with time) by the exact quadratic test.
    n_t, n_s = sat_ecef_km.shape[0], sat_ecef_km.shape[1]
    n_g = lat_order.shape[0]
    capacity = max(capacity, 16)
    t_idx = np.empty(capacity, np.int32)
    s_idx = np.empty(capacity, np.int32)
    g_idx = np.empty(capacity, np.int32)
    p_out = np.empty(capacity, np.float64)
    # candidates of satellite s in the current window: cand[cstart[s]:cstart[s + 1]]
    cstart = np.zeros(n_s + 1, np.int64)
    cand = np.empty(max(16, 4 * n_s), np.int64)
    k = 0
    for t0 in range(0, n_t, _VISIBLE_WINDOW):
        t1 = min(n_t, t0 + _VISIBLE_WINDOW)
        tm = (t0 + t1 - 1) // 2
        nc = 0
        for s in range(n_s):
            cstart[s] = nc
            xm, ym, zm = sat_ecef_km[tm, s, 0], sat_ecef_km[tm, s, 1], sat_ecef_km[tm, s, 2]
            am = np.sqrt(xm * xm + ym * ym + zm * zm)
            xm, ym, zm = xm / am, ym / am, zm / am
            cos_delta = 1.0
            for t in range(t0, t1):
                x, y, z = sat_ecef_km[t, s, 0], sat_ecef_km[t, s, 1], sat_ecef_km[t, s, 2]
                c = (x * xm + y * ym + z * zm) / np.sqrt(x * x + y * y + z * z)
                cos_delta = min(cos_delta, c)
            radius = band_rad + np.arccos(max(-1.0, cos_delta)) + _CAP_MARGIN_RAD
            if radius >= np.pi:
                lo, hi, cos_r = 0, n_g, -2.0
            else:
                lat = np.arcsin(min(1.0, max(-1.0, zm)))
                lo = np.searchsorted(lat_sorted, lat - radius)
                hi = np.searchsorted(lat_sorted, lat + radius, side="right")
                cos_r = np.cos(radius)
            if nc + (hi - lo) > cand.shape[0]:
                cand = _grown(cand, 2 * cand.shape[0] + (hi - lo), nc)
            first = nc
            for q in range(lo, hi):
                g = lat_order[q]
                if xm * sta_unit[g, 0] + ym * sta_unit[g, 1] + zm * sta_unit[g, 2] < cos_r:
                    continue
                # insertion keeps the candidates sorted by station index
                m = nc
                while m > first and cand[m - 1] > g:
                    cand[m] = cand[m - 1]
                    m -= 1
                cand[m] = g
                nc += 1
        cstart[n_s] = nc
        for t in range(t0, t1):
            for s in range(n_s):
                x, y, z = sat_ecef_km[t, s, 0], sat_ecef_km[t, s, 1], sat_ecef_km[t, s, 2]
                a2 = x * x + y * y + z * z
                c0, c1 = cstart[s], cstart[s + 1]
                if k + (c1 - c0) > capacity:
                    capacity = 2 * capacity + (c1 - c0)
                    t_idx = _grown(t_idx, capacity, k)
                    s_idx = _grown(s_idx, capacity, k)
                    g_idx = _grown(g_idx, capacity, k)
                    p_out = _grown(p_out, capacity, k)
                row = group[s]
                for q in range(c0, c1):
                    g = cand[q]
                    p = x * sta_unit[g, 0] + y * sta_unit[g, 1] + z * sta_unit[g, 2]
                    if row >= 0:
                        if p < p_min[row, g]:
                            continue
                    elif not _sees(p, sta_radius[g], a2, sin2_min):
                        continue
                    g_idx[k] = g
                    p_out[k] = p
                    t_idx[k] = t
                    s_idx[k] = s
                    k += 1
    return t_idx[:k].copy(), s_idx[:k].copy(), g_idx[:k].copy(), p_out[:k].copy()


@numba.njit(cache=True, nogil=True, inline="always")
def _sees(p, r, a2, sin2_min):
    # E >= E_min for a satellite at squared radius a2: q = p - r >= 0, q^2 >= sin^2 E_min d^2
    above = p - r
    return above >= 0.0 and above * above >= sin2_min * (a2 + r * r - 2.0 * r * p)


@numba.njit(cache=True, nogil=True)
def _grown(a, capacity, k):
    b = np.empty(capacity, a.dtype)
    b[:k] = a[:k]
    return b


def visible_triples(sat_ecef_km: np.ndarray, sta_unit: np.ndarray, sta_radius_km: np.ndarray,
                    min_elevation_rad: float, orbit_radius_km: np.ndarray | None = None):
    """Every (sample, satellite, station) with elevation >= ``min_elevation_rad`` (in [0, pi/2)).

    Args:
        sat_ecef_km: ``(n_time, n_sat, 3)`` Earth-fixed satellite positions, km.
        sta_unit: ``(n_sta, 3)`` station radial unit vectors.
        sta_radius_km: ``(n_sta,)`` station distances from the Earth's centre, km.
        min_elevation_rad: the elevation threshold.
        orbit_radius_km: ``(n_sat,)`` each satellite's constant distance from the centre (circular
            orbits): the test is then the projection threshold of its radius, one comparison per
            station. None: radii that change with time, tested exactly at every sample.

    Returns:
        ``(t_idx, s_idx, g_idx, p_km)``, each ``(n_vis,)``, sorted by (t, s, g).
    """
    sat = np.ascontiguousarray(sat_ecef_km, dtype=np.float64)
    unit = np.ascontiguousarray(sta_unit, dtype=np.float64)
    radius = np.ascontiguousarray(sta_radius_km, dtype=np.float64)
    n_sat = sat.shape[1] if sat.ndim == 3 else 0
    if orbit_radius_km is None:
        radii, group = np.zeros(0), np.full(n_sat, -1, np.int64)
        a_max = float(np.sqrt(np.max(np.einsum("tsk,tsk->ts", sat, sat)))) if sat.size else 1.0
    else:
        radii, group = np.unique(np.asarray(orbit_radius_km, dtype=np.float64), return_inverse=True)
        group = group.astype(np.int64)
        a_max = float(radii[-1]) if radii.size else 1.0
    p_min = np.array([projection_threshold_km(a, radius, min_elevation_rad) for a in radii])
    p_min = p_min.reshape(radii.size, radius.shape[0])
    lat = np.arcsin(np.clip(unit[:, 2], -1.0, 1.0))
    order = np.argsort(lat, kind="stable").astype(np.int64)
    lat_sorted = lat[order]
    # Widest Earth-central angle at which any station still sees the highest satellite (the
    # angle grows with the radius), plus a margin.
    band = 0.0
    if radius.size:
        top = projection_threshold_km(a_max, radius, min_elevation_rad)
        band = float(np.max(np.arccos(np.clip(top / a_max, -1.0, 1.0)))) + 1e-9
    # A first guess at the output size: a few visible stations per satellite and sample.
    capacity = 4 * sat.shape[0] * n_sat
    sin2 = float(np.sin(min_elevation_rad) ** 2)
    return _visible_pass(sat, unit, radius, sin2, p_min, group, order, lat_sorted, band, capacity)


def elevation_reference_rad(sat_ecef_km: np.ndarray, sta_ecef_km: np.ndarray):
    """Slow, direct reference: elevation and range from the line-of-sight vector.

    Args:
        sat_ecef_km: ``(..., 3)`` satellite positions; sta_ecef_km: ``(..., 3)`` station positions.

    Returns:
        ``(elevation_rad, slant_km)``: E = pi/2 - angle(line of sight, local zenith).
    """
    los = sat_ecef_km - sta_ecef_km
    d = np.linalg.norm(los, axis=-1)
    zenith = sta_ecef_km / np.linalg.norm(sta_ecef_km, axis=-1, keepdims=True)
    cos_zenith_angle = np.sum(los * zenith, axis=-1) / d
    return np.pi / 2 - np.arccos(np.clip(cos_zenith_angle, -1, 1)), d


# Satellites of different planes closer than this at a sample are a close approach (SPEC.md s.11).
CLOSE_APPROACH_KM = 1.0


# The sweep direction: a generic unit vector, so that satellites that share a coordinate (the
# same z in planes of one inclination and phase, say) still spread out along it.
_SWEEP = np.array([0.2672612419124244, 0.5345224838248488, 0.8017837257372732])  # (1, 2, 3)/sqrt(14)


@numba.njit(cache=True, nogil=True)
def _close_pass(sat_km, plane, limit_km, sweep):
    # Per sample: satellites sorted by their projection w on the sweep direction, then each
    # compared with those after it within the limit in w (a necessary condition), so a sample
    # costs a sort and a few comparisons. The sort is an insertion sort from the previous sample's
    # order, which is nearly sorted already (a full sort at the first sample) (0.25 s for a day of 1,584 satellites, where a fresh
    # argsort per sample took 0.59 s).
    n_t, n_s = sat_km.shape[0], sat_km.shape[1]
    count = 0
    first_t, first_i, first_j, first_d = -1, -1, -1, 0.0
    limit2 = limit_km * limit_km
    order = np.arange(n_s)
    w = np.empty(n_s)
    for t in range(n_t):
        for i in range(n_s):
            w[i] = (sweep[0] * sat_km[t, i, 0] + sweep[1] * sat_km[t, i, 1]
                    + sweep[2] * sat_km[t, i, 2])
        if t == 0:
            order = np.argsort(w)
        for q in range(1, n_s):
            i = order[q]
            m = q
            while m > 0 and w[order[m - 1]] > w[i]:
                order[m] = order[m - 1]
                m -= 1
            order[m] = i
        for q in range(n_s):
            i = order[q]
            for m in range(q + 1, n_s):
                j = order[m]
                if w[j] - w[i] > limit_km:
                    break
                if plane[i] == plane[j]:
                    continue
                dx = sat_km[t, j, 0] - sat_km[t, i, 0]
                dy = sat_km[t, j, 1] - sat_km[t, i, 1]
                dz = sat_km[t, j, 2] - sat_km[t, i, 2]
                d2 = dx * dx + dy * dy + dz * dz
                if d2 < limit2:
                    if count == 0 or t == first_t and (min(i, j), max(i, j)) < (first_i, first_j):
                        first_t, first_i, first_j, first_d = t, min(i, j), max(i, j), np.sqrt(d2)
                    count += 1
    return count, first_t, first_i, first_j, first_d


def close_approaches(sat_km: np.ndarray, plane: np.ndarray, limit_km: float = CLOSE_APPROACH_KM):
    """Pairs of satellites of different planes closer than ``limit_km`` at a sample.

    Args:
        sat_km: ``(n_time, n_sat, 3)`` positions (any frame), km.
        plane: ``(n_sat,)`` plane of each satellite.
        limit_km: the distance below which two satellites count.

    Returns:
        ``(count, first)``: the (sample, pair) instances, and the first of them (earliest sample,
        then lowest satellite indices) as ``(sample, sat_i, sat_j, distance_km)``, or None.
    """
    sat = np.ascontiguousarray(sat_km, dtype=np.float64)
    if sat.shape[1] < 2 or np.unique(plane).size < 2:
        return 0, None
    count, t, i, j, d = _close_pass(
        sat, np.ascontiguousarray(plane, dtype=np.int64), float(limit_km), _SWEEP
    )
    return int(count), (None if count == 0 else (int(t), int(i), int(j), float(d)))
