"""Candidate links: every (satellite, station pair) that could carry pairs at a sample.

This is where a scenario's configuration units become SI for the link and source models, and
where the one source model of a scenario is built (:func:`source_model`). A link is a candidate
when both stations see the satellite above the minimum elevation, its rate reaches
``min_rate_epr_per_s`` and its fidelity ``min_fidelity`` (SPEC.md sections 2-4), and the sky
allows it (SPEC.md s.10): under ``night-only`` both stations are dark (the Sun at or below
``sun_max_elevation_deg``); under ``radiance`` the link's P_d is the larger of its two stations',
each from the Sun's elevation there.

The links of many samples are held in CSR form by :class:`CandidateLinks`, the input of every
scheduler (:mod:`qsatnet.schedule`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np

from qsatnet import link, sky, source
from qsatnet.errors import QsatnetError
from qsatnet.geometry import (
    elevation_and_range,
    station_ecef_km,
    visible_triples,
)
from qsatnet.orbits import Constellation
from qsatnet.scenario import Scenario
from qsatnet.stations import Stations

# Configuration units -> SI.
_NM = 1e-9  # m
_NS = 1e-9  # s


@dataclass(frozen=True)
class CandidateLinks:
    """The candidate links of ``n_samples`` samples, in CSR form; validated when built.

    Within a sample, links are sorted by ``(sat, sta_a, sta_b)`` and each triple appears once
    (the schedulers rely on it for their tie-breaking, and do not check it).

    Attributes:
        offsets: ``(n_samples + 1,)`` int64; the links of sample ``t`` are the indices
            ``offsets[t]:offsets[t + 1]`` of the arrays below.
        sat: ``(n_links,)`` int32 satellite index in ``[0, n_sat)``.
        sta_a: ``(n_links,)`` int32 first station, ``sta_a < sta_b``.
        sta_b: ``(n_links,)`` int32 second station, in ``[0, n_sta)``.
        rate_epr_per_s: ``(n_links,)`` float64 link rate, pairs/s, > 0.
        n_sat: number of satellites.
        n_sta: number of stations.

    Raises:
        QsatnetError: malformed arrays, with the offending values.
    """

    offsets: np.ndarray
    sat: np.ndarray
    sta_a: np.ndarray
    sta_b: np.ndarray
    rate_epr_per_s: np.ndarray
    n_sat: int
    n_sta: int

    def __post_init__(self) -> None:
        for name, dtype in (
            ("offsets", np.int64),
            ("sat", np.int32),
            ("sta_a", np.int32),
            ("sta_b", np.int32),
            ("rate_epr_per_s", np.float64),
        ):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=dtype))
        object.__setattr__(self, "n_sat", int(self.n_sat))
        object.__setattr__(self, "n_sta", int(self.n_sta))
        self._check_layout()
        self._check_values()

    def _check_layout(self) -> None:
        offsets, n_links = self.offsets, self.sat.shape[0]
        if offsets.ndim != 1 or offsets.shape[0] < 1:
            raise QsatnetError(
                f"offsets must be a 1-D array of n_samples + 1 entries, got {offsets.shape}"
            )
        if not (self.sta_a.shape == self.sta_b.shape == self.rate_epr_per_s.shape == (n_links,)):
            raise QsatnetError(
                "sat, sta_a, sta_b and rate must be 1-D arrays of one length, got shapes "
                f"{self.sat.shape}, {self.sta_a.shape}, {self.sta_b.shape}, "
                f"{self.rate_epr_per_s.shape}"
            )
        if offsets[0] != 0 or offsets[-1] != n_links or np.any(np.diff(offsets) < 0):
            raise QsatnetError(
                f"offsets must rise from 0 to n_links = {n_links}; got {offsets[0]} .. {offsets[-1]}"
            )

    def _check_values(self) -> None:
        if not self.sat.shape[0]:
            return
        sat, sta_a, sta_b, rate = self.sat, self.sta_a, self.sta_b, self.rate_epr_per_s
        if sat.min() < 0 or sat.max() >= self.n_sat:
            raise QsatnetError(
                f"satellite indices must lie in [0, {self.n_sat}); got {sat.min()}..{sat.max()}"
            )
        if sta_a.min() < 0 or sta_b.max() >= self.n_sta or np.any(sta_a >= sta_b):
            raise QsatnetError(
                f"station indices must satisfy 0 <= sta_a < sta_b < n_sta = {self.n_sta}"
            )
        if not rate.min() > 0.0:
            raise QsatnetError(f"rates must be > 0 pairs/s; got min {rate.min()}")

    @property
    def n_samples(self) -> int:
        return self.offsets.shape[0] - 1

    @property
    def n_links(self) -> int:
        return self.sat.shape[0]

    def arrays(self) -> tuple:
        """``(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta)``: the schedulers' arguments."""
        return (
            self.offsets, self.sat, self.sta_a, self.sta_b, self.rate_epr_per_s,
            self.n_sat, self.n_sta,
        )

    def sample_of_link(self, index: np.ndarray | None = None) -> np.ndarray:
        """Sample index of the links ``index`` (``(k,)`` link indices), or of every link.

        Returns:
            ``(k,)`` or ``(n_links,)`` int64 sample indices.
        """
        if index is None:
            return np.repeat(np.arange(self.n_samples, dtype=np.int64), np.diff(self.offsets))
        return np.searchsorted(self.offsets, index, side="right") - 1

    def samples(self, lo: int, hi: int) -> CandidateLinks:
        """The links of samples ``lo:hi`` (a part of valid links is valid: not checked again)."""
        if lo == 0 and hi == self.n_samples:
            return self
        sl = slice(self.offsets[lo], self.offsets[hi])
        part = object.__new__(CandidateLinks)
        for name, value in (
            ("offsets", self.offsets[lo : hi + 1] - self.offsets[lo]),
            ("sat", self.sat[sl]),
            ("sta_a", self.sta_a[sl]),
            ("sta_b", self.sta_b[sl]),
            ("rate_epr_per_s", self.rate_epr_per_s[sl]),
            ("n_sat", self.n_sat),
            ("n_sta", self.n_sta),
        ):
            object.__setattr__(part, name, value)
        return part


