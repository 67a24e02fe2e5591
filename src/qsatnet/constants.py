"""Physical constants and reference-scenario defaults, each with its unit and source.

Defaults are those of the qsatnet system specification (the reference scenario); every one is a
configurable field of :class:`qsatnet.Scenario`.
"""

# --- Earth (spherical model) ---
EARTH_RADIUS_KM = 6371.0  # mean Earth radius, km (IUGG mean radius R1, rounded)
MU_EARTH_KM3_PER_S2 = 398600.4418  # gravitational parameter, km^3 s^-2 (WGS-84 / EGM96)
EARTH_ROTATION_RAD_PER_S = 7.2921159e-5  # sidereal rotation rate, rad/s (IERS)
J2_EARTH = 1.08262668e-3  # second zonal harmonic, dimensionless (EGM-96), used only if J2 is on

# --- physical ---
PLANCK_J_S = 6.62607015e-34  # Planck constant, J s (SI exact)
SPEED_OF_LIGHT_M_PER_S = 299792458.0  # m/s (SI exact)

# --- constellation and time grid ---
ALTITUDE_KM = 550.0
N_SATELLITES = 100
DURATION_S = 86400.0  # one day
STEP_S = 30.0  # 2880 samples per day
MIN_ELEVATION_DEG = 20.0

# --- optics (spec section 3) ---
WAVELENGTH_M = 737e-9
TX_RADIUS_M = 0.10  # satellite aperture radius
RX_RADIUS_M = 1.0  # ground aperture radius
TX_EFFICIENCY = 0.707
RX_EFFICIENCY = 0.707
ATMOSPHERE_THICKNESS_KM = 5.0  # homogeneous extinction shell
EXTINCTION_PER_KM = 0.028125

# --- source and detection (spec section 4) ---
MEAN_PHOTON_NUMBER = 0.0078  # per mode, per pulse
REPETITION_RATE_HZ = 1e9
FOV_SR = 1e-10
FILTER_BANDWIDTH_M = 1e-9
DETECTION_WINDOW_S = 1e-9
SKY_RADIANCE_W_PER_M2_SR_M = 1e-3 * 1e-6 / 1e-4 / 1e-9  # 1e-3 uW cm^-2 sr^-1 nm^-1 in SI
MIN_RATE_EPR_PER_S = 1.0  # a link below this rate is not a candidate
MIN_FIDELITY = 0.0  # no threshold by default
