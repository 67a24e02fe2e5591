"""Candidate links: every (satellite, station pair) that could carry pairs at a sample.

This is where a scenario's configuration units become SI for the link and source models, and
where the one source model of a scenario is built (:func:`source_model`). A link is a candidate
when both stations see the satellite above the minimum elevation, its rate reaches
``min_rate_epr_per_s`` and its fidelity ``min_fidelity`` (SPEC.md sections 2-4).

The links of many samples are held in CSR form by :class:`CandidateLinks`, the input of every
scheduler (:mod:`qsatnet.schedule`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np

from qsatnet import link, source
from qsatnet.errors import QsatnetError
from qsatnet.geometry import (
    elevation_and_range,
    projection_threshold_km,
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
    )


@lru_cache(maxsize=64)
def _source_model_of(
    sky_radiance, fov_sr, rx_radius_m, filter_nm, window_ns, wavelength_nm, mu, normalization,
    repetition_rate_hz,
) -> source.SourceModel:
    # Every station shares one sky radiance, so the pair's larger P_d is that common value.
    p_dark = source.dark_click_probability(
        sky_radiance * 1e-6 / 1e-4 / 1e-9,  # uW cm^-2 sr^-1 nm^-1 -> W m^-2 sr^-1 m^-1
        fov_sr,
        rx_radius_m,
        filter_nm * _NM,
        window_ns * _NS,
        wavelength_nm * _NM,
    )
    return source.SourceModel.from_parameters(mu, normalization, p_dark, repetition_rate_hz)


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
def _build_links(starts, t_idx, s_idx, g_idx, eta, succ, phi, rep_hz, min_rate, min_fid):
    # Two passes (count, then fill) over the (sample, satellite) groups of visible stations.
    n_groups = starts.shape[0] - 1
    total = 0
    for q in range(n_groups):
        m = starts[q + 1] - starts[q]
        total += m * (m - 1) // 2
    lt = np.empty(total, np.int32)
    ls = np.empty(total, np.int32)
    la = np.empty(total, np.int32)
    lb = np.empty(total, np.int32)
    lr = np.empty(total, np.float64)
    k = 0
    row_s = np.empty(succ.shape[1])
    row_f = np.empty(phi.shape[1])
    for q in range(n_groups):
        lo, hi = starts[q], starts[q + 1]
        for i in range(lo, hi):
            # Collapse the eta_a powers once per station: row[k] = sum_i c[i, k] eta_a^i.
            for c in range(succ.shape[1]):
                acc_s = 0.0
                acc_f = 0.0
                for d in range(succ.shape[0] - 1, -1, -1):
                    acc_s = acc_s * eta[i] + succ[d, c]
                    acc_f = acc_f * eta[i] + phi[d, c]
                row_s[c] = acc_s
                row_f[c] = acc_f
            for j in range(i + 1, hi):
                p = 0.0
                for c in range(row_s.shape[0] - 1, -1, -1):
                    p = p * eta[j] + row_s[c]
                r = rep_hz * p
                if r < min_rate:
                    continue
                if min_fid > 0.0:
                    f = 0.0
                    for c in range(row_f.shape[0] - 1, -1, -1):
                        f = f * eta[j] + row_f[c]
                    if f < min_fid * p:
                        continue
                lt[k] = t_idx[i]
                ls[k] = s_idx[i]
                la[k] = g_idx[i]
                lb[k] = g_idx[j]
                lr[k] = r
                k += 1
    return lt[:k], ls[:k], la[:k], lb[:k], lr[:k]


def candidate_links(
    scenario: Scenario, stations: Stations, t_s: np.ndarray, constellation=None
) -> CandidateLinks:
    """Every candidate link at the given sample times.

    Args:
        scenario: the scenario (orbits, link budget, source, thresholds).
        stations: the station set.
        t_s: ``(n_samples,)`` sample times, s.
        constellation: the scenario's :class:`Constellation`, if already built.

    Returns:
        The :class:`CandidateLinks` of the samples ``t_s``, sample ``k`` being ``t_s[k]``.
    """
    const = constellation or Constellation.from_planes(scenario.orbits, scenario.altitude_km)
    model = source_model(scenario)
    unit, radius = station_ecef_km(stations.lat_deg, stations.lon_deg, stations.altitude_m)
    p_min = projection_threshold_km(
        const.semi_major_axis_km, radius, np.radians(scenario.min_elevation_deg)
    )
    sat = const.positions_ecef_km(t_s, scenario.j2)
    t_idx, s_idx, g_idx, p = visible_triples(sat, unit, p_min)
    elev, slant = elevation_and_range(p, const.semi_major_axis_km, radius[g_idx])
    eta = link.transmissivity(elev, slant, scenario)
    starts = _group_starts(t_idx, s_idx) if t_idx.size else np.zeros(1, np.int64)
    lt, ls, la, lb, lr = _build_links(
        starts, t_idx, s_idx, g_idx, eta, model.succ, model.phi,
        model.repetition_rate_hz, scenario.min_rate_epr_per_s, scenario.min_fidelity,
    )
    # links come sorted by (t, sat, a, b)
    offsets = np.searchsorted(lt, np.arange(t_s.shape[0] + 1)).astype(np.int64)
    return CandidateLinks(offsets, ls, la, lb, lr, const.n_satellites, len(stations))
