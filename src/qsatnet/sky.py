"""The Sun, the epoch and the sky background at the ground stations (SPEC.md section 10).

The epoch is the UTC instant of t = 0. The Earth-fixed frame is the inertial frame (mean equator
and equinox of date) rotated about z by the Greenwich angle

    theta(t) = GMST(epoch) + w_E t,

the same rotation :mod:`qsatnet.orbits` applies to satellite positions (there with GMST(epoch) = 0).
The Sun's geocentric apparent direction comes from the JPL DE421 ephemeris that the PyPI package
``skyfield-data`` ships, read through Skyfield; nothing is ever downloaded (the ephemeris is opened
from the installed file and the timescale uses Skyfield's builtin tables). DE421 covers
1899-07-29 to 2053-10-09 (TDB); an epoch outside that range is refused.

All functions are pure: arrays in, arrays out; the only state is a cache of the opened ephemeris
and timescale, which are read-only.

Frames and conventions:

- Inertial frame: the mean equator and equinox of date (Skyfield's precession P and frame bias B
  applied to ICRS, without nutation). GMST is the hour angle of the *mean* equinox, so this is the
  frame it refers to exactly; RAAN is measured from the same equinox. (The true equinox differs by
  the equation of the equinoxes, at most ~1.2 s of time, ~18 arcsec.)
- Earth-fixed vector = R_z(-theta) inertial vector, i.e. ``x' = cos(theta) x + sin(theta) y``,
  ``y' = -sin(theta) x + cos(theta) y``, as in :func:`qsatnet.orbits._to_ecef`.
- The Sun's elevation at a station is arcsin(u_station . s_sun) (geocentric: the Sun's parallax is
  8.8 arcsec, 0.0024 deg).
"""

from __future__ import annotations

import atexit
import functools
import math
import re
from datetime import UTC, datetime, timedelta
from importlib import resources

import numpy as np

from qsatnet import constants as C
from qsatnet.errors import QsatnetError, shorten

# --- defaults of SPEC.md section 10 ---
DEFAULT_EPOCH = "2025-03-20T09:01Z"  # March equinox 2025
SEASONS = (  # equinoxes and solstices of 2025, UTC (SPEC.md s.10 preset `seasons`)
    "2025-03-20T09:01Z",
    "2025-06-21T02:42Z",
    "2025-09-22T18:19Z",
    "2025-12-21T15:03Z",
)
SKY_MODELS = ("night-only", "night-all-day", "radiance")
SUN_MAX_ELEVATION_DEG = 0.0  # night-only: a station is dark at or below this Sun elevation
ASTRONOMICAL_TWILIGHT_DEG = -18.0  # radiance: full night at and below this Sun elevation
DAY_RADIANCE_W_PER_M2_SR_M = 10.0 * 1e-6 / 1e-4 / 1e-9  # 10 uW cm^-2 sr^-1 nm^-1 in SI
# Spacing of the ephemeris nodes between which the Sun's direction is interpolated, s. The
# interpolation error at 1 h is below 0.01 arcsec (benchmarks/bench_sky.py; tests/test_sky.py).
SUN_NODE_STEP_S = 3600.0

# DE421's coverage in TDB Julian dates (the segments of de421.bsp), and the same as calendar days.
DE421_FIRST_JD_TDB = 2414864.5  # 1899-07-29
DE421_LAST_JD_TDB = 2471184.5  # 2053-10-09
DE421_RANGE_TEXT = "1899-07-29 to 2053-10-09"

_EPOCH_RE = re.compile(
    r"^(\d{4})-(\d{2})-(\d{2})(?:[T ](\d{2}):(\d{2})(?::(\d{2})(\.\d+)?)?)?\s*(Z|[+-]00:?00|UTC)?$",
    re.IGNORECASE,
)