def source_model(scenario: Scenario) -> source.SourceModel:
    """The scenario's source and detector model (cached: the enumeration takes ~2 ms, and every
    chunk of every simulated day needs it)."""
    return _source_model_of(
        scenario.sky_radiance_uw_per_cm2_sr_nm,
        scenario.fov_sr,
        scenario.rx_radius_m,
        scenario.filter_bandwidth_nm,
        scenario.detection_window_ns,
        scenario.wavelength_nm,
        scenario.mean_photon_number,
        scenario.amplitude_normalization,
        scenario.repetition_rate_hz,
        scenario.click_model,
    )


@dataclass(frozen=True)
class RadianceModel:
    """The ``radiance`` sky's source model: P_d at night and by day, and the pair polynomials in
    P_d (:func:`qsatnet.source.dark_polynomials`)."""

    p_dark_night: float
    p_dark_day: float
    succ3: np.ndarray
    phi3: np.ndarray

    def p_dark(self, sun_elevation_sine: np.ndarray) -> np.ndarray:
        """P_d of stations whose Sun elevation has these sines (:func:`sky.dark_click_probabilities`)."""
        return sky.dark_click_probabilities(
            np.arcsin(np.clip(sun_elevation_sine, -1.0, 1.0)), self.p_dark_night, self.p_dark_day
        )


def radiance_model(scenario: Scenario) -> RadianceModel:
    """The scenario's :class:`RadianceModel` (cached like :func:`source_model`)."""
    night = source_model(scenario)
    p_day = _p_dark_of(
        scenario.day_sky_radiance_uw_per_cm2_sr_nm, scenario.fov_sr, scenario.rx_radius_m,
        scenario.filter_bandwidth_nm, scenario.detection_window_ns, scenario.wavelength_nm,
    )
    succ3, phi3 = _dark_polynomials_of(
        scenario.mean_photon_number, scenario.amplitude_normalization, scenario.click_model
    )
    return RadianceModel(night.p_dark, p_day, succ3, phi3)


@lru_cache(maxsize=16)
def _dark_polynomials_of(
    mu: float, normalization: str, click_model: str
) -> tuple[np.ndarray, np.ndarray]:
    succ3, phi3 = source.dark_polynomials(source.fock_amplitudes(mu, normalization), click_model)
    succ3.flags.writeable = False
    phi3.flags.writeable = False
    return succ3, phi3


