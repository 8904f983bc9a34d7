"""The friction wheel's position at any sample time, from 1 Hz GPS fixes.

Two forms, because the truck and the office need different things:

* :class:`FixTrack` (offline, replay and maps): interpolates between the fixes that
  bracket the sample time. Between fixes one second apart the truck moves at most
  ~30 m; on a 100 m radius curve the straight chord is within 0.5 m of the arc,
  well inside the receiver's own error, so interpolation is linear in lat/lon.
* :class:`DeadReckoner` (real time, causal): extrapolates from the last fix along its
  course at its speed. It never uses a fix later than the sample time.

A GGA-only receiver gives no speed or course; both then take them from the fix before
(:func:`with_motion`: distance and bearing over the time between the two), so the wheel
is still moved on between fixes.

Both return a :class:`Position` carrying its ``age_s``: how far in time the position is
from the fix it rests on (for interpolation, the nearer of the two bracketing fixes).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from edge_agent.gps.geo import angle_diff_deg, bearing_deg, destination, distance_m
from edge_agent.gps.nmea import Fix

MOTION_MAX_GAP_S = 5.0
"""speed and course are derived only from a fix at most this long before"""
MOTION_MIN_MOVE_M = 2.0
"""closer than this (under 2 m/s at 1 Hz, or GPS jitter at a stop), no course is derived"""


def with_motion(prev: Fix | None, fix: Fix) -> Fix:
    """``fix`` with the speed and course it lacks (a GGA-only receiver) derived from
    ``prev``: the distance and bearing between the two over the time between them."""
    if fix.speed_mps is not None and fix.course_deg is not None:
        return fix
    if prev is None or not (0.0 < fix.t - prev.t <= MOTION_MAX_GAP_S):
        return fix
    dist = float(distance_m(prev.lat, prev.lon, fix.lat, fix.lon))
    speed = fix.speed_mps if fix.speed_mps is not None else dist / (fix.t - prev.t)
    course = fix.course_deg
    if course is None and dist >= MOTION_MIN_MOVE_M:
        course = float(bearing_deg(prev.lat, prev.lon, fix.lat, fix.lon))
    return replace(fix, speed_mps=speed, course_deg=course)


Method = Literal["fix", "interpolated", "extrapolated"]


@dataclass(frozen=True, slots=True)
class Position:
    """Where the wheel was at device time ``t`` and how that was derived."""

    t: float
    lat: float
    lon: float
    speed_mps: float | None
    course_deg: float | None
    altitude_m: float | None
    fix_t: float
    """Time of the fix this position rests on (the nearer one when interpolating)."""
    age_s: float
    """``|t - fix_t|``, seconds."""
    method: Method


@dataclass(frozen=True, slots=True)
class PositionArrays:
    """Vectorised positions for many sample times; ``valid`` is False where there is none."""

    lat: NDArray
    lon: NDArray
    age_s: NDArray
    valid: NDArray


class FixTrack:
    """Offline interpolation between GPS fixes.

    Parameters
    ----------
    fixes
        Fixes in increasing time (as :class:`~edge_agent.gps.nmea.NmeaParser` emits them).
    max_gap_s
        Fixes further apart than this are not interpolated across (a GPS outage): the
        samples in the gap get a position only within ``max_extrapolation_s`` of the
        fix before it.
    max_extrapolation_s
        How far past a fix (after the last one, or into an outage) to dead-reckon.
        Before the first fix there is no position.
    """

    def __init__(
        self,
        fixes: Sequence[Fix],
        *,
        max_gap_s: float = 5.0,
        max_extrapolation_s: float = 2.0,
    ) -> None:
        self.fixes: list[Fix] = []
        for f in fixes:
            self.fixes.append(with_motion(self.fixes[-1] if self.fixes else None, f))
        self._t = np.array([f.t for f in self.fixes], dtype=float)
        self._t_list = self._t.tolist()
        if self._t.size > 1 and np.any(np.diff(self._t) <= 0):
            raise ValueError("fixes must be in strictly increasing time")
        self._lat = np.array([f.lat for f in self.fixes], dtype=float)
        self._lon = np.array([f.lon for f in self.fixes], dtype=float)
        self.max_gap_s = max_gap_s
        self.max_extrapolation_s = max_extrapolation_s

    def __len__(self) -> int:
        return len(self.fixes)

    def at(self, t: float) -> Position | None:
        """Position at ``t``, or ``None`` before the first fix or deep in an outage."""
        if not self.fixes or t < self._t[0]:
            return None
        i = bisect.bisect_right(self._t_list, t) - 1  # last fix at or before t
        f0 = self.fixes[i]
        if t == f0.t:
            return _at_fix(f0, t)
        if i + 1 < len(self.fixes) and self.fixes[i + 1].t - f0.t <= self.max_gap_s:
            return _interpolate(f0, self.fixes[i + 1], t)
        if t - f0.t <= self.max_extrapolation_s:
            return extrapolate(f0, t)
        return None

    def at_many(self, t: ArrayLike) -> PositionArrays:
        """Vectorised :meth:`at` for the lat/lon and age (no speed or course)."""
        ts = np.asarray(t, dtype=float)
        n = ts.shape
        lat, lon = np.full(n, np.nan), np.full(n, np.nan)
        age = np.full(n, np.nan)
        if not self.fixes:
            return PositionArrays(lat, lon, age, np.zeros(n, dtype=bool))
        i = np.searchsorted(self._t, ts, side="right") - 1
        ok = i >= 0
        ic = np.clip(i, 0, len(self._t) - 1)
        jn = np.clip(ic + 1, 0, len(self._t) - 1)
        t0, t1 = self._t[ic], self._t[jn]
        inner = ok & (jn > ic) & (t1 - t0 <= self.max_gap_s)
        frac = np.where(inner, (ts - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)
        lat = np.where(inner, self._lat[ic] + frac * (self._lat[jn] - self._lat[ic]), lat)
        lon = np.where(inner, self._lon[ic] + frac * (self._lon[jn] - self._lon[ic]), lon)
        age = np.where(inner, np.minimum(ts - t0, t1 - ts), age)
        outer = ok & ~inner & (ts - t0 <= self.max_extrapolation_s)
        for k in np.flatnonzero(outer):
            p = extrapolate(self.fixes[int(ic[k])], float(ts[k]))
            lat[k], lon[k], age[k] = p.lat, p.lon, p.age_s
        return PositionArrays(lat, lon, age, inner | outer)


class DeadReckoner:
    """Causal position for real time: the last fix, moved on by its speed and course.

    Parameters
    ----------
    max_age_s
        Beyond this time since the last fix there is no position (``None``).
    """

    def __init__(self, *, max_age_s: float = 5.0) -> None:
        self.max_age_s = max_age_s
        self.last_fix: Fix | None = None

    def update(self, fix: Fix) -> None:
        """Take a new fix (fixes older than the current one are ignored)."""
        if self.last_fix is None or fix.t > self.last_fix.t:
            self.last_fix = with_motion(self.last_fix, fix)

    def at(self, t: float) -> Position | None:
        """Position at ``t`` from the last fix at or before it, or ``None``."""
        f = self.last_fix
        if f is None or t < f.t or t - f.t > self.max_age_s:
            return None
        return _at_fix(f, t) if t == f.t else extrapolate(f, t)


def extrapolate(fix: Fix, t: float) -> Position:
    """Dead-reckon from ``fix`` to ``t`` along its course at its speed.

    Without speed or course (a GGA-only fix) the position is held.
    """
    dt_s = t - fix.t
    lat, lon = fix.lat, fix.lon
    if fix.speed_mps is not None and fix.course_deg is not None and dt_s != 0:
        la, lo = destination(fix.lat, fix.lon, fix.course_deg, fix.speed_mps * dt_s)
        lat, lon = float(la), float(lo)
    return Position(
        t=t,
        lat=lat,
        lon=lon,
        speed_mps=fix.speed_mps,
        course_deg=fix.course_deg,
        altitude_m=fix.altitude_m,
        fix_t=fix.t,
        age_s=abs(dt_s),
        method="extrapolated",
    )


def _at_fix(fix: Fix, t: float) -> Position:
    return Position(
        t, fix.lat, fix.lon, fix.speed_mps, fix.course_deg, fix.altitude_m, fix.t, 0.0, "fix"
    )


def _interpolate(f0: Fix, f1: Fix, t: float) -> Position:
    a = (t - f0.t) / (f1.t - f0.t)
    near = f0 if a <= 0.5 else f1
    course: float | None = None
    if f0.course_deg is not None and f1.course_deg is not None:
        course = float((f0.course_deg + a * angle_diff_deg(f1.course_deg, f0.course_deg)) % 360)
    return Position(
        t=t,
        lat=f0.lat + a * (f1.lat - f0.lat),
        lon=f0.lon + a * (f1.lon - f0.lon),
        speed_mps=_lerp(f0.speed_mps, f1.speed_mps, a),
        course_deg=course,
        altitude_m=_lerp(f0.altitude_m, f1.altitude_m, a),
        fix_t=near.t,
        age_s=min(t - f0.t, f1.t - t),
        method="interpolated",
    )


def _lerp(x0: float | None, x1: float | None, a: float) -> float | None:
    if x0 is None or x1 is None:
        return x0 if a <= 0.5 else x1
    return x0 + a * (x1 - x0)