def parse_epoch(text: str, *, allow_none: bool = False) -> datetime | None:
    """The UTC instant of an ISO 8601 epoch, e.g. ``2025-03-20T09:01Z``.

    Accepted forms: ``YYYY-MM-DD``, ``YYYY-MM-DDTHH:MM``, ``YYYY-MM-DDTHH:MM:SS[.fff]``, with an
    optional ``Z``, ``+00:00`` or ``UTC`` suffix (the epoch is always UTC; no other offset is
    accepted, so that a time is never read in the wrong zone). ``"none"`` means "no date" (Greenwich
    angle 0 at t = 0, no Sun), which SPEC.md s.10 allows with the ``night-all-day`` sky only.

    Args:
        text: the epoch as written by the user.
        allow_none: accept ``"none"`` (returns None).

    Returns:
        A timezone-aware UTC :class:`datetime`, or None for ``"none"``.

    Raises:
        QsatnetError: if the text is not such a date, is not a valid calendar date, or lies outside
            DE421's range 1899-07-29 to 2053-10-09 (one day of margin is kept at the end so that a
            one-day run still lies inside).
    """
    if not isinstance(text, str):
        raise QsatnetError(f"epoch {shorten(text)} must be a string such as '{DEFAULT_EPOCH}'")
    stripped = text.strip()
    if stripped.lower() == "none":
        if allow_none:
            return None
        raise QsatnetError(
            "epoch 'none' is allowed only with sky = 'night-all-day'; give a UTC date such as "
            f"'{DEFAULT_EPOCH}'"
        )
    m = _EPOCH_RE.match(stripped)
    if m is None:
        raise QsatnetError(
            f"epoch {shorten(text)} is not an ISO 8601 UTC time; write e.g. '{DEFAULT_EPOCH}' "
            "(YYYY-MM-DDTHH:MM[:SS]Z)"
        )
    year, month, day, hour, minute, second = (int(g) if g else 0 for g in m.groups()[:6])
    frac = float(m.group(7)) if m.group(7) else 0.0
    try:
        epoch = datetime(year, month, day, hour, minute, second, tzinfo=UTC)
    except ValueError as exc:
        raise QsatnetError(f"epoch {shorten(text)} is not a valid date: {exc}") from None
    epoch += timedelta(seconds=frac)
    check_epoch_in_range(epoch, duration_s=0.0, text=text)
    return epoch


def format_epoch(epoch: datetime) -> str:
    """The canonical text of an epoch: ``YYYY-MM-DDTHH:MMZ``, with seconds (and their fraction)
    only where they are not zero, so that one instant always has one spelling."""
    text = epoch.astimezone(UTC).strftime("%Y-%m-%dT%H:%M")
    if epoch.second or epoch.microsecond:
        text += f":{epoch.second:02d}"
        if epoch.microsecond:
            text += f".{epoch.microsecond:06d}".rstrip("0")
    return text + "Z"


def days_text(sky: str, epochs) -> str:
    """The sky and the day(s) in words, for reports and the terminal: ``night-only, epoch
    2025-03-20T09:01Z``, ``night-only, mean of 4 days from 2025-03-20T09:01Z`` or
    ``night-all-day, no date``; ``epochs`` are the days' epoch texts."""
    epochs = list(epochs)
    if len(epochs) > 1:
        return f"{sky}, mean of {len(epochs)} days from {epochs[0]}"
    return f"{sky}, no date" if epochs[0] == "none" else f"{sky}, epoch {epochs[0]}"


def check_epoch_in_range(epoch: datetime, duration_s: float = 0.0, text: str | None = None) -> None:
    """Refuse an epoch (or a run of ``duration_s`` from it) that leaves DE421's range.

    Raises:
        QsatnetError: naming the epoch and the range 1899-07-29 to 2053-10-09.
    """
    first = datetime(1899, 7, 30, tzinfo=UTC)  # one day inside the first TDB day
    last = datetime(2053, 10, 8, tzinfo=UTC)  # one day inside the last
    try:
        end = epoch + timedelta(seconds=float(duration_s))
    except OverflowError:  # beyond year 9999: far outside the ephemeris too
        end = datetime.max.replace(tzinfo=UTC)
    if epoch < first or end > last:
        shown = shorten(text) if text is not None else epoch.isoformat()
        if duration_s > 0:
            shown += f" (run to {end.isoformat()})"
        raise QsatnetError(
            f"epoch {shown} is outside the DE421 ephemeris "
            f"({DE421_RANGE_TEXT}); choose an epoch between 1899-07-30 and 2053-10-07"
        )