def _p_dark_of(sky_radiance, fov_sr, rx_radius_m, filter_nm, window_ns, wavelength_nm) -> float:
    """P_d of a sky radiance in uW cm^-2 sr^-1 nm^-1 (SPEC.md s.4)."""
    return source.dark_click_probability(
        sky_radiance * 1e-6 / 1e-4 / 1e-9,  # uW cm^-2 sr^-1 nm^-1 -> W m^-2 sr^-1 m^-1
        fov_sr,
        rx_radius_m,
        filter_nm * _NM,
        window_ns * _NS,
        wavelength_nm * _NM,
    )


@lru_cache(maxsize=64)
def _source_model_of(
    sky_radiance, fov_sr, rx_radius_m, filter_nm, window_ns, wavelength_nm, mu, normalization,
    repetition_rate_hz, click_model,
) -> source.SourceModel:
    # The night sky: every station shares it, so the pair's larger P_d is that common value.
    p_dark = _p_dark_of(sky_radiance, fov_sr, rx_radius_m, filter_nm, window_ns, wavelength_nm)
    return source.SourceModel.from_parameters(
        mu, normalization, p_dark, repetition_rate_hz, click_model
    )


@numba.njit(cache=True, nogil=True)
def _group_starts(t_idx, s_idx):
    n = t_idx.shape[0]
    starts = [0]
    for k in range(1, n):
        if t_idx[k] != t_idx[k - 1] or s_idx[k] != s_idx[k - 1]:
            starts.append(k)
    starts.append(n)
    return np.array(starts, np.int64)


@numba.njit(cache=True, nogil=True)
def _collapse(coeffs, x, row):
    """row[k] = sum_i coeffs[i, k] x^i (Horner over i): a station's powers of eta folded once."""
    for c in range(coeffs.shape[1]):
        acc = 0.0
        for d in range(coeffs.shape[0] - 1, -1, -1):
            acc = acc * x + coeffs[d, c]
        row[c] = acc


@numba.njit(cache=True, nogil=True)
def _horner(row, y):
    """sum_k row[k] y^k."""
    acc = 0.0
    for c in range(row.shape[0] - 1, -1, -1):
        acc = acc * y + row[c]
    return acc


@numba.njit(cache=True, nogil=True)
def _in_dark(rows3, y, p):
    """(1 - p)^2 sum_d p^d sum_k rows3[d, k] y^k: a table of
    :func:`qsatnet.source.dark_polynomials`, its station's powers folded, at P_d = p."""
    w = (1.0 - p) * (1.0 - p)
    return w * (_horner(rows3[0], y) + p * (_horner(rows3[1], y) + p * _horner(rows3[2], y)))


@numba.njit(cache=True, nogil=True)
def link_errors(succ3, zerr3, xcoh3, eta_a, eta_b, p_dark):
    """The QBERs (e_Z, e_X) of links from the tables of
    :func:`qsatnet.source.dark_state_polynomials` (one pass, the compiled twin of
    :func:`qsatnet.source.evaluate_errors_dark`; NaN where nothing is heralded).

    Args:
        succ3, zerr3, xcoh3: ``(3, 5, 5)`` tables.
        eta_a, eta_b, p_dark: ``(n,)`` float64 transmissivities and P_d of the links.

    Returns:
        ``(e_z, e_x)``: ``(n,)`` float64 each.
    """
    n = eta_a.shape[0]
    e_z, e_x = np.empty(n), np.empty(n)
    rows = np.empty((3, 3, succ3.shape[2]))
    for q in range(n):
        for d in range(3):
            _collapse(succ3[d], eta_a[q], rows[0, d])
            _collapse(zerr3[d], eta_a[q], rows[1, d])
            _collapse(xcoh3[d], eta_a[q], rows[2, d])
        tr = _in_dark(rows[0], eta_b[q], p_dark[q])
        if tr > 0.0:
            e_z[q] = _in_dark(rows[1], eta_b[q], p_dark[q]) / tr
            e_x[q] = 0.5 * (1.0 - 2.0 * _in_dark(rows[2], eta_b[q], p_dark[q]) / tr)
        else:
            e_z[q] = np.nan
            e_x[q] = np.nan
    return e_z, e_x


