"""The fleet friction map: road pieces, raw observations, slippery spots, fleet figures.

Query parsing (time window, bbox) is written once here, as dependencies, and used by the
tile and export routers too. Each map read first brings the aggregates up to date for
runs that got data since (within a small time budget). The pieces map and tiles are
answered with an ETag (304 when the caller's copy holds) and kept by it in memory
(``answer_cache``), so the same question at the same data version is computed once.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Path, Query, Response
from fastapi.responses import JSONResponse

from server.auth import Reader
from server.deps import MapConditional, ReadSessionDep, SessionDep, SettingsDep
from server.errors import FieldProblem, InvalidInputError, problem_responses
from server.schemas.fields import BigId, Id, Offset, QueryNumber, Time
from server.schemas.maps import (
    FleetFigures,
    ObservationCollection,
    PieceCollection,
    SegmentFeatureCollection,
    SpotCollection,
)
from server.schemas.spot_places import SpotAcknowledgement, SpotAcknowledgementIn
from server.services import (
    answer_cache,
    fleet_figures,
    friction_map,
    http_cache,
    map_refresh,
    spot_places,
    treated,
)
from server.services import routes as route_service
from server.services.friction_map import BBox, Window

router = APIRouter(prefix="/api/v1", tags=["maps"])

MAPS = "/maps"

DEFAULT_WINDOW = timedelta(hours=24)
REFRESH_BUDGET_S = 2.0
GEOJSON = "application/geo+json"


def time_window(
    since: Annotated[
        Time | None, Query(description="window start (ISO 8601); default: until − 24 h")
    ] = None,
    until: Annotated[Time | None, Query(description="window end (exclusive); default: now")] = None,
) -> Window:
    end = until or datetime.now(UTC)
    start = since or end - DEFAULT_WINDOW
    if start >= end:
        raise InvalidInputError(
            f"since {start.isoformat()} is not before until {end.isoformat()}",
            [FieldProblem(field="since", message="must be before until", type="out_of_order")],
        )
    return Window(start, end)


def bounding_box(
    bbox: Annotated[
        str | None, Query(description="west,south,east,north in degrees (WGS 84)")
    ] = None,
) -> BBox | None:
    if bbox is None:
        return None
    parts = bbox.split(",")
    problem = None
    try:
        w, s, e, n = (float(p) for p in parts)
    except ValueError:
        problem = f"bbox {bbox!r} is not four numbers west,south,east,north"
    else:
        if not (-180 <= w < e <= 180 and -90 <= s < n <= 90):
            problem = (
                f"bbox {bbox!r}: need -180 <= west < east <= 180 and -90 <= south < north <= 90"
            )
    if problem:
        raise InvalidInputError(
            problem, [FieldProblem(field="bbox", message=problem, type="value_error")]
        )
    return (w, s, e, n)


def fresh_maps(session: SessionDep, settings: SettingsDep) -> None:
    """Bring the map aggregates up to date (within ``REFRESH_BUDGET_S``)."""
    map_refresh.refresh_pending(
        session, settings.mu_threshold, budget_s=REFRESH_BUDGET_S, tally=False
    )


def fresh_material(session: SessionDep, settings: SettingsDep) -> None:
    """Bring the map aggregates and the material tally up to date (within
    ``REFRESH_BUDGET_S``; a run whose tally is still stale is analysed by the read)."""
    map_refresh.refresh_pending(session, settings.mu_threshold, budget_s=REFRESH_BUDGET_S)


WindowDep = Annotated[Window, Depends(time_window)]
BBoxDep = Annotated[BBox | None, Depends(bounding_box)]
Fresh = Annotated[None, Depends(fresh_maps)]
FreshMaterial = Annotated[None, Depends(fresh_material)]
Answers = Annotated[answer_cache.AnswerCache, Depends(answer_cache.for_app)]
"""answers kept by ETag: the same question at the same data version is answered once"""


def geojson_response(body: bytes | str | dict[str, Any]) -> Response:
    if isinstance(body, bytes | str):
        return Response(content=body, media_type=GEOJSON)
    return JSONResponse(content=body, media_type=GEOJSON)


@router.get(
    MAPS + "/pieces",
    response_model=PieceCollection,
    summary="Road friction map: route pieces (≤ 50 m) with latest and lowest μ in a window",
    description="Each piece of each route in the bbox with the latest μ and the minimum μ "
    "observed in the window, when and by which truck it was last observed, and whether "
    "material landed on it. Observations count for a piece when within 15 m of it.",
    responses={
        200: {"content": {GEOJSON: {}}},
        **http_cache.NOT_MODIFIED,
        **problem_responses(401, 403, 422),
    },
)
def get_pieces(
    _: Reader,
    __: Fresh,
    session: ReadSessionDep,
    cache: MapConditional,
    answers: Answers,
    settings: SettingsDep,
    window: WindowDep,
    bbox: BBoxDep,
    route_id: Annotated[Id | None, Query(description="only this route's pieces")] = None,
    observed_only: Annotated[bool, Query(description="leave out unobserved pieces")] = False,
) -> Response:
    if cache.current:
        return cache.not_modified()
    body = answers.get(cache.etag)
    if body is None:
        body = friction_map.pieces_geojson(
            session,
            window,
            bbox,
            settings.mu_threshold,
            route_id=route_id,
            observed_only=observed_only,
        ).encode()
        answers.put(cache.etag, body)
    return cache.tag(geojson_response(body))


@router.get(
    MAPS + "/observations",
    response_model=ObservationCollection,
    summary="Raw observations in a bbox and time window, paged in time order",
    responses={200: {"content": {GEOJSON: {}}}, **problem_responses(401, 403, 422)},
)
def get_observations(
    _: Reader,
    session: ReadSessionDep,
    window: WindowDep,
    bbox: BBoxDep,
    run_id: Annotated[BigId | None, Query(description="only this run")] = None,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 1000,
    cursor: Annotated[str | None, Query(description="next_cursor of the previous page")] = None,
) -> Response:
    body = friction_map.observations_geojson(
        session, window, bbox, limit=limit, cursor=cursor, run_id=run_id
    )
    return geojson_response(body)


@router.get(
    MAPS + "/spots",
    response_model=SpotCollection,
    summary="Slippery spots (μ below the threshold) with their treatment status",
    description="Contiguous stretches of a run with μ below the server's threshold "
    "(FRICTIONMAP_MU_THRESHOLD, default 0.4), with length, when and by which truck, and "
    "whether material landed on them (fully, partly, not; untreated length), judged from "
    "where material landed: the applicator's position behind the wheel and its delay.",
    responses={
        200: {"content": {GEOJSON: {}}},
        **http_cache.NOT_MODIFIED,
        **problem_responses(401, 403, 422),
    },
)
def get_spots(
    _: Reader,
    __: Fresh,
    session: ReadSessionDep,
    cache: MapConditional,
    window: WindowDep,
    bbox: BBoxDep,
    untreated: Annotated[bool, Query(description="only spots not fully treated")] = False,
    truck_id: Annotated[Id | None, Query()] = None,
    run_id: Annotated[BigId | None, Query()] = None,
    min_length_m: Annotated[QueryNumber, Query(ge=0)] = 0.0,
    limit: Annotated[int, Query(ge=1, le=5000)] = 500,
    offset: Annotated[Offset, Query()] = 0,
) -> Response:
    if cache.current:
        return cache.not_modified()
    body = friction_map.spots_geojson(
        session,
        window,
        bbox,
        untreated=untreated,
        truck_id=truck_id,
        run_id=run_id,
        min_length_m=min_length_m,
        limit=limit,
        offset=offset,
    )
    return cache.tag(geojson_response(body))


@router.get(
    MAPS + "/figures",
    response_model=FleetFigures,
    summary="Fleet figures: km driven, km below the threshold, share treated, untreated spots",
    responses=problem_responses(401, 403, 422),
)
def get_fleet_figures(
    _: Reader, __: FreshMaterial, session: ReadSessionDep, settings: SettingsDep, window: WindowDep
) -> dict[str, Any]:
    return fleet_figures.fleet_figures(session, window, settings.mu_threshold)


@router.get(
    "/segments",
    response_model=SegmentFeatureCollection,
    summary="All treatment segments (in a bbox) as GeoJSON, for maps",
    responses={200: {"content": {GEOJSON: {}}}, **problem_responses(401, 403, 422)},
)
def get_segments(_: Reader, session: SessionDep, bbox: BBoxDep) -> Response:
    return geojson_response(route_service.segments_geojson(session, bbox))


@router.get(
    MAPS + "/treated",
    summary="Where material landed in the window (the landing model, per truck)",
    description="Each feature is a stretch of road where a truck's material landed: the "
    "applicator commands placed by the truck's wheel-to-applicator offset and landing "
    "delay (report §3.3), as the slippery spots' treatment is judged.",
    responses={200: {"content": {GEOJSON: {}}}, **problem_responses(401, 403, 422)},
)
def get_treated(
    _: Reader, __: Fresh, session: SessionDep, window: WindowDep, bbox: BBoxDep
) -> Response:
    return geojson_response(treated.treated_geojson(session, window, bbox))


@router.get(
    MAPS + "/spots/places",
    summary="Slippery spots grouped by place, with their passes; open or cleared",
    description="One feature per stretch of road (overlapping spots of several passes), "
    "located by its latest untreated pass; `status` is `cleared` when a later pass "
    "treated it. Places whose every pass was treated are left out.",
    responses={200: {"content": {GEOJSON: {}}}, **problem_responses(401, 403, 422)},
)
def get_spot_places(
    _: Reader, __: Fresh, session: SessionDep, window: WindowDep, bbox: BBoxDep
) -> Response:
    return geojson_response(spot_places.places_geojson(session, window, bbox))


@router.put(
    MAPS + "/spots/{spot_id}/acknowledgement",
    response_model=SpotAcknowledgement,
    summary="Acknowledge a slippery spot (who, when, a note)",
    responses=problem_responses(401, 403, 404, 422),
)
def acknowledge_spot(
    spot_id: Annotated[int, Path(ge=1, le=2**63 - 1)],
    data: SpotAcknowledgementIn,
    who: Reader,
    session: SessionDep,
) -> SpotAcknowledgement:
    return spot_places.acknowledge(session, spot_id, who.name, data.note)
