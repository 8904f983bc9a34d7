"""The truck's route package (``route-package/1``): download with ETag, disk cache, zones.

:class:`RoutePackageStore` keeps the last package on disk; :meth:`refresh` asks the
server with ``If-None-Match`` and falls back to the cache when offline, so the truck
works without coverage. :class:`ZoneTracker` puts the package's treatment segments and
slippery spots into the controller's coordinate (the wheel odometer ``s_m``): it projects
the wheel's position onto the route line (``domain.route_metric``, the server's metric)
and measures the distance along the route to each segment ahead, in either direction of
travel.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

from domain.route_metric import RouteMetric
from domain.vocabulary import ApplicatorReason, SegmentKind
from edge_agent.control import Zone

log = logging.getLogger(__name__)

PACKAGE_FORMAT = "route-package/1"


class RoutePackageError(ValueError):
    """A route package that cannot be used; the message names the field."""


@dataclass(frozen=True)
class PackageSegment:
    id: int
    kind: SegmentKind
    start_m: float
    end_m: float


@dataclass(frozen=True)
class PackageSpot:
    id: int
    route_id: int
    start_m: float
    end_m: float
    min_mu: float


@dataclass(frozen=True)
class PackageRoute:
    id: int
    name: str
    length_m: float
    coords: list[tuple[float, float]]
    """(lon, lat) vertices of the route line, degrees."""
    segments: list[PackageSegment]


@dataclass(frozen=True)
class RoutePackage:
    version: int
    etag: str
    routes: list[PackageRoute]
    spots: list[PackageSpot]
    raw: dict[str, Any]


def _get(obj: dict[str, Any], key: str, where: str) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise RoutePackageError(f"route package: {where}.{key} is missing")
    return obj[key]


def parse_package(raw: dict[str, Any]) -> RoutePackage:
    """Validate the parts the agent uses; unknown keys are ignored."""
    if raw.get("format") != PACKAGE_FORMAT:
        raise RoutePackageError(
            f"route package: format {raw.get('format')!r}, expected {PACKAGE_FORMAT!r}"
        )
    routes = []
    for i, r in enumerate(_get(raw, "routes", "")):
        where = f"routes[{i}]"
        coords = _get(_get(r, "geometry", where), "coordinates", where + ".geometry")
        try:
            line = [(float(c[0]), float(c[1])) for c in coords]
        except (TypeError, ValueError, IndexError) as exc:
            raise RoutePackageError(f"route package: {where}.geometry: {exc}") from None
        if len(line) < 2:
            raise RoutePackageError(f"route package: {where}.geometry needs 2+ points")
        segs = []
        for j, s in enumerate(_get(r, "segments", where)):
            w = f"{where}.segments[{j}]"
            try:
                kind = SegmentKind(_get(s, "kind", w))
            except ValueError:
                raise RoutePackageError(f"route package: {w}.kind {s['kind']!r} unknown") from None
            segs.append(
                PackageSegment(
                    int(_get(s, "id", w)),
                    kind,
                    float(_get(s, "start_m", w)),
                    float(_get(s, "end_m", w)),
                )
            )
        routes.append(
            PackageRoute(
                int(_get(r, "id", where)),
                str(r.get("name", "")),
                float(_get(r, "length_m", where)),
                line,
                segs,
            )
        )
    spots = []
    for i, s in enumerate(raw.get("slippery_spots", [])):
        w = f"slippery_spots[{i}]"
        spots.append(
            PackageSpot(
                int(_get(s, "id", w)),
                int(_get(s, "route_id", w)),
                float(_get(s, "start_m", w)),
                float(_get(s, "end_m", w)),
                float(s.get("min_mu", math.nan)),
            )
        )
    return RoutePackage(int(raw.get("version", 0)), str(raw.get("etag", "")), routes, spots, raw)


class RoutePackageStore:
    """The last route package on disk (``package.json`` + ``package.etag``)."""

    def __init__(self, directory: Path) -> None:
        self.dir = directory
        self.dir.mkdir(parents=True, exist_ok=True)
        self._body = directory / "package.json"
        self._etag = directory / "package.etag"
        self.status = "no package"

    def cached(self) -> RoutePackage | None:
        if not self._body.exists():
            return None
        try:
            return parse_package(json.loads(self._body.read_text(encoding="utf-8")))
        except (json.JSONDecodeError, RoutePackageError) as exc:
            log.warning("cached route package %s unusable: %s", self._body, exc)
            return None

    def refresh(self, client: httpx.Client, url: str, token: str) -> RoutePackage | None:
        """Ask the server (ETag); on 304 or any failure use the cache. Never raises."""
        headers = {"Authorization": f"Bearer {token}"}
        if self._etag.exists() and self._body.exists():
            headers["If-None-Match"] = self._etag.read_text().strip()
        try:
            response = client.get(url, headers=headers)
        except httpx.TransportError as exc:
            self.status = f"offline ({type(exc).__name__}): using the cached package"
            return self.cached()
        if response.status_code == 304:
            self.status = "up to date"
            return self.cached()
        if response.status_code != 200:
            self.status = f"server answered {response.status_code}: using the cached package"
            return self.cached()
        try:
            package = parse_package(response.json())
        except (json.JSONDecodeError, RoutePackageError) as exc:
            self.status = f"server sent an unusable package ({exc}): using the cached one"
            return self.cached()
        tmp = self._body.with_suffix(".tmp")
        tmp.write_text(response.text, encoding="utf-8")
        tmp.replace(self._body)  # atomic: a power cut leaves the old or the new package
        self._etag.write_text(response.headers.get("etag", package.etag))
        self.status = f"version {package.version} downloaded"
        return package


@dataclass
class _RouteGeom:
    route: PackageRoute
    metric: RouteMetric  # metres along the route, as the server measures them


@dataclass(frozen=True)
class RouteFix:
    """Where the wheel is on a route: distance along it and the direction of travel."""

    route_id: int
    along_m: float
    offset_m: float
    direction: int  # +1 along the route's drawing direction, -1 against it


class ZoneTracker:
    """Treatment segments and look-ahead spots ahead of the wheel, in odometer metres."""

    def __init__(
        self,
        package: RoutePackage | None,
        match_m: float = 25.0,
        ahead_m: float = 400.0,
        spot_margin_m: float = 3.0,
    ) -> None:
        self.package = package
        self.match_m, self.ahead_m, self.spot_margin_m = match_m, ahead_m, spot_margin_m
        self._geoms: list[_RouteGeom] = []
        self._last: RouteFix | None = None
        for route in package.routes if package else []:
            self._geoms.append(_RouteGeom(route, RouteMetric(route.coords)))

    def locate(self, lat: float, lon: float, course_deg: float | None) -> RouteFix | None:
        best: tuple[float, _RouteGeom, float] | None = None
        for g in self._geoms:
            along, d = g.metric.locate(lon, lat)
            if d <= self.match_m and (best is None or d < best[0]):
                best = (d, g, along)
        if best is None:
            self._last = None
            return None
        offset, g, along_m = best
        direction = self._direction(g, along_m, course_deg)
        fix = RouteFix(g.route.id, along_m, offset, direction)
        self._last = fix
        return fix

    def _direction(self, g: _RouteGeom, along_m: float, course_deg: float | None) -> int:
        if course_deg is not None:
            bearing = g.metric.bearing_deg(along_m)
            diff = (course_deg - bearing + 180) % 360 - 180
            return 1 if abs(diff) <= 90 else -1
        if self._last is not None and self._last.route_id == g.route.id:
            return self._last.direction
        return 1

    def zones(self, s_m: float, lat: float, lon: float, course_deg: float | None) -> list[Zone]:
        """Zones overlapping the stretch from a little behind the wheel to ``ahead_m``."""
        fix = self.locate(lat, lon, course_deg)
        if fix is None or self.package is None:
            return []
        route = next(g.route for g in self._geoms if g.route.id == fix.route_id)
        items: list[tuple[str, float, float, ApplicatorReason]] = [
            (f"segment-{s.id}", s.start_m, s.end_m, ApplicatorReason.GIS) for s in route.segments
        ]
        items += [
            (
                f"spot-{s.id}",
                s.start_m - self.spot_margin_m,
                s.end_m + self.spot_margin_m,
                ApplicatorReason.LOOKAHEAD,
            )
            for s in self.package.spots
            if s.route_id == route.id
        ]
        out = []
        for zone_id, a, b, reason in items:
            if fix.direction > 0:
                start, end = a - fix.along_m, b - fix.along_m
            else:
                start, end = fix.along_m - b, fix.along_m - a
            if end < -50.0 or start > self.ahead_m:
                continue
            out.append(Zone(zone_id, s_m + start, s_m + end, reason))
        return out


def package_geojson(package: RoutePackage | None) -> dict[str, Any]:
    """Routes (``kind: route``) and treatment segments (their kind) for the screen's map."""
    features: list[dict[str, Any]] = []
    for r in package.raw.get("routes", []) if package else []:
        features.append(
            {
                "type": "Feature",
                "geometry": r.get("geometry"),
                "properties": {"kind": "route", "name": r.get("name", "")},
            }
        )
        for s in r.get("segments", []):
            if s.get("geometry"):
                features.append(
                    {
                        "type": "Feature",
                        "geometry": s["geometry"],
                        "properties": {"kind": s.get("kind"), "id": s.get("id")},
                    }
                )
    return {"type": "FeatureCollection", "features": features}
