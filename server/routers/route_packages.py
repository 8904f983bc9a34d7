"""Route packages: what a truck downloads for offline use, versioned with an ETag."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Header, Response
from fastapi.responses import JSONResponse

from server.auth import CurrentTruckId, Reader
from server.deps import SessionDep, SettingsDep
from server.errors import problem_responses
from server.routers.maps import Fresh
from server.schemas.fields import Id
from server.schemas.routes import RoutePackage
from server.services import route_package

router = APIRouter(prefix="/api/v1/routes/packages", tags=["route packages"])

_RESPONSES: dict[int | str, dict[str, object]] = {
    200: {
        "headers": {"ETag": {"description": "the package version", "schema": {"type": "string"}}}
    },
    304: {"description": "unchanged since the ETag in If-None-Match"},
}


def _answer(pkg: RoutePackage, if_none_match: str | None) -> Response:
    headers = {"ETag": pkg.etag, "Cache-Control": "no-cache"}
    if if_none_match and pkg.etag in {t.strip() for t in if_none_match.split(",")}:
        return Response(status_code=304, headers=headers)
    return JSONResponse(content=pkg.model_dump(mode="json"), headers=headers)


IfNoneMatch = Annotated[str | None, Header(description="the ETag of the package the truck has")]


@router.get(
    "/mine",
    response_model=RoutePackage,
    summary="The calling truck's route package (truck token); 304 when unchanged",
    description="Only published route versions; the request is recorded as this truck "
    "having fetched them (the editor lists which trucks have a version).",
    responses={**_RESPONSES, **problem_responses(401, 403, 422)},
)
def get_own_package(
    truck_id: CurrentTruckId,
    __: Fresh,
    session: SessionDep,
    settings: SettingsDep,
    if_none_match: IfNoneMatch = None,
) -> Response:
    pkg = route_package.route_package(session, truck_id, settings.mu_threshold)
    route_package.fetched(session, truck_id, pkg)
    return _answer(pkg, if_none_match)


@router.get(
    "/{truck_id}",
    response_model=RoutePackage,
    summary="A truck's route package, as the truck would get it",
    responses={**_RESPONSES, **problem_responses(401, 403, 404, 422)},
)
def get_package(
    truck_id: Id,
    _: Reader,
    __: Fresh,
    session: SessionDep,
    settings: SettingsDep,
    if_none_match: IfNoneMatch = None,
) -> Response:
    pkg = route_package.route_package(session, truck_id, settings.mu_threshold)
    return _answer(pkg, if_none_match)