@numba.njit(cache=True, nogil=True)
def _pair_count(starts):
    total = 0
    for q in range(starts.shape[0] - 1):
        m = starts[q + 1] - starts[q]
        total += m * (m - 1) // 2
    return total


@numba.njit(cache=True, nogil=True)
def _link_arrays(total):
    """Room for ``total`` links: (sample, satellite, station a, station b, rate)."""
    return (np.empty(total, np.int32), np.empty(total, np.int32), np.empty(total, np.int32),
            np.empty(total, np.int32), np.empty(total, np.float64))


@numba.njit(cache=True, nogil=True)
def _build_links(starts, t_idx, s_idx, g_idx, eta, succ, phi, rep_hz, min_rate, min_fid):
    # Two passes (count, then fill) over the (sample, satellite) groups of visible stations.
    lt, ls, la, lb, lr = _link_arrays(_pair_count(starts))
    k = 0
    row_s = np.empty(succ.shape[1])
    row_f = np.empty(phi.shape[1])
    for q in range(starts.shape[0] - 1):
        lo, hi = starts[q], starts[q + 1]
        # the last station of a group has no partner after it: nothing to fold
        for i in range(lo, hi - 1):
            _collapse(succ, eta[i], row_s)
            if min_fid > 0.0:  # the overlap is only read against a fidelity floor
                _collapse(phi, eta[i], row_f)
            for j in range(i + 1, hi):
                p = _horner(row_s, eta[j])
                r = rep_hz * p
                if r < min_rate:
                    continue
                if min_fid > 0.0 and _horner(row_f, eta[j]) < min_fid * p:
                    continue
                lt[k] = t_idx[i]
                ls[k] = s_idx[i]
                la[k] = g_idx[i]
                lb[k] = g_idx[j]
                lr[k] = r
                k += 1
    return lt[:k], ls[:k], la[:k], lb[:k], lr[:k]


@numba.njit(cache=True, nogil=True)
def _build_links_radiance(starts, triples, eta, p_dark, night, dark3, p_night, limits):
    """:func:`_build_links` with a P_d per visible station: a link takes the larger of its two.

    ``triples`` is ``(t_idx, s_idx, g_idx)``, ``night`` the ``(succ, phi)`` of P_d = ``p_night``
    (used as is where the link's P_d is the night value, so a night link's rate is the one
    :func:`_build_links` gives, bit for bit), ``dark3`` the ``(succ3, phi3)`` of
    :func:`qsatnet.source.dark_polynomials`, ``limits`` ``(rep_hz, min_rate, min_fid)``.
    """
    t_idx, s_idx, g_idx = triples
    succ, phi = night
    succ3, phi3 = dark3
    rep_hz, min_rate, min_fid = limits
    lt, ls, la, lb, lr = _link_arrays(_pair_count(starts))
    k = 0
    row_s = np.empty(succ.shape[1])
    row_f = np.empty(phi.shape[1])
    rows3_s = np.empty((3, succ.shape[1]))
    rows3_f = np.empty((3, phi.shape[1]))
    for q in range(starts.shape[0] - 1):
        lo, hi = starts[q], starts[q + 1]
        # as in _build_links: the last station of a group has no partner, and the overlaps
        # are only read against a fidelity floor
        for i in range(lo, hi - 1):
            _collapse(succ, eta[i], row_s)
            for d in range(3):
                _collapse(succ3[d], eta[i], rows3_s[d])
            if min_fid > 0.0:
                _collapse(phi, eta[i], row_f)
                for d in range(3):
                    _collapse(phi3[d], eta[i], rows3_f[d])
            for j in range(i + 1, hi):
                p = max(p_dark[i], p_dark[j])
                night_link = p == p_night
                if night_link:
                    succ_p = _horner(row_s, eta[j])
                else:
                    succ_p = _in_dark(rows3_s, eta[j], p)
                r = rep_hz * succ_p
                if r < min_rate:
                    continue
                if min_fid > 0.0:
                    overlap = _horner(row_f, eta[j]) if night_link else _in_dark(rows3_f, eta[j], p)
                    if overlap < min_fid * succ_p:
                        continue
                lt[k] = t_idx[i]
                ls[k] = s_idx[i]
                la[k] = g_idx[i]
                lb[k] = g_idx[j]
                lr[k] = r
                k += 1
    return lt[:k], ls[:k], la[:k], lb[:k], lr[:k]


