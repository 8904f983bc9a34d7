"""Unit conversions, physical constants and the display unit systems (US customary by
default, metric as a setting), defined once for the truck, the lab, the server, the pages
and the cab screen."""

from __future__ import annotations

from enum import StrEnum
from typing import Any

M_PER_FT = 0.3048
M_PER_MI = 1609.344
MPS_PER_MPH = 0.44704
"""One mile per hour in metres per second (exact: 1609.344 m / 3600 s)."""
MPS_PER_KMH = 1 / 3.6
KG_PER_LB = 0.45359237
"""One avoirdupois pound in kilograms (exact, by definition)."""

STANDARD_GRAVITY_MS2 = 9.80665
"""Standard gravity, m/s² (exact, by definition)."""


class UnitSystem(StrEnum):
    US = "us"
    """miles, feet, mph: the default for US agencies"""
    METRIC = "metric"
    """kilometres, metres, km/h"""


def format_length(m: float, system: UnitSystem) -> str:
    """A length for people: ft or mi (US), m or km (metric), as ``display_units`` says."""
    u = display_units(system)
    part = u["long"] if m >= u["long_from_m"] else u["short"]
    digits = 1 if part is u["long"] else 0
    return f"{m / part['m_per']:.{digits}f} {part['unit']}"


def format_speed(mps: float, system: UnitSystem) -> str:
    """A speed for people: mph (US) or km/h (metric)."""
    u = display_units(system)["speed"]
    return f"{mps / u['mps_per']:.0f} {u['unit']}"


def display_units(system: UnitSystem) -> dict[str, Any]:
    """What a page needs to show lengths and speeds: unit names and metres (m/s) per unit.

    ``short`` is for lengths under ``long_from`` (in metres), ``long`` above it; ``mass``
    is de-icing material, ``spread_rate`` its rate per lane and distance (lb per lane-mile
    in US units: 1 lb/lane-mi = 0.2818 kg/lane-km)."""
    if system is UnitSystem.US:
        return {
            "system": system.value,
            "short": {"unit": "ft", "m_per": M_PER_FT},
            "long": {"unit": "mi", "m_per": M_PER_MI},
            "long_from_m": 0.25 * M_PER_MI,
            "speed": {"unit": "mph", "mps_per": MPS_PER_MPH},
            "mass": {"unit": "lb", "kg_per": KG_PER_LB},
            "spread_rate": {
                "unit": "lb/lane-mi",
                "kg_per_lane_km_per": KG_PER_LB / (M_PER_MI / 1000),
            },
        }
    return {
        "system": system.value,
        "short": {"unit": "m", "m_per": 1.0},
        "long": {"unit": "km", "m_per": 1000.0},
        "long_from_m": 1000.0,
        "speed": {"unit": "km/h", "mps_per": MPS_PER_KMH},
        "mass": {"unit": "kg", "kg_per": 1.0},
        "spread_rate": {"unit": "kg/lane-km", "kg_per_lane_km_per": 1.0},
    }
