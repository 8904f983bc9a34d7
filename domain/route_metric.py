"""Metres along a route: one definition for the server, the truck and the editor.

A route is a polyline of WGS 84 ``[lon, lat]`` vertices.

* Its **length** is the sum of its segments' geodesic lengths on the WGS 84 ellipsoid
  (Karney's algorithm: pyproj's ``Geod`` here, geographiclib-geodesic in the editor's
  ``web/js/geom.js``; the two agree to the nanometre).
* A point's **position along it** (``start_m``, ``along_m``) is found on the segment
  nearest to it: the length of the segments before, plus the fraction of that segment at
  the foot of the perpendicular times the segment's geodesic length. Nearest segment and
  foot are taken in a plane local to each segment: ``x = Δlon · cos(φ_mid) · k``,
  ``y = Δlat · k`` about the segment's first vertex (``k`` = metres per degree on a sphere
  of ``EARTH_RADIUS_M``; φ_mid = the segment's mean latitude). The foot at fraction ``t``
  is the vertex interpolation ``a + t · (b − a)`` in lon/lat, so :meth:`point_at` and
  :meth:`locate` are exact inverses. Ties go to the first segment.

The same steps are written in ``web/js/geom.js`` (``RouteLine``); a test evaluates both on
one 30 km route (``tests/browser/test_route_metric.py``). Lines crossing the antimeridian
are not supported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from pyproj import Geod

EARTH_RADIUS_M = 6_371_008.8
"""Mean earth radius (IUGG), metres: only scales the local planes' offsets (``offset_m``)."""
M_PER_DEG = EARTH_RADIUS_M * math.pi / 180.0
WGS84 = Geod(ellps="WGS84")


class RouteMetric:
    """Length of a route line, and where along it a point lies (see the module's text)."""

    def __init__(self, coords: Sequence[Sequence[float]] | NDArray[np.float64]) -> None:
        arr = np.asarray([c[:2] for c in coords], dtype=float)
        if arr.ndim != 2 or arr.shape[0] < 1:
            raise ValueError("a route line needs at least one [lon, lat] vertex")
        self.lon: NDArray[np.float64] = arr[:, 0]
        self.lat: NDArray[np.float64] = arr[:, 1]
        if arr.shape[0] > 1:
            _, _, seg = WGS84.inv(self.lon[:-1], self.lat[:-1], self.lon[1:], self.lat[1:])
            self.seg_m = np.asarray(seg, dtype=float)
        else:
            self.seg_m = np.zeros(0)
        self.cum_m = np.concatenate([[0.0], np.cumsum(self.seg_m)])
        self._cos = np.cos(np.radians((self.lat[:-1] + self.lat[1:]) / 2))
        self._dx = (self.lon[1:] - self.lon[:-1]) * self._cos
        self._dy = self.lat[1:] - self.lat[:-1]

    @property
    def length_m(self) -> float:
        return float(self.cum_m[-1])

    def locate(self, lon: float, lat: float) -> tuple[float, float]:
        """``(along_m, offset_m)`` of the point: metres along the route at the foot of the
        perpendicular on the nearest segment, and its distance from the line."""
        if self.seg_m.size == 0:
            off = math.hypot((lon - self.lon[0]) * math.cos(math.radians(lat)), lat - self.lat[0])
            return 0.0, off * M_PER_DEG
        px = (lon - self.lon[:-1]) * self._cos
        py = lat - self.lat[:-1]
        l2 = self._dx**2 + self._dy**2
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(l2 > 0, (px * self._dx + py * self._dy) / l2, 0.0)
        t = np.clip(t, 0.0, 1.0)
        d = np.hypot(px - t * self._dx, py - t * self._dy)
        i = int(np.argmin(d))
        return float(self.cum_m[i] + t[i] * self.seg_m[i]), float(d[i] * M_PER_DEG)

    def point_at(self, along_m: float) -> tuple[float, float]:
        """``(lon, lat)`` of the point ``along_m`` metres from the start (clamped)."""
        if self.seg_m.size == 0:
            return float(self.lon[0]), float(self.lat[0])
        s = min(max(along_m, 0.0), self.length_m)
        i = int(np.searchsorted(self.cum_m, s, side="right")) - 1
        i = min(max(i, 0), self.seg_m.size - 1)
        t = (s - self.cum_m[i]) / self.seg_m[i] if self.seg_m[i] > 0 else 0.0
        return (
            float(self.lon[i] + t * (self.lon[i + 1] - self.lon[i])),
            float(self.lat[i] + t * (self.lat[i + 1] - self.lat[i])),
        )

    def bearing_deg(self, along_m: float) -> float:
        """Direction of the route at ``along_m``, degrees clockwise from north (local plane)."""
        if self.seg_m.size == 0:
            return 0.0
        s = min(max(along_m, 0.0), self.length_m)
        i = int(np.searchsorted(self.cum_m, s, side="right")) - 1
        i = min(max(i, 0), self.seg_m.size - 1)
        return math.degrees(math.atan2(self._dx[i], self._dy[i])) % 360.0

    def sub_coords(self, start_m: float, end_m: float) -> list[tuple[float, float]]:
        """The line from ``start_m`` to ``end_m`` (clamped) as ``(lon, lat)`` vertices: the
        two ends and every vertex strictly between them."""
        a = min(max(start_m, 0.0), self.length_m)
        b = min(max(end_m, a), self.length_m)
        inner = np.flatnonzero((self.cum_m > a) & (self.cum_m < b))
        mid = [(float(self.lon[i]), float(self.lat[i])) for i in inner]
        return [self.point_at(a), *mid, self.point_at(b)]
