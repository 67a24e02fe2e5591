"""Scenario: every parameter of one simulated day, with validation and parsing.

A :class:`Scenario` is a frozen value. Build it directly, from a TOML file
(:meth:`Scenario.from_toml`) or from a mapping (:meth:`Scenario.from_dict`); the command line
uses the latter. Degrees and human units live here, at the configuration edge; the physics core
works in km, radians and seconds.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from qsatnet import constants as C
from qsatnet.errors import QsatnetError

# The one list of schedulers (qsatnet.schedule implements them) and of amplitude normalisations
# (qsatnet.source.fock_amplitudes).
SCHEDULERS = ("greedy-backoff", "global-greedy", "exact")
NORMALIZATIONS = ("physical", "legacy")


@dataclass(frozen=True)
class OrbitPlane:
    """One circular orbital plane with evenly phased satellites.

    Attributes:
        inclination_deg: inclination in [0, 180] deg.
        count: number of satellites in the plane, >= 1.
        raan_deg: right ascension of the ascending node at t = 0, deg.
    """

    inclination_deg: float
    count: int
    raan_deg: float = 0.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.inclination_deg) or not 0.0 <= self.inclination_deg <= 180.0:
            raise QsatnetError(
                f"inclination {self.inclination_deg:g} deg is outside [0, 180]; "
                "give an inclination between 0 and 180 deg"
            )
        if isinstance(self.count, bool) or int(self.count) != self.count or self.count < 1:
            raise QsatnetError(
                f"satellite count {self.count} in the {self.inclination_deg:g} deg plane must be "
                "a whole number >= 1"
            )
        if not math.isfinite(self.raan_deg):
            raise QsatnetError(f"RAAN {self.raan_deg} deg is not finite; give degrees")
        object.__setattr__(self, "count", int(self.count))

    @classmethod
    def parse(cls, text: str) -> OrbitPlane:
        """Parse ``INC_DEG:COUNT[:RAAN_DEG]``, e.g. ``53:22`` or ``97.6:10:45``."""
        parts = text.split(":")
        if len(parts) not in (2, 3):
            raise QsatnetError(
                f"orbit '{text}' is malformed; write INC_DEG:COUNT or INC_DEG:COUNT:RAAN_DEG, "
                "e.g. 53:22"
            )
        try:
            inc = float(parts[0])
            raan = float(parts[2]) if len(parts) == 3 else 0.0
        except ValueError:
            raise QsatnetError(
                f"orbit '{text}' is malformed: angles must be numbers, e.g. 53:22:0"
            ) from None
        try:
            count = int(parts[1])
        except ValueError:
            raise QsatnetError(
                f"orbit '{text}' is malformed: the count '{parts[1]}' must be a whole number"
            ) from None
        try:
            return cls(inc, count, raan)
        except QsatnetError as exc:
            raise QsatnetError(f"orbit '{text}': {exc}") from None


def _default_orbits() -> tuple[OrbitPlane, ...]:
    # Reference constellation: 100 satellites in 5 planes, 20 each.
    return tuple(OrbitPlane(inc, 20) for inc in (30.0, 60.0, 90.0, 120.0, 150.0))


@dataclass(frozen=True)
class Scenario:
    """All parameters of one simulated day. Defaults are the reference scenario (SPEC.md s.1-4).

    Attributes:
        orbits: the orbital planes.
        altitude_km: circular-orbit altitude above the spherical Earth.
        duration_s, step_s: the time grid t = 0, step, ... < duration (2880 samples by default).
        min_elevation_deg: visibility threshold at both stations of a pair.
        stations: ``population``, ``random-land`` or a CSV path; ``station_seed`` and
            ``station_count`` select the random-land draw and the size of built-in sets.
        scheduler: ``greedy-backoff``, ``global-greedy`` or ``exact``.
        j2: add J2 nodal precession of the RAAN (off by default, as in the reference).
        The remaining fields are the link, source and detection parameters of SPEC.md s.3-4.
    """

    orbits: tuple[OrbitPlane, ...] = field(default_factory=_default_orbits)
    altitude_km: float = C.ALTITUDE_KM
    duration_s: float = C.DURATION_S
    step_s: float = C.STEP_S
    min_elevation_deg: float = C.MIN_ELEVATION_DEG
    stations: str = "population"
    station_seed: int = 0
    station_count: int = 100
    scheduler: str = "greedy-backoff"
    j2: bool = False
    wavelength_nm: float = C.WAVELENGTH_M * 1e9
    tx_radius_m: float = C.TX_RADIUS_M
    rx_radius_m: float = C.RX_RADIUS_M
    tx_efficiency: float = C.TX_EFFICIENCY
    rx_efficiency: float = C.RX_EFFICIENCY
    atmosphere_thickness_km: float = C.ATMOSPHERE_THICKNESS_KM
    extinction_per_km: float = C.EXTINCTION_PER_KM
    mean_photon_number: float = C.MEAN_PHOTON_NUMBER
    amplitude_normalization: str = "physical"
    repetition_rate_hz: float = C.REPETITION_RATE_HZ
    sky_radiance_uw_per_cm2_sr_nm: float = 1e-3
    fov_sr: float = C.FOV_SR
    filter_bandwidth_nm: float = C.FILTER_BANDWIDTH_M * 1e9
    detection_window_ns: float = C.DETECTION_WINDOW_S * 1e9
    min_rate_epr_per_s: float = C.MIN_RATE_EPR_PER_S
    min_fidelity: float = C.MIN_FIDELITY

    def __post_init__(self) -> None:
        orbits = tuple(
            o if isinstance(o, OrbitPlane) else OrbitPlane(*o) for o in self.orbits
        )
        object.__setattr__(self, "orbits", orbits)
        if not orbits:
            raise QsatnetError("the scenario has no orbital plane; give at least one orbit")
        positive = (
            "altitude_km", "duration_s", "step_s", "wavelength_nm", "tx_radius_m", "rx_radius_m",
            "tx_efficiency", "rx_efficiency", "mean_photon_number", "repetition_rate_hz",
            "fov_sr", "filter_bandwidth_nm", "detection_window_ns",
        )
        for name in positive:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise QsatnetError(f"{name} = {value!r} must be a positive number")
        non_negative = (
            "atmosphere_thickness_km", "extinction_per_km", "sky_radiance_uw_per_cm2_sr_nm",
            "min_rate_epr_per_s",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise QsatnetError(f"{name} = {value!r} must be a number >= 0")
        for name in ("tx_efficiency", "rx_efficiency"):
            if getattr(self, name) > 1:
                raise QsatnetError(f"{name} = {getattr(self, name)} must lie in (0, 1]")
        if not 0.0 <= self.min_elevation_deg < 90.0:
            raise QsatnetError(
                f"min_elevation_deg = {self.min_elevation_deg} must lie in [0, 90)"
            )
        if not 0.0 <= self.min_fidelity <= 1.0:
            raise QsatnetError(f"min_fidelity = {self.min_fidelity} must lie in [0, 1]")
        if self.scheduler not in SCHEDULERS:
            raise QsatnetError(
                f"unknown scheduler '{self.scheduler}'; use one of {', '.join(SCHEDULERS)}"
            )
        if self.amplitude_normalization not in NORMALIZATIONS:
            raise QsatnetError(
                f"unknown amplitude_normalization '{self.amplitude_normalization}'; "
                f"use one of {', '.join(NORMALIZATIONS)}"
            )
        if self.step_s > self.duration_s:
            raise QsatnetError(
                f"step_s = {self.step_s} is longer than duration_s = {self.duration_s}; "
                "give a step shorter than the duration"
            )
        for name in ("station_seed", "station_count"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise QsatnetError(f"{name} = {value!r} must be a whole number >= 0")
        if self.station_count < 2:
            raise QsatnetError(f"station_count = {self.station_count} must be at least 2")

    # --- derived values ---
    @property
    def n_satellites(self) -> int:
        return sum(o.count for o in self.orbits)

    @property
    def n_samples(self) -> int:
        # t = 0, step, ..., strictly below the duration (86400 / 30 -> 2880 samples).
        return int(math.ceil(self.duration_s / self.step_s - 1e-9))

    def with_orbits(self, orbits) -> Scenario:
        """A copy with other orbital planes (used by the optimisers)."""
        return dataclasses.replace(self, orbits=tuple(orbits))

    def replace(self, **changes: Any) -> Scenario:
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    # --- parsing ---
    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, data: dict[str, Any], origin: str = "scenario") -> Scenario:
        """Build a scenario from a mapping; unknown keys are an error naming the key.

        ``orbits`` is a list of tables ``{inclination_deg, count, raan_deg?}``, of
        ``[inc, count, raan?]`` lists, or of ``"INC:COUNT[:RAAN]"`` strings.
        """
        names = cls.field_names()
        unknown = [k for k in data if k not in names]
        if unknown:
            raise QsatnetError(
                f"{origin}: unknown key '{unknown[0]}'; valid keys are {', '.join(names)}"
            )
        kwargs = dict(data)
        if "orbits" in kwargs:
            kwargs["orbits"] = tuple(_parse_orbit(o, origin) for o in kwargs["orbits"])
        types = {f.name: f.type for f in dataclasses.fields(cls)}
        for key, value in kwargs.items():
            if key == "orbits":
                continue
            expected = types[key]
            if expected == "str" and not isinstance(value, str):
                raise QsatnetError(f"{origin}: {key} = {value!r} must be a string")
            if expected == "bool" and not isinstance(value, bool):
                raise QsatnetError(f"{origin}: {key} = {value!r} must be true or false")
            if expected == "float" and (isinstance(value, bool) or not isinstance(value, (int, float))):
                raise QsatnetError(f"{origin}: {key} = {value!r} must be a number")
            if expected == "float":
                kwargs[key] = float(value)
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, path: str | Path) -> Scenario:
        """Load a scenario from a TOML file (top-level keys are :class:`Scenario` fields).

        Example::

            altitude_km = 550
            stations = "population"
            [[orbits]]
            inclination_deg = 53
            count = 22
        """
        path = Path(path)
        if not path.is_file():
            raise QsatnetError(f"config file '{path}' does not exist; give the path of a TOML file")
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise QsatnetError(f"{path}: not valid TOML ({exc}); fix the syntax") from None
        return cls.from_dict(data, origin=str(path))

    def to_dict(self) -> dict[str, Any]:
        """A plain mapping that :meth:`from_dict` turns back into an equal scenario."""
        out = dataclasses.asdict(self)
        out["orbits"] = [dataclasses.asdict(o) for o in self.orbits]
        return out


def _parse_orbit(item: Any, origin: str) -> OrbitPlane:
    if isinstance(item, OrbitPlane):
        return item
    if isinstance(item, str):
        return OrbitPlane.parse(item)
    if isinstance(item, dict):
        allowed = {"inclination_deg", "count", "raan_deg"}
        unknown = set(item) - allowed
        if unknown:
            raise QsatnetError(
                f"{origin}: unknown orbit key '{sorted(unknown)[0]}'; "
                "valid keys are inclination_deg, count, raan_deg"
            )
        if "inclination_deg" not in item or "count" not in item:
            raise QsatnetError(f"{origin}: an orbit needs inclination_deg and count")
        return OrbitPlane(float(item["inclination_deg"]), item["count"], float(item.get("raan_deg", 0.0)))
    if isinstance(item, (list, tuple)) and len(item) in (2, 3):
        return OrbitPlane(float(item[0]), item[1], float(item[2]) if len(item) == 3 else 0.0)
    raise QsatnetError(
        f"{origin}: orbit {item!r} is malformed; use {{inclination_deg = 53, count = 22}}"
    )
