"""Unit conversions and physical constants, defined once for the truck, the lab and the server."""

from __future__ import annotations

MPS_PER_MPH = 0.44704
"""One mile per hour in metres per second (exact: 1609.344 m / 3600 s)."""

STANDARD_GRAVITY_MS2 = 9.80665
"""Standard gravity, m/s² (exact, by definition)."""
