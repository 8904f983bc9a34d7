"""Route drafts sent by trucks from map-creation mode."""

from __future__ import annotations

from fastapi import APIRouter, status

from server.auth import CurrentTruckId
from server.deps import SessionDep
from server.errors import problem_responses
from server.schemas.route_drafts import RouteDraft
from server.schemas.routes import RouteOut
from server.services import route_drafts as service

router = APIRouter(prefix="/api/v1/routes", tags=["routes"])


@router.post(
    "/drafts",
    response_model=RouteOut,
    status_code=status.HTTP_201_CREATED,
    summary="A truck sends a route recorded in map-creation mode (truck token only)",
    description="The track becomes a route with automatic curve/grade segments, assigned to "
    "the truck; each tapped mark (stop sign, bridge, …) a manual segment around it. The "
    "route is unpublished: no truck gets it until an operator publishes it.",
    responses=problem_responses(401, 403, 422),
)
def post_route_draft(draft: RouteDraft, truck_id: CurrentTruckId, session: SessionDep) -> RouteOut:
    return service.create_route_from_draft(session, truck_id, draft)