@numba.njit(cache=True, nogil=True)
def _best_pairs(starts, p_km, dark):
    """Per (sample, satellite) group, the two visible stations of highest elevation, of all and
    of the dark ones: ``(n_groups, 4)`` triple indices (best, second; dark best, dark second),
    -1 where a group has fewer such stations.

    The projection p = r_sat . u_g orders a satellite's stations by elevation (geometry.py), and
    a link's rate grows with both transmissivities, which grow with elevation: so these pairs
    are each group's best link, and its best link between dark stations.
    """
    n_groups = starts.shape[0] - 1
    out = np.full((n_groups, 4), -1, np.int64)
    for q in range(n_groups):
        for i in range(starts[q], starts[q + 1]):
            for col in (0, 2):
                if col == 2 and not dark[i]:
                    continue
                a, b = out[q, col], out[q, col + 1]
                if a < 0 or p_km[i] > p_km[a]:
                    out[q, col + 1] = a
                    out[q, col] = i
                elif b < 0 or p_km[i] > p_km[b]:
                    out[q, col + 1] = i
    return out


def day_constellation(scenario: Scenario, epoch: str | None = None) -> Constellation:
    """The scenario's satellites in the Earth-fixed frame of ``epoch`` (default its own).

    The Greenwich angle at t = 0 is GMST(epoch) (SPEC.md s.10; 0 for ``"none"``).
    """
    g0 = sky.greenwich_angle_of(scenario.epoch if epoch is None else epoch)
    return Constellation.from_planes(scenario.orbits, scenario.altitude_km, g0)


@dataclass(frozen=True)
class SkyFigures:
    """What the Sun does to the candidate links of some samples (SPEC.md s.10).

    Attributes:
        best_links: every satellite's best link at every sample: its two visible stations of
            highest elevation (its best link, since a link's rate grows with both
            transmissivities), rated at the night background.
        best_dark_links: every satellite's best link between dark stations, alike.
        dark_counts: ``(n_stations,)`` the samples at which each station is dark.

    The rate a schedule carries on the first less what it carries on the second estimates what
    daylight takes from the network (:attr:`qsatnet.SimulationResult.rate_lost_to_daylight_epr_per_s`).
    """

    best_links: CandidateLinks
    best_dark_links: CandidateLinks
    dark_counts: np.ndarray


def candidate_links(
    scenario: Scenario, stations: Stations, t_s: np.ndarray, constellation=None,
    sun_unit: np.ndarray | None = None,
) -> CandidateLinks:
    """Every candidate link at the given sample times.

    Args:
        scenario: the scenario (orbits, link budget, source, thresholds, sky).
        stations: the station set.
        t_s: ``(n_samples,)`` sample times, s.
        constellation: the scenario's :class:`Constellation` (:func:`day_constellation`), if
            already built.
        sun_unit: ``(n_samples, 3)`` the Sun's inertial directions at ``t_s``
            (:func:`qsatnet.sky.sun_direction`), if already computed.

    Returns:
        The :class:`CandidateLinks` of the samples ``t_s``, sample ``k`` being ``t_s[k]``.
    """
    return links_and_sky(scenario, stations, t_s, constellation, sun_unit)[0]


