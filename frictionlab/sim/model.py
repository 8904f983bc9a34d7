"""What a scenario is: a road, its surfaces and bumps, a drive, weaving, faults, a truck.

Plain frozen data; :mod:`frictionlab.sim.scenario` reads it from files and validates it.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from domain.units import MPS_PER_MPH
from frictionlab.sim.truck import TruckParams

MPH = MPS_PER_MPH
"""One mile per hour in m/s."""
KMH = 1 / 3.6
FOOT = 0.3048

SPEED_UNITS = {"mph": MPH, "kmh": KMH, "mps": 1.0}

ISO_8608_GD0 = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6}
"""Geometric-mean displacement PSD Gd(n0) of the ISO 8608 road classes, m³ (n0 = 0.1 cycle/m)."""

SURFACE_MU = {
    "dry_asphalt": 0.85,
    "wet_asphalt": 0.70,
    "soft_ice": 0.45,
    "slush": 0.45,
    "packed_snow": 0.32,
    "slippery_sheet": 0.30,
    "black_ice": 0.18,
    "hard_ice": 0.15,
}
"""Tyre-road friction of the named surfaces (report §2.9: asphalt 0.8-0.9, ice 0.1-0.3)."""


@dataclass(frozen=True)
class Surface:
    """A stretch of road surface; μ ramps from the previous surface over ``transition_m``."""

    name: str
    start_m: float
    end_m: float
    mu: float
    transition_m: float = 3.0


@dataclass(frozen=True)
class Bump:
    """A raised-cosine bump (negative height: a pothole) across the lane."""

    at_m: float
    height_m: float
    length_m: float = 0.5


@dataclass(frozen=True)
class Road:
    points: tuple[tuple[float, float, float], ...]
    """Polyline vertices: (lat, lon, elevation_m), WGS 84 degrees."""
    roughness_gd0: float
    """ISO 8608 Gd(n0), m³."""
    default_surface: str
    default_mu: float
    surfaces: tuple[Surface, ...] = ()
    bumps: tuple[Bump, ...] = ()
    curve_smoothing_m: float = 15.0


@dataclass(frozen=True)
class Speed:
    """The drive: constant, by distance or by time (knots in m or s, speeds in m/s)."""

    kind: Literal["constant", "by_distance", "by_time"]
    knots: tuple[tuple[float, float], ...]
    max_lat_accel_ms2: float = 3.0
    """Curves are taken no faster than this lateral acceleration allows."""
    max_accel_ms2: float = 1.5
    max_brake_ms2: float = 2.5


@dataclass(frozen=True)
class Weave:
    """Sinusoidal steering: lateral acceleration ``amplitude_ms2`` with ``period_s``."""

    start: float
    end: float
    by: Literal["distance", "time"]
    amplitude_ms2: float
    period_s: float


@dataclass(frozen=True)
class Faults:
    drop_rate: float = 0.0
    """Probability that a sample starts a gap of dropped samples."""
    drop_burst_max: int = 1
    """Gaps last 1..drop_burst_max samples."""
    nan_rate: float = 0.0
    """Probability that a sensor cell is NaN."""
    accel_stuck_at_s: float | None = None
    """From this time (s after the start) the accelerometer repeats its last reading."""
    accel_dead_at_s: float | None = None
    """From this time the accelerometer reads 0."""
    accel_axis: str = "acc_vert_ms2"
    gps_outages: tuple[tuple[float, float], ...] = ()
    """(start_s, end_s) intervals with void fixes (RMC V, GGA quality 0)."""


@dataclass(frozen=True)
class Calibration:
    """A drive over surveyed stretches of known μ, for ``edge-agent calibrate``."""

    enabled: bool = True
    speed_mps: float = 25 * MPH
    stretches: tuple[tuple[str, float, float], ...] = (
        ("dry_asphalt", 150.0, SURFACE_MU["dry_asphalt"]),
        ("hard_ice", 100.0, SURFACE_MU["hard_ice"]),
        ("dry_asphalt", 100.0, SURFACE_MU["dry_asphalt"]),
    )
    """(surface, length_m, μ) in driving order."""
    transition_m: float = 2.0
    margin_m: float = 3.0
    """Labels stop this far (plus five relaxation lengths) from each surface change."""
    weave_amplitude_ms2: float = 1.5
    """Gentle weaving over the last stretch, so the lateral share (m a_lat) can be fitted
    (0: drive straight)."""
    weave_period_s: float = 3.0


@dataclass(frozen=True)
class Scenario:
    name: str
    road: Road
    speed: Speed
    seed: int = 0
    description: str = ""
    start_time: dt.datetime = dt.datetime(2009, 2, 10, 15, 0, tzinfo=dt.UTC)
    weaves: tuple[Weave, ...] = ()
    faults: Faults = field(default_factory=Faults)
    truck: TruckParams = field(default_factory=TruckParams)
    calibration: Calibration = field(default_factory=Calibration)
    source: str = "<dict>"

    def with_truck(self, **changes: Any) -> Scenario:
        return replace(self, truck=replace(self.truck, **changes))
