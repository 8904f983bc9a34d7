"""Vector tiles of the friction map (Mapbox Vector Tile, web Mercator z/x/y)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query, Response

from server.auth import Reader
from server.deps import MapConditional, ReadSessionDep
from server.errors import problem_responses
from server.routers.maps import Answers, Fresh, WindowDep
from server.services import http_cache
from server.services import tiles as tile_service

router = APIRouter(prefix="/api/v1/maps/tiles", tags=["maps"])

MVT = "application/vnd.mapbox-vector-tile"
MAX_TILE_INDEX = 2**22 - 1
"""The largest column or row at the deepest zoom (22)."""
TILE_CACHE = "private, max-age=30"
"""a tile is reused for 30 s unasked, then revalidated with its ETag"""


@router.get(
    "/{z}/{x}/{y}.mvt",
    summary="A vector tile of road pieces and observations for a time window",
    description="Layers: `pieces` (piece_id, route_id, latest_mu, min_mu, last_observed_at "
    "in Unix seconds, last_truck_id, treated; below zoom 12 generalised: one line per run of "
    "2^(13 - z) consecutive pieces of a route with its worst piece's latest_mu, the lowest "
    "min_mu, treated only when every observed piece was, its first piece_id and `pieces`, "
    "how many it joins) and `observations` (from zoom 15 each observation with mu, t, "
    "run_id, applicator_on; below, one point per 16-pixel cell with min_mu, mu and count, "
    "kept per hour, so its window is widened to whole hours as the pieces'). "
    "By default tiles below zoom 14 carry only `pieces`. An empty tile is an empty body.",
    response_class=Response,
    responses={
        200: {"content": {MVT: {"schema": {"type": "string", "format": "binary"}}}},
        **http_cache.NOT_MODIFIED,
        **problem_responses(401, 403, 422),
    },
)
def get_tile(
    _: Reader,
    __: Fresh,
    session: ReadSessionDep,
    cache: MapConditional,
    answers: Answers,
    window: WindowDep,
    z: Annotated[int, Path(ge=0, le=22)],
    x: Annotated[int, Path(ge=0, le=MAX_TILE_INDEX, description="column, 0..2^z - 1")],
    y: Annotated[int, Path(ge=0, le=MAX_TILE_INDEX, description="row, 0..2^z - 1")],
    layers: Annotated[
        str | None,
        Query(
            description="comma-separated: pieces, observations, treated "
            "(default: by zoom; treated only when asked for)"
        ),
    ] = None,
) -> Response:
    if cache.current:
        return cache.not_modified(TILE_CACHE)
    body = answers.get(cache.etag)
    if body is None:
        body = tile_service.tile(session, z, x, y, window, tile_service.parse_layers(layers, z))
        answers.put(cache.etag, body)
    return cache.tag(Response(content=body, media_type=MVT), TILE_CACHE)
