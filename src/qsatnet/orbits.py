"""Circular orbits: satellite elements and Earth-fixed positions over a time grid.

Each plane k holds n_k satellites evenly phased in argument of latitude, u = phase_k + 2 pi j / n_k
at t = 0 (SPEC.md s.1, s.11); planes may fly at different altitudes. Positions follow the two-body circular orbit; an option adds J2 nodal
precession of the RAAN. Earth-fixed coordinates rotate the inertial frame (mean equator and
equinox of the epoch, in which RAAN is measured) about z by the Greenwich angle
theta(t) = GMST(epoch) + w_E t (SPEC.md s.10; GMST(epoch) = 0 for the epoch "none").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numba
import numpy as np

from qsatnet import constants as C


@dataclass(frozen=True)
class Constellation:
    """Per-satellite orbital elements of a constellation of circular orbits.

    Attributes:
        inclination_rad: ``(n_sat,)`` inclinations.
        raan_rad: ``(n_sat,)`` right ascension of the ascending node at t = 0.
        u0_rad: ``(n_sat,)`` argument of latitude at t = 0.
        plane: ``(n_sat,)`` index of the plane each satellite belongs to.
        semi_major_axis_km: ``(n_sat,)`` orbit radii R_E + h.
        greenwich0_rad: the Greenwich angle at t = 0, GMST(epoch), rad.
    """

    inclination_rad: np.ndarray
    raan_rad: np.ndarray
    u0_rad: np.ndarray
    plane: np.ndarray
    semi_major_axis_km: np.ndarray
    greenwich0_rad: float = 0.0
    # Circular orbits: a satellite's distance from the centre is its semi-major axis at all times.
    circular = True

    @classmethod
    def from_planes(cls, planes, altitude_km: float, greenwich0_rad: float = 0.0) -> Constellation:
        """Build the constellation of :class:`qsatnet.scenario.OrbitPlane` values; a plane
        without an altitude of its own flies at ``altitude_km``."""
        inc, raan, u0, plane, radius = [], [], [], [], []
        for k, p in enumerate(planes):
            j = np.arange(p.count)
            inc.append(np.full(p.count, np.radians(p.inclination_deg)))
            raan.append(np.full(p.count, np.radians(p.raan_deg)))
            u = 2.0 * np.pi * j / p.count
            u0.append(u + np.radians(p.phase_deg) if p.phase_deg else u)
            plane.append(np.full(p.count, k))
            alt = altitude_km if p.altitude_km is None else p.altitude_km
            radius.append(np.full(p.count, C.EARTH_RADIUS_KM + alt))
        return cls(
            np.concatenate(inc),
            np.concatenate(raan),
            np.concatenate(u0),
            np.concatenate(plane).astype(np.int32),
            np.concatenate(radius),
            float(greenwich0_rad),
        )

    def drifted(self, d_raan_rad: np.ndarray, d_u_rad: np.ndarray) -> Constellation:
        """The same satellites with their RAAN and argument of latitude at t = 0 moved, rad."""
        return dataclasses.replace(
            self, raan_rad=self.raan_rad + d_raan_rad, u0_rad=self.u0_rad + d_u_rad
        )

    @property
    def n_satellites(self) -> int:
        return self.inclination_rad.shape[0]

    @property
    def mean_motion_rad_per_s(self) -> np.ndarray:
        """n = sqrt(mu / a^3) of every satellite, ``(n_sat,)``."""
        return np.sqrt(C.MU_EARTH_KM3_PER_S2 / self.semi_major_axis_km**3)

    @property
    def period_s(self) -> np.ndarray:
        """Orbital period of every satellite, ``(n_sat,)`` s."""
        return 2.0 * np.pi / self.mean_motion_rad_per_s

    def radius_km(self, positions_km: np.ndarray, sat: np.ndarray) -> np.ndarray:
        """Distance from the Earth's centre of satellite ``sat[k]`` at ``positions_km[k]``
        (its semi-major axis, exactly: the orbits are circular), ``(n,)`` km."""
        return self.semi_major_axis_km[sat]

    def raan_rate_rad_per_s(self) -> np.ndarray:
        """J2 nodal precession dO/dt = -3/2 n J2 (R_E / a)^2 cos i for circular orbits, ``(n_sat,)``.

        References: Vallado, Fundamentals of Astrodynamics and Applications, eq. 9-41 (e = 0).
        """
        n = self.mean_motion_rad_per_s
        ratio = C.EARTH_RADIUS_KM / self.semi_major_axis_km
        return -1.5 * n * C.J2_EARTH * ratio**2 * np.cos(self.inclination_rad)

    def positions_eci_km(self, t_s: np.ndarray, j2: bool = False) -> np.ndarray:
        """Inertial positions of every satellite at every time.

        Args:
            t_s: ``(n_time,)`` times since epoch, s.
            j2: add J2 nodal precession.

        Returns:
            ``(n_time, n_sat, 3)`` positions, inertial frame, km.
        """
        t = np.asarray(t_s, dtype=float)[:, None]
        return self._eci(t, slice(None), j2)

    def positions_ecef_km(self, t_s: np.ndarray, j2: bool = False) -> np.ndarray:
        """Earth-fixed positions of every satellite at every time, ``(n_time, n_sat, 3)`` km."""
        t = np.asarray(t_s, dtype=float)[:, None]
        return self._eci(t, slice(None), j2, ecef=True)

    def positions_ecef_at_km(self, t_s: np.ndarray, sat: np.ndarray, j2: bool = False) -> np.ndarray:
        """Earth-fixed positions of satellite ``sat[k]`` at ``t_s[k]``.

        Args:
            t_s: ``(n,)`` times, s; sat: ``(n,)`` satellite indices.

        Returns:
            ``(n, 3)`` positions, km.
        """
        t = np.asarray(t_s, dtype=float)
        return self._eci(t, np.asarray(sat), j2, ecef=True)

    def _eci(self, t: np.ndarray, sel, j2: bool, ecef: bool = False) -> np.ndarray:
        # r = a [cos u cos O - sin u cos i sin O, cos u sin O + sin u cos i cos O, sin u sin i],
        # then (ecef) rotated by the Greenwich angle: the products of _to_ecef, in one pass
        inc = self.inclination_rad[sel]
        u = self.u0_rad[sel] + self.mean_motion_rad_per_s[sel] * t
        raan = self.raan_rad[sel]
        if j2:
            raan = raan + self.raan_rate_rad_per_s()[sel] * t
        cos_u, sin_u = np.cos(u), np.sin(u)
        cos_o, sin_o = np.cos(raan), np.sin(raan)
        cos_i, sin_i = np.cos(inc), np.sin(inc)
        a = self.semi_major_axis_km[sel]
        shape = np.broadcast_shapes(u.shape, raan.shape)
        out = np.empty(shape + (3,))
        if ecef:
            theta = C.EARTH_ROTATION_RAD_PER_S * t
            if self.greenwich0_rad:
                theta = theta + self.greenwich0_rad
            rot = (np.cos(theta), np.sin(theta))
        else:
            rot = (a, a)  # not read
        # 2-D views (stride 0 where an operand is broadcast) of the operands
        shape2 = shape if len(shape) == 2 else (1,) + shape
        _fill_positions(
            *(np.broadcast_to(x, shape).reshape(shape2)
              for x in (a, cos_u, sin_u, cos_o, sin_o, cos_i, sin_i, *rot)),
            ecef, out.reshape(shape2 + (3,)),
        )
        return out


@numba.njit(cache=True, nogil=True)
def _fill_positions(a, cos_u, sin_u, cos_o, sin_o, cos_i, sin_i, cos_t, sin_t, rotate, out):
    """``out[k, j]``: the position of :meth:`Constellation._eci` from its factors, each
    ``(n_k, n_j)``, rotated about z by the angle of (cos_t, sin_t) if ``rotate``; the products
    of the array expressions it replaces, in their order (so bit for bit the same)."""
    for k in range(out.shape[0]):
        for j in range(out.shape[1]):
            x = a[k, j] * (cos_u[k, j] * cos_o[k, j] - sin_u[k, j] * cos_i[k, j] * sin_o[k, j])
            y = a[k, j] * (cos_u[k, j] * sin_o[k, j] + sin_u[k, j] * cos_i[k, j] * cos_o[k, j])
            out[k, j, 2] = a[k, j] * (sin_u[k, j] * sin_i[k, j])
            if rotate:
                c, s = cos_t[k, j], sin_t[k, j]
                out[k, j, 0] = c * x + s * y
                out[k, j, 1] = -s * x + c * y
            else:
                out[k, j, 0] = x
                out[k, j, 1] = y


def _to_ecef(r_eci: np.ndarray, t: np.ndarray, greenwich0_rad: float = 0.0) -> np.ndarray:
    """Rotate inertial positions ``(..., 3)`` by the Greenwich angle GMST0 + w_E t about z (in
    place)."""
    theta = C.EARTH_ROTATION_RAD_PER_S * t
    if greenwich0_rad:
        theta = theta + greenwich0_rad
    c, s = np.cos(theta), np.sin(theta)
    x, y = r_eci[..., 0].copy(), r_eci[..., 1].copy()
    r_eci[..., 0] = c * x + s * y
    r_eci[..., 1] = -s * x + c * y
    return r_eci


def time_grid_s(duration_s: float, step_s: float) -> np.ndarray:
    """Sample times t = 0, step, ... strictly below ``duration_s``, ``(n_time,)`` s."""
    n = int(np.ceil(duration_s / step_s - 1e-9))
    return np.arange(n) * step_s
