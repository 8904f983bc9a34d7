"""The truck's route package (``route-package/1``): download with ETag, disk cache, zones.

The format is :mod:`domain.route_package`, the server's own definition.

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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
from pydantic import ValidationError

from domain.route_metric import RouteMetric
from domain.route_package import PackageRoute, RoutePackage
from domain.vocabulary import ApplicatorReason
from edge_agent.control import Zone

log = logging.getLogger(__name__)


class RoutePackageError(ValueError):
    """A route package that cannot be used; the message names the field."""


def _where(loc: tuple[int | str, ...]) -> str:
    """``('routes', 0, 'segments', 1, 'kind')`` -> ``routes[0].segments[1].kind``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def parse_package(raw: Any) -> RoutePackage:
    """Validate a downloaded or cached package with the format's one definition.

    :class:`RoutePackageError` names each bad field (``routes[0].geometry is missing``).
    """
    try:
        return RoutePackage.model_validate(raw)
    except ValidationError as exc:
        problems = [
            f"{_where(e['loc'])} is missing"
            if e["type"] == "missing"
            else f"{_where(e['loc'])}: {e['msg']}"
            for e in exc.errors(include_url=False)[:5]
        ]
        raise RoutePackageError(f"route package: {'; '.join(problems)}") from None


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
            self._geoms.append(_RouteGeom(route, RouteMetric(route.geometry.coordinates)))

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
            for s in self.package.slippery_spots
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
    for r in package.routes if package else []:
        features.append(
            {
                "type": "Feature",
                "geometry": r.geometry.model_dump(),
                "properties": {"kind": "route", "name": r.name},
            }
        )
        for seg in r.segments:
            features.append(
                {
                    "type": "Feature",
                    "geometry": seg.geometry.model_dump(),
                    "properties": {"kind": seg.kind.value, "id": seg.id},
                }
            )
    return {"type": "FeatureCollection", "features": features}
