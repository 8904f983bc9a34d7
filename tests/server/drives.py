"""Synthetic 1 Hz drives of known geometry: city corners, stops, a parking-lot loop, hills.

The truck drives a road made of straight legs joined by arcs (``Leg``), at a speed that
slows for corners and stops where told; fixes come once a second with a GPS error that
wanders slowly (an Ornstein-Uhlenbeck bias, as real receivers show) plus white jitter.
The true road (without the parking-lot loop) is returned so tests can measure the route
line made from the fixes against it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shapely import LineString, Point
from shapely.ops import substring

from server.services.route_geometry import LocalProjection

PROJ = LocalProjection(-93.2, 45.0)


@dataclass(frozen=True)
class Leg:
    """Turn by ``turn_deg`` (left positive) on an arc of ``radius_m``, then go straight."""

    length_m: float
    turn_deg: float = 0.0
    radius_m: float = 12.0
    stop_s: float = 0.0
    """stand still this long before the turn (a stop sign, a red light)"""
    grade_pct: float = 0.0
    """grade of this leg's straight part"""


@dataclass
class Drive:
    """Fixes (projected metres and lon/lat), their speed, and the true road line."""

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    speed_mps: np.ndarray
    road: LineString
    """the road driven (no parking-lot loop), metres"""
    road_z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x_true_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    y_true_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    in_loop: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    """fixes taken while driving the parking-lot loop"""

    @property
    def road_driven(self) -> LineString:
        """The road from the first fix to the last (what a route line can cover)."""
        a = self.road.project(Point(self.x_true_m[0], self.y_true_m[0]))
        b = self.road.project(Point(self.x_true_m[-1], self.y_true_m[-1]))
        part = substring(self.road, a, b)
        assert isinstance(part, LineString)
        return part

    def lonlat(self) -> tuple[np.ndarray, np.ndarray]:
        return PROJ.inverse(self.x_m, self.y_m)

    @property
    def moving(self) -> np.ndarray:
        return self.speed_mps > 1.0


def _road(legs: list[Leg], step_m: float = 0.5) -> tuple[np.ndarray, list[float], list[float]]:
    """Dense road points [x, y, z], the along-distance of each leg's turn start, stop times."""
    x, y, z, h = 0.0, 0.0, 300.0, 0.0
    pts = [(x, y, z)]
    turns, stops = [], []
    s = 0.0
    for leg in legs:
        if leg.turn_deg:
            turns.append(s)
            stops.append(leg.stop_s)
            n = max(2, int(abs(np.radians(leg.turn_deg)) * leg.radius_m / step_m))
            sign = np.sign(leg.turn_deg)
            dh = np.radians(leg.turn_deg) / n
            for _ in range(n):
                # step along the arc: chord of length r·|dh| at the mid heading
                hm = h + dh / 2
                ds = leg.radius_m * abs(dh)
                x, y = x + ds * np.cos(hm), y + ds * np.sin(hm)
                h += dh
                s += ds
                pts.append((x, y, z))
            del sign
        n = max(1, int(leg.length_m / step_m))
        ds = leg.length_m / n
        for _ in range(n):
            x, y = x + ds * np.cos(h), y + ds * np.sin(h)
            z += ds * leg.grade_pct / 100
            s += ds
            pts.append((x, y, z))
    return np.asarray(pts), turns, stops


