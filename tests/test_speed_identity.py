"""Fast paths against the slow ones they replace, equal bit for bit (not within a tolerance).

- the windowed visibility pass against the projection test of every (sample, satellite,
  station), written as the same products in NumPy;
- the fractional start's searches, which move the potentials once at their end, against the
  step-by-step Hungarian search of Crouse (2016) that updates them at every dual step;
- the compiled circular-orbit positions against the NumPy expressions they fuse.
"""

import numpy as np
import pytest

from qsatnet.geometry import projection_threshold_km, station_ecef_km, visible_triples
from qsatnet.matching import fractional
from qsatnet.orbits import Constellation, _to_ecef
from qsatnet.scenario import OrbitPlane


def _stations(rng, n):
    lat = np.degrees(np.arcsin(rng.uniform(-1, 1, n)))
    return station_ecef_km(lat, rng.uniform(-180, 180, n), rng.uniform(0, 3000, n))


@pytest.mark.parametrize("seed", range(3))
def test_windowed_visibility_equals_every_projection_test(seed):
    rng = np.random.default_rng(seed)
    # polar and retrograde planes at very different altitudes, a low and a high threshold
    planes = [OrbitPlane(float(i), 9, float(r), float(h), float(f)) for i, r, h, f in zip(
        (90.0, 97.5, 142.0, rng.uniform(0, 180)), rng.uniform(0, 360, 4),
        (400.0, 550.0, 1200.0, 8000.0), rng.uniform(0, 50, 4))]
    c = Constellation.from_planes(planes, 550.0)
    unit, radius = _stations(rng, 80)
    sat = c.positions_ecef_km(np.arange(0, 7000, 30.0) + rng.uniform(0, 30))
    for e_min in np.radians([5.0, 20.0, 60.0]):
        got = visible_triples(sat, unit, radius, e_min, c.semi_major_axis_km)
        # reference: the threshold of each satellite's radius, for every (t, s, g)
        p = (sat[:, :, None, 0] * unit[None, None, :, 0] + sat[:, :, None, 1] * unit[None, None, :, 1]
             + sat[:, :, None, 2] * unit[None, None, :, 2])
        p_min = np.stack([projection_threshold_km(a, radius, e_min) for a in c.semi_major_axis_km])
        t_i, s_i, g_i = np.nonzero(p >= p_min[None, :, :])
        assert t_i.size > 50
        for a, b in zip(got, (t_i, s_i, g_i, p[t_i, s_i, g_i])):
            np.testing.assert_array_equal(a, b)


def _assignment_step_by_step(n, wint):
    """Crouse's shortest-augmenting-path search, the potentials moved at every dual step."""
    asg = fractional._new_assignment(n, wint)
    fractional._greedy_start(n, wint, asg)
    cost, pu, pv, row_of, way = asg.cost, asg.pu, asg.pv, asg.row_of, asg.way
    inf = int(fractional._INF)
    for i in range(1, n + 1):
        if asg.col_of[i] != 0:
            continue
        row_of[0] = i
        j0 = 0
        minv = [inf] * (n + 1)
        used = [False] * (n + 1)
        while True:
            used[j0] = True
            i0 = row_of[j0]
            delta, j1 = inf, 0
            for j in range(1, n + 1):
                if used[j]:
                    continue
                cur = int(cost[i0, j]) - int(pu[i0]) - int(pv[j])
                if cur < minv[j]:
                    minv[j] = cur
                    way[j] = j0
                if minv[j] < delta:
                    delta, j1 = minv[j], j
            for j in range(n + 1):
                if used[j]:
                    pu[row_of[j]] += delta
                    pv[j] -= delta
                else:
                    minv[j] -= delta
            j0 = j1
            if row_of[j0] == 0:
                break
        while j0:
            j1 = way[j0]
            row_of[j0] = row_of[j1]
            j0 = j1
    sigma = np.empty(n, np.int64)
    for j in range(1, n + 1):
        sigma[row_of[j] - 1] = j - 1
    return sigma, np.array([-(pu[u] + pv[u]) // 2 for u in range(1, n + 1)], np.int64)


@pytest.mark.parametrize("seed", range(6))
def test_fractional_start_equals_step_by_step_search(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 40))
    w = 2 * rng.integers(1, 2**20 if seed % 2 else 4, (n, n))  # few values: many ties
    w = np.triu(w * (rng.uniform(size=(n, n)) < rng.uniform(0.2, 0.9)), 1)
    w = (w + w.T).astype(np.int64)
    sigma, lab = fractional.fractional_start(n, w)
    ref_sigma, ref_lab = _assignment_step_by_step(n, w)
    np.testing.assert_array_equal(sigma, ref_sigma)
    np.testing.assert_array_equal(lab, ref_lab)


@pytest.mark.parametrize("j2", [False, True])
def test_compiled_positions_equal_the_array_expressions(j2):
    rng = np.random.default_rng(7)
    planes = [OrbitPlane(53.0, 11, 30.0, 900.0, 5.0), OrbitPlane(142.0, 6)]
    c = Constellation.from_planes(planes, 550.0, greenwich0_rad=1.3)
    t = rng.uniform(0, 86400, 50)
    tt = t[:, None]
    u = c.u0_rad + c.mean_motion_rad_per_s * tt
    raan = c.raan_rad + c.raan_rate_rad_per_s() * tt if j2 else c.raan_rad
    cu, su, co, so = np.cos(u), np.sin(u), np.cos(raan), np.sin(raan)
    ci, si, a = np.cos(c.inclination_rad), np.sin(c.inclination_rad), c.semi_major_axis_km
    eci = np.empty(u.shape + (3,))
    eci[..., 0] = a * (cu * co - su * ci * so)
    eci[..., 1] = a * (cu * so + su * ci * co)
    eci[..., 2] = a * (su * si)
    np.testing.assert_array_equal(c.positions_eci_km(t, j2), eci)
    ecef = _to_ecef(eci.copy(), tt, c.greenwich0_rad)
    np.testing.assert_array_equal(c.positions_ecef_km(t, j2), ecef)
    s = rng.integers(0, c.n_satellites, 50)
    np.testing.assert_array_equal(c.positions_ecef_at_km(t, s, j2), ecef[np.arange(50), s])
