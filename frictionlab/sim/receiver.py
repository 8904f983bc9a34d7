"""The simulated GPS receiver: Garmin-style RMC, GGA, GSA and PGRME at 1 Hz.

Position error is a first-order Gauss-Markov process per axis (standard deviation
``gps_error_m``, correlation time ``gps_error_tau_s``): it wanders by metres over minutes
the way a consumer receiver's does, instead of jumping from fix to fix. Altitude is the
road's elevation plus the antenna height plus its own slower error. Speed and course
come from the true motion with small white errors; below walking pace the course is held,
as receivers do. Checksums are rendered by pynmea2.
"""

from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pynmea2
from numpy.typing import NDArray

from edge_agent.gps.geo import offset_latlon
from edge_agent.gps.nmea import KNOT_MPS
from frictionlab.sim.truck import TruckParams

GEOID_SEPARATION_M = -29.0
"""Geoid height above the WGS 84 ellipsoid in Minnesota (EGM96), metres."""


def gauss_markov(
    n: int, sigma: float, tau_s: float, dt_s: float, rng: np.random.Generator
) -> NDArray:
    """A stationary first-order Gauss-Markov sequence (starts in its steady state)."""
    phi = math.exp(-dt_s / tau_s)
    w = rng.standard_normal(n) * sigma * math.sqrt(1 - phi * phi)
    out = np.empty(n)
    x = rng.standard_normal() * sigma
    for i in range(n):
        x = phi * x + (w[i] if i else 0.0)
        out[i] = x
    return out


def receiver_sentences(
    fix_t: NDArray,
    lat: NDArray,
    lon: NDArray,
    elevation_m: NDArray,
    speed_mps: NDArray,
    course_deg: NDArray,
    void: NDArray,
    truck: TruckParams,
    rng: np.random.Generator,
) -> list[str]:
    """Sentences for fixes at UTC epoch times ``fix_t`` with the true state given per fix."""
    n = fix_t.size
    e_n = gauss_markov(n, truck.gps_error_m, truck.gps_error_tau_s, 1.0, rng)
    e_e = gauss_markov(n, truck.gps_error_m, truck.gps_error_tau_s, 1.0, rng)
    e_h = gauss_markov(n, truck.gps_altitude_error_m, 2 * truck.gps_error_tau_s, 1.0, rng)
    mlat, mlon = offset_latlon(lat, lon, e_n, e_e)
    alt = elevation_m + truck.antenna_height_m + e_h
    spd = np.abs(speed_mps + 0.05 * rng.standard_normal(n))
    crs_noise = np.degrees(0.05 / np.maximum(speed_mps, 0.5)) * rng.standard_normal(n)
    out: list[str] = []
    held_course = float(course_deg[0]) if n else 0.0
    for i in range(n):
        stamp = dt.datetime.fromtimestamp(float(fix_t[i]), dt.UTC)
        if speed_mps[i] >= 0.3:
            held_course = float((course_deg[i] + crs_noise[i]) % 360.0)
        if void[i]:
            out.extend(_void(stamp))
            continue
        out.extend(
            _fix(
                stamp,
                float(mlat[i]),
                float(mlon[i]),
                float(alt[i]),
                float(spd[i]),
                held_course,
                truck,
            )
        )
    return out


def _fix(
    stamp: dt.datetime,
    lat: float,
    lon: float,
    alt: float,
    speed_mps: float,
    course: float,
    truck: TruckParams,
) -> list[str]:
    hms, dmy = stamp.strftime("%H%M%S"), stamp.strftime("%d%m%y")
    la, ns = _dm(lat, 2), "N" if lat >= 0 else "S"
    lo, ew = _dm(lon, 3), "E" if lon >= 0 else "W"
    knots = speed_mps / KNOT_MPS
    rmc = pynmea2.RMC(
        "GP",
        "RMC",
        (hms, "A", la, ns, lo, ew, f"{knots:05.1f}", f"{course:05.1f}", dmy, "000.9", "E", "A"),
    )
    gga = pynmea2.GGA(
        "GP",
        "GGA",
        (
            hms,
            la,
            ns,
            lo,
            ew,
            str(truck.gps_quality),
            "09",
            "0.9",
            f"{alt:.1f}",
            "M",
            f"{GEOID_SEPARATION_M:.1f}",
            "M",
            "",
            "",
        ),
    )
    gsa = pynmea2.GSA(
        "GP",
        "GSA",
        (
            "A",
            "3",
            "02",
            "05",
            "10",
            "12",
            "13",
            "15",
            "18",
            "24",
            "29",
            "",
            "",
            "",
            "1.6",
            "0.9",
            "1.3",
        ),
    )
    epe = 2.0 * truck.gps_error_m
    grme = pynmea2.ProprietarySentence(
        "GRM", ["E", f"{epe:.1f}", "M", f"{1.5 * epe:.1f}", "M", f"{1.8 * epe:.1f}", "M"]
    )
    return [rmc.render(), gga.render(), gsa.render(), grme.render()]


def _void(stamp: dt.datetime) -> list[str]:
    hms, dmy = stamp.strftime("%H%M%S"), stamp.strftime("%d%m%y")
    rmc = pynmea2.RMC("GP", "RMC", (hms, "V", "", "", "", "", "", "", dmy, "", "", "N"))
    gga = pynmea2.GGA(
        "GP", "GGA", (hms, "", "", "", "", "0", "00", "99.9", "", "M", "", "M", "", "")
    )
    gsa = pynmea2.GSA("GP", "GSA", ("A", "1", *([""] * 12), "99.9", "99.9", "99.9"))
    return [rmc.render(), gga.render(), gsa.render()]


def _dm(deg: float, width: int) -> str:
    """Degrees as NMEA ``d..dmm.mmmm`` (4 decimals of minutes: 0.2 m)."""
    a = abs(deg)
    d = int(a)
    m = round((a - d) * 60.0, 4)
    if m >= 60.0:
        d, m = d + 1, 0.0
    return f"{d:0{width}d}{m:07.4f}"
