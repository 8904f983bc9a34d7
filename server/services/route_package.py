"""A truck's route package: the published version of its routes, their enabled treatment
segments and the fleet's recent slippery spots on them, with a version that grows
whenever the content changes (a publication, a new spot; never a mere save in the editor).

The version and ETag are kept in ``route_package_versions``: the content (everything but
the generation time) is hashed; a different hash than the one last served makes the next
version. A truck sends ``If-None-Match`` with its ETag and gets 304 while nothing changed.
"""

from __future__ import annotations

import hashlib
import json
from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import text
from sqlalchemy.orm import Session

from server.errors import NotFoundError
from server.schemas.routes import (
    LineString,
    PackageRoute,
    PackageSegment,
    PackageSpot,
    PackageVersion,
    PublishOut,
    RoutePackage,
)
from server.services import route_publish, wheel_corrections
from server.services import routes as route_service
from server.services.map_refresh import SNAP_TOLERANCE_M
from server.services.routes import RouteLine

_DEG_PAD = SNAP_TOLERANCE_M / 50_000.0
"""the snap tolerance in degrees, generous up to 63° of latitude (a bbox prefilter)"""
SPOTS_RECENT_H = 24.0
"""slippery spots seen within this many hours go into the package"""


def truck_route_ids(session: Session, truck_id: int) -> list[int]:
    return sorted(
        session.execute(
            text(
                "SELECT route_id FROM trucks WHERE id = :t AND route_id IS NOT NULL UNION "
                "SELECT route_id FROM route_assignments WHERE truck_id = :t"
            ),
            {"t": truck_id},
        ).scalars()
    )


def _routes(
    session: Session, route_ids: list[int]
) -> tuple[list[PackageRoute], dict[int, RouteLine]]:
    """The published version of each route (a route never published is left out), with
    its enabled segments: the working copy never reaches a truck."""
    lines: dict[int, RouteLine] = {}
    out = []
    for route_id, pub in sorted(route_publish.latest_of(session, route_ids).items()):
        c = pub.content
        lines[route_id] = RouteLine(c["coordinates"])
        out.append(
            PackageRoute(
                id=route_id,
                name=c["name"],
                length_m=round(lines[route_id].length_m, 2),
                updated_at=pub.published_at,
                version=pub.version,
                published_by=pub.published_by,
                geometry=LineString(coordinates=c["coordinates"]),
                segments=[
                    PackageSegment(
                        id=s["id"],
                        kind=s["kind"],
                        source=s["source"],
                        start_m=s["start_m"],
                        end_m=s["end_m"],
                        params=s["params"],
                        geometry=LineString(coordinates=s["coordinates"]),
                    )
                    for s in c["segments"]
                    if s["enabled"]
                ],
            )
        )
    return out, lines


def _spots(session: Session, lines: dict[int, RouteLine], since: datetime) -> list[PackageSpot]:
    rows = session.execute(
        text(
            "SELECT sp.id, r.id AS route_id, sp.length_m, sp.min_mu, sp.t_start, sp.truck_id, "
            "sp.status, sp.untreated_m, ST_AsGeoJSON(sp.geom, 8) AS gj "
            "FROM slippery_spots sp JOIN routes r "
            "  ON sp.geom && ST_Expand(ST_Force2D(r.geom), :deg) "
            "  AND ST_DWithin(sp.geom::geography, ST_Force2D(r.geom)::geography, :tol) "
            "WHERE r.id = ANY(:ids) AND sp.t_end >= :since ORDER BY r.id, sp.t_start, sp.id"
        ),
        {"ids": list(lines), "since": since, "tol": SNAP_TOLERANCE_M, "deg": _DEG_PAD},
    ).all()
    out = []
    for r in rows:
        coords = json.loads(r.gj)["coordinates"]
        line = lines[r.route_id]
        a, b = sorted((line.locate(*coords[0][:2]), line.locate(*coords[-1][:2])))
        out.append(
            PackageSpot(
                id=r.id,
                route_id=r.route_id,
                start_m=round(a, 2),
                end_m=round(b, 2),
                length_m=round(r.length_m, 2),
                min_mu=r.min_mu,
                seen_at=r.t_start,
                truck_id=r.truck_id,
                treatment=r.status,
                untreated_m=round(r.untreated_m, 2),
                geometry=LineString(coordinates=coords),
            )
        )
    return out