def links_and_sky(
    scenario: Scenario, stations: Stations, t_s: np.ndarray, constellation=None,
    sun_unit: np.ndarray | None = None, sat_ecef_km: np.ndarray | None = None,
) -> tuple[CandidateLinks, SkyFigures | None]:
    """:func:`candidate_links` and the :class:`SkyFigures` of the samples (None without a Sun,
    at the epoch ``"none"``); ``sat_ecef_km`` is the satellites' Earth-fixed positions at
    ``t_s``, if already computed."""
    const = constellation or day_constellation(scenario)
    model = source_model(scenario)
    unit, radius = station_ecef_km(stations.lat_deg, stations.lon_deg, stations.altitude_m)
    if sat_ecef_km is None:
        sat_ecef_km = const.positions_ecef_km(t_s, scenario.j2)
    sat = sat_ecef_km
    t_idx, s_idx, g_idx, p = visible_triples(
        sat, unit, radius, np.radians(scenario.min_elevation_deg),
        const.semi_major_axis_km if const.circular else None,
    )
    orbit_radius = const.radius_km(sat[t_idx, s_idx] if not const.circular else None, s_idx)
    figures = p_dark = None
    if scenario.epoch != "none":
        if sun_unit is None:
            sun_unit = sky.sun_direction(sky.parse_epoch(scenario.epoch), t_s)
        sun_ecef = sky.sun_earth_fixed(sun_unit, t_s, const.greenwich0_rad)
        if t_s.shape[0] * unit.shape[0] <= 4 * t_idx.shape[0]:  # every station and sample
            sine = (sun_ecef @ unit.T)[t_idx, g_idx]
        else:  # a few visible stations among many: only those
            sine = np.einsum("ij,ij->i", sun_ecef[t_idx], unit[g_idx])
        dark = sky.dark_mask(sine, scenario.sun_max_elevation_deg)
        figures = SkyFigures(
            *_best_links(scenario, const.n_satellites, model, (t_idx, s_idx, g_idx), p, dark,
                         (orbit_radius, radius[g_idx]), (t_s.shape[0], len(stations))),
            sky.dark_counts(sun_ecef, unit, scenario.sun_max_elevation_deg),
        )
        if scenario.sky == "night-only":
            t_idx, s_idx, g_idx, p = t_idx[dark], s_idx[dark], g_idx[dark], p[dark]
            orbit_radius = orbit_radius[dark]
        elif scenario.sky == "radiance":
            rad = radiance_model(scenario)
            p_dark = rad.p_dark(sine)
    elev, slant = elevation_and_range(p, orbit_radius, radius[g_idx])
    eta = link.transmissivity(elev, slant, scenario)
    starts = _group_starts(t_idx, s_idx) if t_idx.size else np.zeros(1, np.int64)
    limits = (model.repetition_rate_hz, scenario.min_rate_epr_per_s, scenario.min_fidelity)
    if p_dark is None:
        lt, ls, la, lb, lr = _build_links(
            starts, t_idx, s_idx, g_idx, eta, model.succ, model.phi, *limits
        )
    else:
        lt, ls, la, lb, lr = _build_links_radiance(
            starts, (t_idx, s_idx, g_idx), eta, p_dark, (model.succ, model.phi),
            (rad.succ3, rad.phi3), rad.p_dark_night, limits,
        )
    # links come sorted by (t, sat, a, b)
    offsets = np.searchsorted(lt, np.arange(t_s.shape[0] + 1)).astype(np.int64)
    links = CandidateLinks(offsets, ls, la, lb, lr, const.n_satellites, len(stations))
    return links, figures


def _best_links(scenario, n_sat, model, triples, p_km, dark, radii, sizes) -> list:
    """:attr:`SkyFigures.best_links` and :attr:`SkyFigures.best_dark_links` of the visible
    triples; ``radii`` is ``(orbit_radius, station_radius)`` of each triple and ``sizes`` is
    ``(n_samples, n_stations)``."""
    t_idx, s_idx, g_idx = triples
    orbit_radius, station_radius = radii
    n_t, n_sta = sizes
    starts = _group_starts(t_idx, s_idx) if t_idx.size else np.zeros(1, np.int64)
    best = _best_pairs(starts, p_km, dark)
    out = []
    for col in (0, 2):
        ok = np.flatnonzero(best[:, col + 1] >= 0)
        i, j = best[ok, col], best[ok, col + 1]
        etas = []
        for k in (i, j):
            elev, slant = elevation_and_range(p_km[k], orbit_radius[k], station_radius[k])
            etas.append(link.transmissivity(elev, slant, scenario))
        r, f = model.rate_and_fidelity(etas[0], etas[1])
        good = (r >= scenario.min_rate_epr_per_s) & (f >= scenario.min_fidelity)
        i, j, r = i[good], j[good], r[good]
        offsets = np.searchsorted(t_idx[i], np.arange(n_t + 1)).astype(np.int64)
        a, b = np.minimum(g_idx[i], g_idx[j]), np.maximum(g_idx[i], g_idx[j])
        out.append(CandidateLinks(offsets, s_idx[i], a, b, r, n_sat, n_sta))
    return out
