"""Turn a truck's map-creation recording into a route with its treatment segments.

The recorded track becomes a route with automatic curve and grade segments (as a route
from a run), and each tapped mark becomes a manual segment around where it was tapped:
``MARK_BEFORE_M`` before it (treatment ahead of a stop sign, a bridge's approach) to
``MARK_AFTER_M`` after it. The route is assigned to the truck but never published:
it arrives in the route editor as a draft for review, and reaches trucks only when an
operator publishes it (``route_publish``).
"""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy.orm import Session

from server.models import Truck
from server.schemas.route_drafts import RouteDraft
from server.schemas.routes import RouteCreate, RouteOut, SegmentIn
from server.services import routes as route_service

MARK_BEFORE_M = 30.0
MARK_AFTER_M = 10.0


def create_route_from_draft(session: Session, truck_id: int, draft: RouteDraft) -> RouteOut:
    truck = session.get(Truck, truck_id)
    truck_name = truck.name if truck is not None else f"truck {truck_id}"
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M")
    route = route_service.create_route(
        session,
        RouteCreate(
            name=f"Draft from {truck_name} {stamp}"[:128],
            description="recorded in map-creation mode; review in the route editor",
            geometry=draft.line,
            auto_segments=True,
            truck_ids=[truck_id],
        ),
    )
    line = route_service.RouteLine(draft.line.coordinates)
    for kind, lon, lat in draft.marks:
        at = line.locate(lon, lat)
        route_service.add_segment(
            session,
            route.id,
            SegmentIn(
                kind=kind,
                start_m=max(0.0, at - MARK_BEFORE_M),
                end_m=min(line.length_m, at + MARK_AFTER_M),
                params={"marked_at_m": round(at, 1)},
            ),
        )
    return route_service.get_route(session, route.id)