def _version(session: Session, truck_id: int, digest: str) -> int:
    """The version for this content: the stored one if unchanged, else the next."""
    row = session.execute(
        text(
            "SELECT version, content_sha256 FROM route_package_versions WHERE truck_id = :t "
            "FOR UPDATE"
        ),
        {"t": truck_id},
    ).one_or_none()
    if row is not None and row.content_sha256 == digest:
        return int(row.version)
    version = 1 if row is None else int(row.version) + 1
    session.execute(
        text(
            "INSERT INTO route_package_versions (truck_id, version, content_sha256) "
            "VALUES (:t, :v, :h) ON CONFLICT (truck_id) DO UPDATE SET version = :v, "
            "content_sha256 = :h, updated_at = now()"
        ),
        {"t": truck_id, "v": version, "h": digest},
    )
    session.commit()
    return version


def fetched(session: Session, truck_id: int, pkg: RoutePackage) -> None:
    """Record that the truck itself got (or confirmed by ETag) this package's routes."""
    route_publish.record_fetch(session, truck_id, {r.id: r.version for r in pkg.routes})


def etag_of(truck_id: int, version: int, digest: str) -> str:
    return f'"rp-{truck_id}-{version}-{digest[:16]}"'


def route_package(
    session: Session,
    truck_id: int,
    threshold: float,
    *,
    now: datetime | None = None,
    spots_recent_h: float = SPOTS_RECENT_H,
) -> RoutePackage:
    truck = session.execute(
        text("SELECT id, name FROM trucks WHERE id = :t"), {"t": truck_id}
    ).one_or_none()
    if truck is None:
        raise NotFoundError(f"truck {truck_id} does not exist")
    now = now or datetime.now(UTC)
    since = now - timedelta(hours=spots_recent_h)
    routes, lines = _routes(session, truck_route_ids(session, truck_id))
    spots = _spots(session, lines, since) if lines else []
    correction = wheel_corrections.advice(session, truck_id)
    content: dict[str, Any] = {
        "truck_id": truck.id,
        "truck_name": truck.name,
        "mu_threshold": threshold,
        "routes": [r.model_dump(mode="json") for r in routes],
        "slippery_spots": [s.model_dump(mode="json") for s in spots],
        "wheel_correction": correction.model_dump(mode="json") if correction else None,
    }
    digest = hashlib.sha256(
        json.dumps(content, sort_keys=True, separators=(",", ":")).encode()
    ).hexdigest()
    version = _version(session, truck_id, digest)
    return RoutePackage(
        truck_id=truck.id,
        truck_name=truck.name,
        version=version,
        etag=etag_of(truck_id, version, digest),
        generated_at=now,
        mu_threshold=threshold,
        spots_since=since,
        routes=routes,
        slippery_spots=spots,
        wheel_correction=correction,
    )


def publish_route(session: Session, route_id: int, by: str, threshold: float) -> PublishOut:
    """Publish the route's working copy and build its trucks' packages at once, so the
    editor can show their versions."""
    last, changed = route_publish.publish(session, route_id, by)
    trucks = []
    for truck_id in route_service.get_route(session, route_id).truck_ids:
        pkg = route_package(session, truck_id, threshold)
        trucks.append(PackageVersion(truck_id=truck_id, version=pkg.version, etag=pkg.etag))
    return PublishOut(
        route_id=route_id,
        version=max((t.version for t in trucks), default=None),
        trucks=trucks,
        published=route_publish.publication(session, route_id, last),
        changed=changed,
    )