def parse_epochs(text: str) -> tuple[datetime, ...]:
    """A comma-separated list of epochs, or the preset ``seasons``, in the order given.

    Raises:
        QsatnetError: if the list is empty or an entry is not a valid epoch.
    """
    if not isinstance(text, str):
        raise QsatnetError(f"epochs {shorten(text)} must be 'seasons' or a comma-separated list")
    if text.strip().lower() == "seasons":
        return tuple(parse_epoch(e) for e in SEASONS)
    parts = [p.strip() for p in text.split(",")]
    if not parts or any(p == "" for p in parts):
        raise QsatnetError(
            f"epochs {shorten(text)} has an empty entry; write 'seasons' or e.g. "
            "'2025-03-20T09:01Z,2025-06-21T02:42Z'"
        )
    return tuple(parse_epoch(p) for p in parts)


def check_sun_max_elevation_deg(value: float) -> float:
    """The night-only threshold as a float in [-90, 90] deg.

    Raises:
        QsatnetError: if it is not a finite number in [-90, 90].
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise QsatnetError(
            f"sun_max_elevation_deg {shorten(value)} must be a number in [-90, 90]"
        ) from None
    if not (math.isfinite(v) and -90.0 <= v <= 90.0):
        raise QsatnetError(f"sun_max_elevation_deg {v!r} is outside [-90, 90] deg")
    return v


def check_sky(value: str) -> str:
    """The sky model's name, one of :data:`SKY_MODELS`.

    Raises:
        QsatnetError: naming the value and the choices.
    """
    if value not in SKY_MODELS:
        raise QsatnetError(
            f"sky {shorten(value)} is unknown; choose one of {', '.join(SKY_MODELS)}"
        )
    return value


# --- ephemeris ---------------------------------------------------------------------------------


def de421_path() -> str:
    """The path of the DE421 file installed with ``skyfield-data`` (no expiry check, no download)."""
    return str(resources.files("skyfield_data") / "data" / "de421.bsp")


@functools.lru_cache(maxsize=1)
def _ephemeris():
    """``(timescale, earth, sun)`` opened offline once per process (~0.1-0.5 s)."""
    from skyfield.api import load, load_file

    ts = load.timescale(builtin=True)  # builtin leap-second and Delta T tables: no download
    planets = load_file(de421_path())  # opens the local file; load_file never downloads
    atexit.register(planets.close)  # the file stays open for the process; close it at exit
    return ts, planets["earth"], planets["sun"]


def _skyfield_time(epoch: datetime, t_s: np.ndarray):
    ts, _, _ = _ephemeris()
    seconds = epoch.second + epoch.microsecond * 1e-6 + np.asarray(t_s, dtype=float)
    return ts.utc(epoch.year, epoch.month, epoch.day, epoch.hour, epoch.minute, seconds)


def greenwich_angle_rad(epoch: datetime | None) -> float:
    """GMST(epoch), the Greenwich mean sidereal angle at t = 0, rad in [0, 2 pi).

    Skyfield's ``Time.gmst`` (IAU 2006 expression in UT1, with its builtin UT1 - UTC) at the epoch.
    The model then turns the Earth at the constant rate w_E = 7.2921159e-5 rad/s
    (``constants.EARTH_ROTATION_RAD_PER_S``): theta(t) = GMST(epoch) + w_E t. The true GMST rate is
    1.00273781191 turns per UT1 day (7.29211585e-5 rad/s) plus a slowly varying polynomial part; over
    one day the two differ by at most 4.5e-8 rad, 0.009 arcsec (against Skyfield's GMST at every
    30 s sample of the four ``seasons`` days, benchmarks/bench_sky.py), far below anything the link
    model resolves.
    With ``epoch = None`` (``"none"``) the angle is 0, the model before SPEC.md s.10.
    """
    if epoch is None:
        return 0.0
    t = _skyfield_time(epoch, np.zeros(1))
    return float(np.radians(t.gmst[0] * 15.0) % (2.0 * np.pi))


@functools.lru_cache(maxsize=64)
def greenwich_angle_of(epoch_text: str) -> float:
    """:func:`greenwich_angle_rad` of an epoch's text (``"none"`` gives 0), cached."""
    return greenwich_angle_rad(parse_epoch(epoch_text, allow_none=True))


