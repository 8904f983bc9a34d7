"""The demo world: routes around a (fictional) truck station near Cambridge, Minnesota.

The road geometry is generated, not surveyed: each route is a recipe of straights and
circular curves with grades, laid out on the WGS 84 ellipsoid from a start point with
``pyproj.Geod``. Radii (150-400 m), grades (3-6 %) and lengths (4-6 km) are those of
rural Minnesota county and trunk highways, so curvature/grade detection, treatment
segments and friction maps behave as on real roads. No data is downloaded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pyproj import Geod

GEOD = Geod(ellps="WGS84")
STATION = (45.5725, -93.2240)
"""(lat, lon) of the demo truck station."""
STEP_M = 10.0


@dataclass(frozen=True)
class Leg:
    """A piece of road: straight (``radius_m`` None) or a curve turning ``turn_deg``
    (positive = right), climbing at ``grade_pct``."""

    length_m: float
    grade_pct: float = 0.0
    radius_m: float | None = None
    turn_deg: float = 0.0


def straight(length_m: float, grade_pct: float = 0.0) -> Leg:
    return Leg(length_m, grade_pct)


def curve(radius_m: float, turn_deg: float, grade_pct: float = 0.0) -> Leg:
    return Leg(abs(math.radians(turn_deg)) * radius_m, grade_pct, radius_m, turn_deg)


@dataclass(frozen=True)
class Stretch:
    """A surface stretch by distance along the route."""

    surface: str
    start_m: float
    end_m: float
    transition_m: float = 4.0


@dataclass(frozen=True)
class Marked:
    """A treatment segment the operator marks by hand (by distance along the route)."""

    kind: str
    start_m: float
    end_m: float
    note: str = ""


@dataclass(frozen=True)
class DemoRoute:
    name: str
    description: str
    truck_id: str
    start: tuple[float, float, float]
    """(lat, lon, elevation_m) of the first point."""
    heading_deg: float
    legs: tuple[Leg, ...]
    stretches: tuple[Stretch, ...]
    marked: tuple[Marked, ...] = ()
    speed_mph: float = 30.0
    applicator: str = "zero_velocity"
    lookahead: bool = True
    points: list[tuple[float, float, float]] = field(default_factory=list, compare=False)

    def polyline(self) -> list[tuple[float, float, float]]:
        """(lat, lon, elevation_m) every ~10 m along the route."""
        if not self.points:
            self.points.extend(lay_out(self.start, self.heading_deg, self.legs))
        return self.points

    @property
    def length_m(self) -> float:
        return sum(leg.length_m for leg in self.legs)


def lay_out(
    start: tuple[float, float, float], heading_deg: float, legs: tuple[Leg, ...]
) -> list[tuple[float, float, float]]:
    """Walk the legs on the ellipsoid in ~10 m steps; return (lat, lon, elevation_m)."""
    lat, lon, elev = start
    heading = heading_deg
    points = [(lat, lon, elev)]
    for leg in legs:
        n = max(1, round(leg.length_m / STEP_M))
        step = leg.length_m / n
        dheading = (leg.turn_deg / n) if leg.radius_m else 0.0
        for _ in range(n):
            heading += dheading / 2
            lon, lat, _back = GEOD.fwd(lon, lat, heading, step)
            heading += dheading / 2
            elev += step * leg.grade_pct / 100.0
            points.append((lat, lon, elev))
    return points


def _routes() -> list[DemoRoute]:
    s_lat, s_lon = STATION
    return [
        # first the two trucks that reach ice soonest: a shortened demo (--trucks 2) sees ice
        DemoRoute(
            name="CR 14 west",
            description="County road west: tight curves through the woods, drifting fields",
            truck_id="plow-102",
            start=(s_lat + 0.002, s_lon, 291.0),
            heading_deg=272.0,
            legs=(
                straight(500),
                curve(160, -70),
                straight(400, -2.5),
                curve(180, 80),
                straight(900),
                curve(250, -40, 3.0),
                straight(700, 1.0),
                straight(600),
            ),
            stretches=(
                Stretch("hard_ice", 640, 700),
                Stretch("packed_snow", 1300, 1900),
                Stretch("hard_ice", 2400, 2480),
            ),
            marked=(
                Marked("wind_drift", 1500, 1900, "open field"),
                Marked("intersection", 3200, 3240, "CR 14 / CR 3"),
            ),
            speed_mph=25,
        ),
        DemoRoute(
            name="I-35 connector",
            description="Fast connector south: one truck too fast for the wheel alone",
            truck_id="plow-104",
            start=(s_lat - 0.003, s_lon + 0.001, 289.0),
            heading_deg=178.0,
            legs=(straight(1500), curve(600, 15), straight(1500, -2.0), straight(800)),
            stretches=(
                Stretch("black_ice", 1200, 1260, 1.0),
                Stretch("hard_ice", 3000, 3080, 1.0),
            ),
            marked=(),
            speed_mph=55,
            applicator="conventional",
            lookahead=False,
        ),
        DemoRoute(
            name="TH 95 east",
            description="Trunk highway east of the station: river bridge, hill, two curves",
            truck_id="plow-101",
            start=(s_lat, s_lon, 290.0),
            heading_deg=92.0,
            legs=(
                straight(700),
                curve(300, 35),
                straight(500, 2.0),
                straight(400, 5.0),
                curve(220, -50, 1.0),
                straight(600),
                straight(140, 0.0),  # the bridge: 2575-2715 m
                straight(500, -3.0),
                curve(350, 30),
                straight(800),
            ),
            stretches=(
                Stretch("wet_asphalt", 300, 520),
                Stretch("hard_ice", 1180, 1240),
                Stretch("black_ice", 2585, 2705, 2.0),
                Stretch("packed_snow", 3300, 3650),
            ),
            marked=(
                Marked("bridge", 2575, 2715, "Rum River bridge"),
                Marked("stop_sign", 4150, 4195, "stop at CR 9"),
            ),
            speed_mph=30,
        ),
        DemoRoute(
            name="TH 65 north",
            description="Four-lane trunk highway north, a traffic light and a long grade",
            truck_id="plow-103",
            start=(s_lat + 0.003, s_lon + 0.004, 292.0),
            heading_deg=3.0,
            legs=(
                straight(900),
                straight(500, 6.0),
                curve(400, 25, 2.0),
                straight(1200),
                curve(300, -30),
                straight(900, -4.0),
                straight(500),
            ),
            stretches=(
                Stretch("wet_asphalt", 150, 400),
                Stretch("hard_ice", 2000, 2075),
                Stretch("hard_ice", 2170, 2245),
            ),
            marked=(Marked("traffic_light", 880, 920, "TH 65 / Main St"),),
            speed_mph=35,
        ),
    ]


ROUTES: tuple[DemoRoute, ...] = tuple(_routes())
