"""Downlink transmissivity eta = eta_diff(d) * eta_atm(E) (SPEC.md s.3)."""

from __future__ import annotations

import numpy as np

from qsatnet import constants as C


def diffraction_transmissivity(
    slant_km,
    wavelength_m: float = C.WAVELENGTH_M,
    tx_radius_m: float = C.TX_RADIUS_M,
    rx_radius_m: float = C.RX_RADIUS_M,
    tx_efficiency: float = C.TX_EFFICIENCY,
    rx_efficiency: float = C.RX_EFFICIENCY,
):
    """Far-field aperture coupling eta_diff = min(1, eta_t eta_r A_t A_r / (lambda d)^2).

    Args:
        slant_km: ``(...)`` slant ranges, km.

    Returns:
        ``(...)`` transmissivities in [0, 1]. At 550 km (zenith) it is 0.3002.
    """
    area_tx = np.pi * tx_radius_m**2
    area_rx = np.pi * rx_radius_m**2
    d_m = np.asarray(slant_km, dtype=float) * 1e3
    return np.minimum(1.0, tx_efficiency * rx_efficiency * area_tx * area_rx / (wavelength_m * d_m) ** 2)


def atmospheric_transmissivity(
    elevation_rad,
    thickness_km: float = C.ATMOSPHERE_THICKNESS_KM,
    extinction_per_km: float = C.EXTINCTION_PER_KM,
    earth_radius_km: float = C.EARTH_RADIUS_KM,
):
    """Extinction exp(-alpha s(E)) along the slant path through a homogeneous shell.

    s(E) = sqrt((R + H)^2 - R^2 cos^2 E) - R sin E is the path length in a shell of thickness H.

    Args:
        elevation_rad: ``(...)`` elevations, rad.

    Returns:
        ``(...)`` transmissivities; 0.8688 at zenith with the defaults.
    """
    r = earth_radius_km
    e = np.asarray(elevation_rad, dtype=float)
    path_km = np.sqrt((r + thickness_km) ** 2 - (r * np.cos(e)) ** 2) - r * np.sin(e)
    return np.exp(-extinction_per_km * path_km)


def transmissivity(elevation_rad, slant_km, scenario) -> np.ndarray:
    """eta for the link parameters of a :class:`qsatnet.Scenario`, broadcast over arrays."""
    return diffraction_transmissivity(
        slant_km,
        scenario.wavelength_nm * 1e-9,
        scenario.tx_radius_m,
        scenario.rx_radius_m,
        scenario.tx_efficiency,
        scenario.rx_efficiency,
    ) * atmospheric_transmissivity(
        elevation_rad, scenario.atmosphere_thickness_km, scenario.extinction_per_km
    )
