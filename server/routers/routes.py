"""Routes and treatment segments (the report's §3.6 map creation, server side).

Operators (and admins) edit; supervisors read.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response, status

from server.auth import Editor, Reader
from server.deps import SessionDep, SettingsDep
from server.errors import PayloadTooLargeError, problem_responses
from server.routers.maps import Fresh
from server.schemas.fields import Id
from server.schemas.routes import (
    PublishOut,
    RouteCreate,
    RouteFromRun,
    RouteOut,
    RoutePage,
    RoutePatch,
    SegmentIn,
    SegmentOut,
    SegmentPatch,
    TruckAssignment,
)
from server.services import body, route_import, route_package
from server.services import routes as service
from server.services.route_import import ImportForm

router = APIRouter(prefix="/api/v1/routes", tags=["routes"])


@router.get(
    "", response_model=RoutePage, summary="List routes", responses=problem_responses(401, 403)
)
def list_routes(_: Reader, session: SessionDep) -> RoutePage:
    return service.list_routes(session)


@router.post(
    "",
    response_model=RouteOut,
    status_code=status.HTTP_201_CREATED,
    summary="Create a route from a line (drawn, or a recorded track with auto segments)",
    responses=problem_responses(401, 403, 409, 422),
)
def create_route(data: RouteCreate, _: Editor, session: SessionDep) -> RouteOut:
    return service.create_route(session, data)


@router.post(
    "/from-run",
    response_model=RouteOut,
    status_code=status.HTTP_201_CREATED,
    summary="Create a route from a recorded run's GPS track, with automatic curve segments",
    description="The route line follows the run's positions with standstill jitter and "
    "loops (a parking lot) left out, lightly smoothed (docs/maps.md). Stretches with a "
    "radius below `auto.curve_radius_max_m` become `auto` curve segments; with the "
    "observations' GGA altitude, grades steeper than `auto.grade_min_pct` become grade "
    "segments.",
    responses=problem_responses(401, 403, 409, 422),
)
def create_route_from_run(data: RouteFromRun, _: Editor, session: SessionDep) -> RouteOut:
    return service.create_route_from_run(session, data)


async def route_file_form(request: Request, settings: SettingsDep) -> ImportForm:
    """Read the import form (at most ``max_upload_bytes``) before the endpoint runs."""
    limit = settings.max_upload_bytes
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > limit:
        raise PayloadTooLargeError(f"body of {declared} bytes exceeds {limit} bytes")
    raw = await body.read_limited(request.stream(), limit)
    upload, fields = await route_import.read_form(request.headers, raw)
    return ImportForm(upload, fields, limit)


@router.post(
    "/import",
    response_model=RouteOut,
    status_code=status.HTTP_201_CREATED,
    summary="Create a route from a file: GPX track or route, GeoJSON, KML, zipped Shapefile",
    description="Multipart form: `file` (.gpx, .geojson/.json, .kml, or .zip holding a "
    "Shapefile), `name`, optional `description` and `auto_segments` (default true: curve "
    "segments, and grade segments when the file has elevation). The file must hold one "
    "line (parts within 100 m of each other are joined); a bad file is a 422 naming the "
    "problem, more than `max_upload_bytes` a 413.",
    responses=problem_responses(401, 403, 409, 413, 415, 422),
    openapi_extra={"requestBody": route_import.REQUEST_BODY},
)
def import_route(
    _: Editor, form: Annotated[ImportForm, Depends(route_file_form)], session: SessionDep
) -> RouteOut:
    return route_import.import_route(session, form)


@router.get(
    "/{route_id}",
    response_model=RouteOut,
    summary="A route with its segments",
    responses=problem_responses(401, 403, 404, 422),
)
def get_route(route_id: Id, _: Reader, session: SessionDep) -> RouteOut:
    return service.get_route(session, route_id)


@router.patch(
    "/{route_id}",
    response_model=RouteOut,
    summary="Rename, describe or re-draw a route; optionally regenerate its auto segments",
    responses=problem_responses(401, 403, 404, 409, 422),
)
def update_route(route_id: Id, data: RoutePatch, _: Editor, session: SessionDep) -> RouteOut:
    return service.update_route(session, route_id, data)


@router.delete(
    "/{route_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    response_class=Response,
    summary="Delete a route, its segments and its road pieces",
    responses=problem_responses(401, 403, 404, 422),
)
def delete_route(route_id: Id, _: Editor, session: SessionDep) -> Response:
    service.delete_route(session, route_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.put(
    "/{route_id}/trucks",
    response_model=RouteOut,
    summary="Set the trucks that drive this route (besides each truck's main route)",
    responses=problem_responses(401, 403, 404, 422),
)
def assign_trucks(route_id: Id, data: TruckAssignment, _: Editor, session: SessionDep) -> RouteOut:
    return service.assign_trucks(session, route_id, data.truck_ids)


@router.post(
    "/{route_id}/publish",
    response_model=PublishOut,
    summary="Publish the route's working copy to its trucks; their package versions",
    description="Route packages carry only published versions: saving segments changes the "
    "working copy, and the trucks get it when it is published here. Publishing a copy "
    "that equals the last version makes no new version (`changed: false`).",
    responses=problem_responses(401, 403, 404, 422),
)
def publish(
    route_id: Id, who: Editor, __: Fresh, session: SessionDep, settings: SettingsDep
) -> PublishOut:
    return route_package.publish_route(session, route_id, who.name, settings.mu_threshold)


@router.get(
    "/{route_id}/segments",
    response_model=list[SegmentOut],
    summary="A route's treatment segments in order along it",
    responses=problem_responses(401, 403, 404, 422),
)
def list_segments(route_id: Id, _: Reader, session: SessionDep) -> list[SegmentOut]:
    return service.list_segments(session, route_id)


@router.post(
    "/{route_id}/segments",
    response_model=SegmentOut,
    status_code=status.HTTP_201_CREATED,
    summary="Add a manual treatment segment (by start_m/end_m or a line along the route)",
    responses=problem_responses(401, 403, 404, 422),
)
def add_segment(route_id: Id, data: SegmentIn, _: Editor, session: SessionDep) -> SegmentOut:
    return service.add_segment(session, route_id, data)


@router.get(
    "/{route_id}/segments/{segment_id}",
    response_model=SegmentOut,
    summary="One treatment segment",
    responses=problem_responses(401, 403, 404, 422),
)
def get_segment(route_id: Id, segment_id: Id, _: Reader, session: SessionDep) -> SegmentOut:
    return service.get_segment(session, route_id, segment_id)


@router.patch(
    "/{route_id}/segments/{segment_id}",
    response_model=SegmentOut,
    summary="Change a segment: kind, extent, parameters, enabled (moving an auto one makes "
    "it manual)",
    responses=problem_responses(401, 403, 404, 422),
)
def update_segment(
    route_id: Id, segment_id: Id, data: SegmentPatch, _: Editor, session: SessionDep
) -> SegmentOut:
    return service.update_segment(session, route_id, segment_id, data)


@router.delete(
    "/{route_id}/segments/{segment_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    response_class=Response,
    summary="Delete a treatment segment",
    responses=problem_responses(401, 403, 404, 422),
)
def delete_segment(route_id: Id, segment_id: Id, _: Editor, session: SessionDep) -> Response:
    service.delete_segment(session, route_id, segment_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