@functools.lru_cache(maxsize=16)
def sun_over_samples(epoch_text: str, n_samples: int, step_s: float) -> np.ndarray:
    """:func:`sun_direction` at the samples t = 0, step, ... (``n_samples`` of them, as
    :func:`qsatnet.orbits.time_grid_s` makes) of an epoch, cached (read-only
    ``(n_samples, 3)``): every simulation of an optimiser's run shares it."""
    out = sun_direction(parse_epoch(epoch_text), np.arange(n_samples) * step_s)
    out.flags.writeable = False
    return out


def _sun_unit_exact(epoch: datetime, t_s: np.ndarray) -> np.ndarray:
    """Apparent geocentric Sun unit vectors, mean equator and equinox of date, ``(n, 3)``."""
    from skyfield.framelib import ICRS_to_J2000

    _, earth, sun = _ephemeris()
    t = _skyfield_time(epoch, t_s)
    icrs = earth.at(t).observe(sun).apparent().position.au  # (3, n)
    # mean of date = P B r (Skyfield's M = N P B without the nutation N)
    mean_of_date = np.einsum("ijn,jk,kn->ni", t.P, ICRS_to_J2000, icrs)
    return mean_of_date / np.linalg.norm(mean_of_date, axis=1, keepdims=True)


def sun_direction(
    epoch: datetime, t_s: np.ndarray, node_step_s: float | None = SUN_NODE_STEP_S
) -> np.ndarray:
    """The Sun's geocentric apparent unit direction at times ``epoch + t_s``.

    The direction is computed with Skyfield at nodes ``node_step_s`` apart covering the samples and
    interpolated linearly between nodes, then renormalised (the Sun moves ~0.04 deg an hour on a
    nearly uniform great circle, so the error at 1 h spacing is below 0.01 arcsec;
    ``node_step_s = None`` evaluates Skyfield at every sample instead).

    Args:
        epoch: UTC instant of t = 0 (from :func:`parse_epoch`).
        t_s: ``(n_samples,)`` times since the epoch, s (non-decreasing).
        node_step_s: node spacing, s, or None for no interpolation.

    Returns:
        ``(n_samples, 3)`` float64 unit vectors, inertial frame (mean equator and equinox of date).

    Raises:
        QsatnetError: if the samples leave DE421's range.
    """
    t = np.asarray(t_s, dtype=float).reshape(-1)
    if t.size == 0:
        return np.empty((0, 3))
    check_epoch_in_range(epoch + timedelta(seconds=float(t.min())), float(t.max() - t.min()))
    if node_step_s is None:
        return _sun_unit_exact(epoch, t)
    lo = math.floor(t.min() / node_step_s)
    hi = math.ceil(t.max() / node_step_s)
    nodes = np.arange(lo, max(hi, lo + 1) + 1) * node_step_s
    at_nodes = _sun_unit_exact(epoch, nodes)
    out = np.stack([np.interp(t, nodes, at_nodes[:, k]) for k in range(3)], axis=1)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def sun_earth_fixed(sun_unit: np.ndarray, t_s: np.ndarray, greenwich0_rad: float) -> np.ndarray:
    """Rotate inertial Sun directions into the Earth-fixed frame, ``(n_samples, 3)``.

    Args:
        sun_unit: ``(n_samples, 3)`` inertial unit vectors.
        t_s: ``(n_samples,)`` times since the epoch, s.
        greenwich0_rad: GMST(epoch), rad.

    Returns:
        ``(n_samples, 3)`` Earth-fixed unit vectors: R_z(-(GMST0 + w_E t)) s.
    """
    theta = greenwich0_rad + C.EARTH_ROTATION_RAD_PER_S * np.asarray(t_s, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    x, y = sun_unit[:, 0], sun_unit[:, 1]
    return np.stack([c * x + s * y, -s * x + c * y, sun_unit[:, 2]], axis=1)


def sun_elevation_sine(
    sun_unit: np.ndarray, t_s: np.ndarray, greenwich0_rad: float, station_unit: np.ndarray
) -> np.ndarray:
    """The sine of the Sun's geocentric elevation at each station and sample.

    sin e = u_station . s_sun with s_sun rotated into the Earth-fixed frame
    (:func:`sun_earth_fixed`). The night mask needs only this (no arcsine: about half the cost of
    the elevations, benchmarks/bench_sky.py).

    Args:
        sun_unit: ``(n_samples, 3)`` inertial Sun unit vectors (:func:`sun_direction`).
        t_s: ``(n_samples,)`` times since the epoch, s.
        greenwich0_rad: GMST(epoch), rad (:func:`greenwich_angle_rad`).
        station_unit: ``(n_stations, 3)`` Earth-fixed radial unit vectors
            (:func:`qsatnet.geometry.station_ecef_km`).

    Returns:
        ``(n_samples, n_stations)`` float64 values in [-1, 1].
    """
    sun_ecef = sun_earth_fixed(np.asarray(sun_unit, float), t_s, greenwich0_rad)
    dots = sun_ecef @ np.asarray(station_unit, dtype=float).T
    return np.clip(dots, -1.0, 1.0, out=dots)


def sun_elevation_rad(
    sun_unit: np.ndarray, t_s: np.ndarray, greenwich0_rad: float, station_unit: np.ndarray
) -> np.ndarray:
    """The Sun's geocentric elevation e = arcsin(u_station . s_sun) at each station and sample.

    Arguments as :func:`sun_elevation_sine`.

    Returns:
        ``(n_samples, n_stations)`` float64 elevations, rad.
    """
    return np.arcsin(sun_elevation_sine(sun_unit, t_s, greenwich0_rad, station_unit))


def dark_mask(
    sun_elevation_sine: np.ndarray, sun_max_elevation_deg: float = SUN_MAX_ELEVATION_DEG
) -> np.ndarray:
    """``night-only``: True where the Sun is at or below ``sun_max_elevation_deg``.

    Args:
        sun_elevation_sine: ``(n_samples, n_stations)`` sines of the Sun's elevation
            (:func:`sun_elevation_sine`; ``np.sin`` of :func:`sun_elevation_rad` is the same).
        sun_max_elevation_deg: threshold, deg in [-90, 90].

    Returns:
        ``(n_samples, n_stations)`` bool; a link may be scheduled at a sample only where both of
        its stations are True (SPEC.md s.10, RECONSTRUCTED rule).
    """
    limit = math.radians(check_sun_max_elevation_deg(sun_max_elevation_deg))
    return np.asarray(sun_elevation_sine) <= math.sin(limit)


def dark_counts(
    sun_ecef: np.ndarray, station_unit: np.ndarray, sun_max_elevation_deg: float
) -> np.ndarray:
    """How many of the samples each station is dark at (the Sun at or below the threshold).

    Args:
        sun_ecef: ``(n_samples, 3)`` Earth-fixed Sun unit vectors (:func:`sun_earth_fixed`).
        station_unit: ``(n_stations, 3)`` Earth-fixed radial unit vectors.
        sun_max_elevation_deg: the threshold, deg.

    Returns:
        ``(n_stations,)`` int64 counts (computed in blocks of samples, so that memory stays
        small for large station sets).
    """
    limit = math.sin(math.radians(check_sun_max_elevation_deg(sun_max_elevation_deg)))
    unit_t = np.ascontiguousarray(np.asarray(station_unit, dtype=float).T)
    counts = np.zeros(unit_t.shape[1], np.int64)
    block = max(1, (1 << 20) // max(1, unit_t.shape[1]))
    for lo in range(0, sun_ecef.shape[0], block):
        counts += np.count_nonzero(sun_ecef[lo : lo + block] @ unit_t <= limit, axis=0)
    return counts


def sky_radiance_w_per_m2_sr_m(
    sun_elevation: np.ndarray,
    night_radiance_w_per_m2_sr_m: float = C.SKY_RADIANCE_W_PER_M2_SR_M,
    day_radiance_w_per_m2_sr_m: float = DAY_RADIANCE_W_PER_M2_SR_M,
) -> np.ndarray:
    """``radiance``: the sky's spectral radiance from the Sun's elevation e.

    H = H_night for e <= -18 deg, H_day for e >= 0 deg, and log-linear in between:
    log H = log H_night + (e + 18 deg) / 18 deg * (log H_day - log H_night).

    Args:
        sun_elevation: ``(...)`` Sun elevations, rad.
        night_radiance_w_per_m2_sr_m, day_radiance_w_per_m2_sr_m: H_night, H_day (> 0), SI.

    Returns:
        ``(...)`` float64 radiances, W m^-2 sr^-1 m^-1.
    """
    frac = _twilight_fraction(sun_elevation)
    h_night, h_day = (
        _positive("night", night_radiance_w_per_m2_sr_m),
        _positive("day", day_radiance_w_per_m2_sr_m),
    )
    return np.exp(np.log(h_night) + frac * (np.log(h_day) - np.log(h_night)))


def dark_click_probabilities(
    sun_elevation: np.ndarray, p_dark_night: float, p_dark_day: float
) -> np.ndarray:
    """``radiance``: P_d per station and sample from the Sun's elevation.

    P_d is proportional to the sky radiance (SPEC.md s.4), so the log-linear radiance of
    :func:`sky_radiance_w_per_m2_sr_m` gives the same log-linear law between the night and day
    values of P_d. Compute those two with :func:`qsatnet.source.dark_click_probability` of H_night
    and H_day (the one place the section 4 formula lives).

    Args:
        sun_elevation: ``(n_samples, n_stations)`` Sun elevations, rad.
        p_dark_night, p_dark_day: P_d at H_night and at H_day, in (0, 1).

    Returns:
        ``(n_samples, n_stations)`` float64 P_d; a link uses the larger of its two stations'.
    """
    frac = _twilight_fraction(sun_elevation)
    p_n, p_d = _positive("night P_d", p_dark_night), _positive("day P_d", p_dark_day)
    out = np.exp(np.log(p_n) + frac * (np.log(p_d) - np.log(p_n)))
    # The end points exactly (exp(log x) need not be x): a station in full night has the night
    # model's P_d bit for bit, so its links are those of the night-all-day sky.
    out[frac <= 0.0] = p_n
    out[frac >= 1.0] = p_d
    if p_n == p_d:  # one background day and night
        out[...] = p_n
    return out


def _twilight_fraction(sun_elevation: np.ndarray) -> np.ndarray:
    """0 at e <= -18 deg, 1 at e >= 0, linear in e between."""
    e_deg = np.degrees(np.asarray(sun_elevation, dtype=float))
    return np.clip((e_deg - ASTRONOMICAL_TWILIGHT_DEG) / -ASTRONOMICAL_TWILIGHT_DEG, 0.0, 1.0)


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise QsatnetError(f"{name} value {value!r} must be a finite number > 0")
    return v


# --- J2 drift between epochs ---------------------------------------------------------------------


def argument_of_latitude_j2_rate_rad_per_s(constellation) -> np.ndarray:
    """The J2 part of du/dt for circular orbits, ``(n_sat,)`` rad/s (added to the mean motion n).

    du/dt = n + 3/4 n J2 (R_E / a)^2 (8 cos^2 i - 2): the sum of the secular rates of the argument
    of perigee, 3/4 n J2 (R_E/a)^2 (5 cos^2 i - 1), and of the mean anomaly,
    3/4 n J2 (R_E/a)^2 (3 cos^2 i - 1), at e = 0 (Vallado, Fundamentals of Astrodynamics and
    Applications, eqs. 9-41 and 9-43 with e = 0).
    """
    n = constellation.mean_motion_rad_per_s
    ratio = C.EARTH_RADIUS_KM / constellation.semi_major_axis_km
    cos2 = np.cos(constellation.inclination_rad) ** 2
    return 0.75 * n * C.J2_EARTH * ratio**2 * (8.0 * cos2 - 2.0)


def j2_drift(constellation, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The J2 secular drift of each satellite's RAAN and argument of latitude over ``dt_s``.

    The RAAN drift is :meth:`qsatnet.orbits.Constellation.raan_rate_rad_per_s` times ``dt_s``
    (dO/dt = -3/2 n J2 (R_E/a)^2 cos i); the argument-of-latitude drift is the J2 part of its rate
    (:func:`argument_of_latitude_j2_rate_rad_per_s`) times ``dt_s``. The two-body advance n dt is
    not included: at a later epoch a satellite keeps its configured phase plus the J2 drift
    (SPEC.md s.10), just as without J2 each epoch starts from the configured elements.

    Args:
        constellation: a :class:`qsatnet.orbits.Constellation`.
        dt_s: time from the first epoch, s.

    Returns:
        ``(d_raan_rad, d_u_rad)``, each ``(n_sat,)``, rad (not wrapped).
    """
    d_raan = constellation.raan_rate_rad_per_s() * float(dt_s)
    d_u = argument_of_latitude_j2_rate_rad_per_s(constellation) * float(dt_s)
    return d_raan, d_u