def drive(
    legs: list[Leg],
    *,
    seed: int = 1,
    cruise_mps: float = 12.0,
    corner_mps: float = 4.0,
    bias_m: float = 2.5,
    bias_tau_s: float = 60.0,
    jitter_m: float = 0.5,
    alt_noise_m: float = 1.0,
    lot_after_m: float | None = None,
    lot_radius_m: float = 15.0,
    lot_laps: int = 1,
) -> Drive:
    """Drive ``legs`` once, 1 Hz fixes; with ``lot_after_m``, ``lot_laps`` loops through a
    parking lot (a circle of ``lot_radius_m`` off the road's right side) at that distance."""
    rng = np.random.default_rng(seed)
    pts, turns, stops = _road(legs)
    road = LineString(pts[:, :2])
    seg = np.hypot(*np.diff(pts[:, :2], axis=0).T)
    s_road = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(s_road[-1])

    # the path actually driven: the road with the lot loop spliced in
    path_xy, path_z, path_s = pts[:, :2], pts[:, 2], s_road
    if lot_after_m is not None:
        k = int(np.searchsorted(s_road, lot_after_m))
        p0, p1 = pts[k, :2], pts[k + 1, :2]
        d = (p1 - p0) / np.linalg.norm(p1 - p0)
        right = np.array([d[1], -d[0]])
        centre = p0 + right * lot_radius_m
        a0 = np.arctan2(*(p0 - centre)[::-1])
        turn = 2 * np.pi * lot_laps
        ang = a0 - np.linspace(0.0, turn, int(turn * lot_radius_m / 0.5))
        loop = centre + lot_radius_m * np.column_stack([np.cos(ang), np.sin(ang)])
        path_xy = np.vstack([pts[: k + 1, :2], loop[1:], pts[k + 1 :, :2]])
        lot_z = np.full(len(loop) - 1, pts[k, 2])
        path_z = np.concatenate([pts[: k + 1, 2], lot_z, pts[k + 1 :, 2]])
        path_s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path_xy, axis=0).T))])
        shift = float(path_s[-1]) - length
        turns = [t + shift if t > lot_after_m else t for t in turns]
        lot_s = (lot_after_m, lot_after_m + turn * lot_radius_m)
        stops = list(stops)
    else:
        lot_s = None
    total = float(path_s[-1])

    # speed along the path: cruise, slow to corner speed 40 m before each turn and for
    # the lot, accelerate after; stop where told (time-driven loop at 0.1 s)
    def target(s: float) -> float:
        v = cruise_mps
        for ts in turns:
            if ts - 40.0 <= s <= ts + 25.0:
                v = min(v, corner_mps)
        if lot_s is not None and lot_s[0] - 20 <= s <= lot_s[1] + 20:
            v = min(v, corner_mps)
        return v

    t, s, v = 0.0, 0.0, 0.0
    ts_, ss_, vs_ = [], [], []
    pending = [(ts, st) for ts, st in zip(turns, stops, strict=True) if st > 0]
    wait = 0.0
    dt = 0.1
    while s < total:
        if abs(t - round(t)) < 1e-6:
            ts_.append(round(t))
            ss_.append(s)
            vs_.append(v)
        if wait > 0:
            wait -= dt
            v = 0.0
        elif pending and s >= pending[0][0] - 1.0:
            wait = pending.pop(0)[1]
            v = 0.0
        else:
            vt = target(s)
            v = min(vt, v + 1.5 * dt) if v < vt else max(vt, v - 2.0 * dt)
            v = max(v, 0.5)
            s += v * dt
        t = round(t + dt, 6)
    s_fix = np.asarray(ss_)
    x = np.interp(s_fix, path_s, path_xy[:, 0])
    y = np.interp(s_fix, path_s, path_xy[:, 1])
    z = np.interp(s_fix, path_s, path_z)
    x0, y0 = x.copy(), y.copy()
    in_loop = np.zeros(s_fix.size, bool)
    if lot_s is not None:
        in_loop = (s_fix > lot_s[0]) & (s_fix < lot_s[1])
    n = s_fix.size
    # GPS error: OU bias (slow) + white jitter; altitude error larger
    a = np.exp(-1.0 / bias_tau_s)
    bias = np.zeros((n, 3))
    scale = np.array([bias_m, bias_m, 2 * bias_m])
    bias[0] = rng.normal(0.0, 1.0, 3) * scale
    for i in range(1, n):
        bias[i] = a * bias[i - 1] + np.sqrt(1 - a * a) * rng.normal(0.0, 1.0, 3) * scale
    x = x + bias[:, 0] + rng.normal(0.0, jitter_m, n)
    y = y + bias[:, 1] + rng.normal(0.0, jitter_m, n)
    z = z + bias[:, 2] * alt_noise_m / max(bias_m, 1e-9) / 2 + rng.normal(0.0, alt_noise_m / 2, n)
    return Drive(np.asarray(ts_, float), x, y, z, np.asarray(vs_), road, pts[:, 2], x0, y0, in_loop)


CITY = [
    Leg(300.0),
    Leg(250.0, 90.0, stop_s=30.0),
    Leg(400.0, -90.0),
    Leg(180.0, -90.0, stop_s=45.0),
    Leg(320.0, 90.0),
    Leg(150.0, 45.0, radius_m=20.0),
    Leg(260.0, -135.0, radius_m=12.0, stop_s=20.0),
    Leg(500.0, 90.0),
    Leg(200.0, 90.0, stop_s=60.0),
    Leg(350.0, -90.0),
]
"""An urban drive of about 3 km: nine turns at intersections, four stops."""

CITY_LONG = [*CITY, Leg(200.0, 90.0), *CITY[1:], Leg(200.0, -90.0), *CITY[1:]]
"""Three times round the city legs (about 9.6 km, 26 turns, a quarter hour at 1 Hz)."""
