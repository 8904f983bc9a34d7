"""Small spherical-earth geodesy: distances, bearings and offsets in WGS 84 degrees.

A sphere of the mean earth radius is accurate to about 0.3 % over the few hundred
metres that a truck covers between GPS fixes, far inside the receiver's own error.
"""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from pyproj import Geod

EARTH_RADIUS_M = 6_371_008.8
"""Mean earth radius (IUGG), metres."""


@cache
def _sphere() -> Geod:
    """pyproj's geodesics on the same sphere as the offsets below (so the two agree).

    Made on first use: pyproj takes ~0.1 s to import, and a replay of RMC fixes (which
    carry their own speed and course) never measures a distance."""
    from pyproj import Geod

    return Geod(a=EARTH_RADIUS_M, f=0.0)


def distance_m(lat1: ArrayLike, lon1: ArrayLike, lat2: ArrayLike, lon2: ArrayLike) -> NDArray:
    """Great-circle distance in metres between points given in degrees (pyproj.Geod)."""
    lat1, lon1, lat2, lon2 = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (lat1, lon1, lat2, lon2))
    )
    _, _, dist = _sphere().inv(lon1, lat1, lon2, lat2)
    return np.asarray(dist, dtype=float)


def bearing_deg(lat1: ArrayLike, lon1: ArrayLike, lat2: ArrayLike, lon2: ArrayLike) -> NDArray:
    """Initial bearing (course) from point 1 to point 2, degrees clockwise from true north."""
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dl = np.radians(np.asarray(lon2) - np.asarray(lon1))
    y = np.sin(dl) * np.cos(p2)
    x = np.cos(p1) * np.sin(p2) - np.sin(p1) * np.cos(p2) * np.cos(dl)
    return np.asarray(np.degrees(np.arctan2(y, x)) % 360.0)


def offset_latlon(
    lat: ArrayLike, lon: ArrayLike, north_m: ArrayLike, east_m: ArrayLike
) -> tuple[NDArray, NDArray]:
    """Move points by small north/east offsets (metres); returns (lat, lon) in degrees.

    A local tangent-plane step, exact to first order; errors are below a millimetre
    for offsets of a few hundred metres away from the poles.
    """
    lat_a = np.asarray(lat, dtype=float)
    dlat = np.degrees(np.asarray(north_m, dtype=float) / EARTH_RADIUS_M)
    dlon = np.degrees(
        np.asarray(east_m, dtype=float) / (EARTH_RADIUS_M * np.cos(np.radians(lat_a)))
    )
    return lat_a + dlat, np.asarray(lon, dtype=float) + dlon


def destination(
    lat: ArrayLike, lon: ArrayLike, course_deg: ArrayLike, distance_m: ArrayLike
) -> tuple[NDArray, NDArray]:
    """Point reached after ``distance_m`` along ``course_deg`` (tangent-plane step)."""
    c = np.radians(course_deg)
    d = np.asarray(distance_m, dtype=float)
    return offset_latlon(lat, lon, d * np.cos(c), d * np.sin(c))


def angle_diff_deg(a: ArrayLike, b: ArrayLike) -> NDArray:
    """Signed smallest difference ``a - b`` between two headings, in (-180, 180]."""
    d = (np.asarray(a, dtype=float) - np.asarray(b, dtype=float) + 180.0) % 360.0 - 180.0
    return np.asarray(np.where(d == -180.0, 180.0, d))
