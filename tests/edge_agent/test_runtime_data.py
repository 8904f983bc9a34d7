"""Synthetic drives for the runtime tests: a run log (sensors + NMEA) and a route package.

A truck drives due north at constant speed from ``LAT0, LON0``; the friction wheel's
lateral force is ``-mu * 900 N`` plus vibration the accelerometer sees and noise. Ice
patches and treatment segments are given in metres from the start, so they coincide with
the agent's odometer (its first fix is at the first sample).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from domain.vocabulary import ApplicatorKind
from edge_agent.gps.geo import destination
from edge_agent.gps.nmea import nmea_checksum
from edge_agent.runlog import ApplicatorMeta, RunMeta, RunWriter, SensorSample

LAT0, LON0 = 45.0, -93.2
T0 = math.floor(datetime.now(UTC).timestamp()) - 1800.0  # half an hour ago: a plausible time
RATE_HZ = 250.0
KNOTS_PER_MPS = 1.0 / 0.514444


def meta(truck_id: str = "plow-17", delay_s: float = 0.25) -> RunMeta:
    return RunMeta(
        truck_id=truck_id,
        sample_rate_hz=RATE_HZ,
        wheel_to_applicator_m=6.0,
        vertical_load_n=900.0,
        slip_angle_deg=6.0,
        applicator=ApplicatorMeta(ApplicatorKind.ZERO_VELOCITY, delay_s),
    )


def _dm(deg: float, width: int) -> tuple[str, float]:
    a = abs(deg)
    d = int(a)
    return f"{d:0{width}d}{(a - d) * 60:07.4f}", deg


def nmea_pair(t: float, lat: float, lon: float, speed_mps: float, course: float) -> list[str]:
    stamp = datetime.fromtimestamp(t, UTC)
    hms = stamp.strftime("%H%M%S") + f".{int(round((t % 1) * 100)):02d}"
    lat_s, _ = _dm(lat, 2)
    lon_s, _ = _dm(lon, 3)
    ns, ew = ("N" if lat >= 0 else "S"), ("E" if lon >= 0 else "W")
    rmc = (
        f"GPRMC,{hms},A,{lat_s},{ns},{lon_s},{ew},{speed_mps * KNOTS_PER_MPS:.2f},"
        f"{course:.1f},{stamp.strftime('%d%m%y')},,,A"
    )
    gga = f"GPGGA,{hms},{lat_s},{ns},{lon_s},{ew},1,08,0.9,250.0,M,-30.0,M,,"
    return [f"${rmc}*{nmea_checksum(rmc):02X}", f"${gga}*{nmea_checksum(gga):02X}"]


def position(s_m: float) -> tuple[float, float]:
    lat, lon = destination(LAT0, LON0, 0.0, s_m)
    return float(lat), float(lon)


@dataclass
class Drive:
    speed_mps: float = 25 * 0.44704
    duration_s: float = 20.0
    ice_m: list[tuple[float, float]] = field(default_factory=list)
    accel_stuck_from_s: float | None = None
    force_missing_s: tuple[float, float] | None = None
    gps_gap_s: tuple[float, float] | None = None
    seed: int = 1

    def mu_at(self, s: np.ndarray) -> np.ndarray:
        mu = np.full(s.shape, 0.85)
        for a, b in self.ice_m:
            mu[(s >= a) & (s < b)] = 0.2
        return mu

    def samples(self) -> list[SensorSample]:
        rng = np.random.default_rng(self.seed)
        n = int(self.duration_s * RATE_HZ)
        t = T0 + np.arange(n) / RATE_HZ
        s = self.speed_mps * (t - T0)
        av = rng.normal(0.0, 1.0, n)
        force = -self.mu_at(s) * 900.0 + 30.0 * av + rng.normal(0.0, 20.0, n)
        al = rng.normal(0.0, 0.05, n)
        if self.accel_stuck_from_s is not None:
            av = np.where(t - T0 >= self.accel_stuck_from_s, 0.0, av)
        if self.force_missing_s is not None:
            a, b = self.force_missing_s
            force = np.where((t - T0 >= a) & (t - T0 < b), np.nan, force)
        return [SensorSample(*row) for row in zip(t, force, av, al, np.zeros(n), strict=True)]

    def nmea(self) -> list[tuple[float, list[str]]]:
        out = []
        for k in range(int(self.duration_s) + 1):
            if self.gps_gap_s and self.gps_gap_s[0] <= k < self.gps_gap_s[1]:
                continue
            t = T0 + k
            lat, lon = position(self.speed_mps * k)
            out.append((t, nmea_pair(t, lat, lon, self.speed_mps, 0.0)))
        return out

    def write_run(self, run_dir: Path, truck: RunMeta | None = None) -> Path:
        with RunWriter(run_dir, truck or meta()) as run:
            for x in self.samples():
                run.sensors.write(*x)
            for _, lines in self.nmea():
                for line in lines:
                    run.gps.write(line)
        return run_dir


def package(
    segments: list[tuple[float, float]],
    spots: tuple[tuple[float, float], ...] = (),
    length_m: float = 600.0,
) -> dict[str, Any]:
    """A route-package/1 with one route due north from the start, as the server sends it."""

    def line(a: float, b: float) -> dict[str, Any]:
        pts = [position(x) for x in np.linspace(a, b, 5)]
        return {"type": "LineString", "coordinates": [[lon, lat, 250.0] for lat, lon in pts]}

    return {
        "format": "route-package/1",
        "truck_id": 1,
        "truck_name": "plow-17",
        "version": 3,
        "etag": '"v3"',
        "generated_at": datetime.now(UTC).isoformat(),
        "mu_threshold": 0.4,
        "spots_since": datetime.now(UTC).isoformat(),
        "routes": [
            {
                "id": 7,
                "name": "test road",
                "length_m": length_m,
                "updated_at": datetime.now(UTC).isoformat(),
                "geometry": line(0.0, length_m),
                "segments": [
                    {
                        "id": 100 + i,
                        "kind": "bridge",
                        "source": "manual",
                        "start_m": a,
                        "end_m": b,
                        "params": {},
                        "geometry": line(a, b),
                    }
                    for i, (a, b) in enumerate(segments)
                ],
            }
        ],
        "slippery_spots": [
            {
                "id": 200 + i,
                "route_id": 7,
                "start_m": a,
                "end_m": b,
                "length_m": b - a,
                "min_mu": 0.2,
                "seen_at": datetime.now(UTC).isoformat(),
                "truck_id": 2,
                "treatment": "not",
                "untreated_m": b - a,
                "geometry": line(a, b),
            }
            for i, (a, b) in enumerate(spots)
        ],
    }
