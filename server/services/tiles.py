"""Mapbox vector tiles of road pieces and observations (PostGIS ST_AsMVT), web Mercator.

Layer ``pieces``: the road friction map's pieces with ``latest_mu``, ``min_mu``,
``last_observed_at`` (Unix seconds), ``last_truck_id`` and ``treated`` for the window.
Layer ``observations``: from zoom ``RAW_ZOOM`` the observations themselves (at most
``MAX_POINTS``, newest first, exact window); below it one point per 16 × 16 tile-pixel
cell with the cell's ``min_mu``, ``mu`` (mean) and ``count``, so a zoomed-out tile stays
small. The grid is read from its roll-up (``observation_cells``: per cell and hour, and
per day), so like the pieces its window is widened to whole hours.

By default a tile below ``OBSERVATIONS_MIN_ZOOM`` has only the pieces layer: zoomed out,
the pieces are the map. Ask for ``layers=observations`` explicitly to get the grid too.
"""

from __future__ import annotations

import json
import math

from sqlalchemy import text
from sqlalchemy.orm import Session

from server.errors import FieldProblem, InvalidInputError
from server.models.road_pieces import GENERALISED_ZOOMS
from server.services import treated
from server.services.friction_map import BBox, Window
from server.services.observation_cells import (
    CELLS_OF_TILE,
    CELLS_PER_TILE,
    RAW_ZOOM,
    WORLD_M,
    tile_key,
)
from server.services.piece_state import (
    LINE_AGG_SQL,
    buckets_for,
    piece_agg_sql,
    pieces_per_line,
    shape_zoom,
    window_buckets,
)

EXTENT = 4096
MAX_POINTS = 20_000
LAYERS = ("pieces", "observations", "treated")
"""``treated`` (where material landed, as ``GET /maps/treated``) only when asked for."""
OBSERVATIONS_MIN_ZOOM = 14

_ENV = """
env AS (SELECT ST_TileEnvelope(:z, :x, :y) AS e3857,
               ST_Transform(ST_TileEnvelope(:z, :x, :y), 4326) AS e4326)"""

_PIECES_TILE = f"""
WITH {_ENV},
pcs AS (
    SELECT sh.piece_id AS id, sh.geom FROM road_piece_shapes sh, env
    WHERE sh.zoom = {{shape_zoom}} AND sh.geom && env.e3857
),
{{agg}},
mvt AS (
    SELECT ST_AsMVTGeom(pcs.geom, env.e3857, {EXTENT}, 64, true) AS geom,
           pcs.id AS piece_id, p.route_id, agg.latest_mu, agg.min_mu,
           extract(epoch FROM agg.last_t)::bigint AS last_observed_at,
           agg.truck_id AS last_truck_id, coalesce(agg.treated, false) AS treated
    FROM pcs JOIN road_pieces p ON p.id = pcs.id LEFT JOIN agg ON agg.piece_id = pcs.id, env
)
SELECT ST_AsMVT(mvt, 'pieces', {EXTENT}, 'geom') FROM mvt
"""
"""The pieces' lines come pre-transformed to web Mercator, and below ``FULL_ZOOM``
pre-simplified for the zoom (``road_piece_shapes``); their values from the current state."""

_LINES_TILE = f"""
WITH {_ENV},
lines AS (
    SELECT ln.route_id, ln.grp, ln.geom FROM road_line_shapes ln, env
    WHERE ln.zoom = {{zoom}} AND ln.geom && env.e3857
),
pcs AS (
    SELECT p.id, lines.route_id, lines.grp, lines.geom FROM lines
    JOIN road_pieces p ON p.route_id = lines.route_id
     AND p.seq >= lines.grp * {{per_line}} AND p.seq < (lines.grp + 1) * {{per_line}}
),
{{agg}},
{LINE_AGG_SQL},
mvt AS (
    SELECT ST_AsMVTGeom(w.geom, env.e3857, {EXTENT}, 64, true) AS geom,
           w.piece_id, w.route_id, w.pieces, w.latest_mu, w.min_mu,
           extract(epoch FROM w.last_t)::bigint AS last_observed_at,
           w.truck_id AS last_truck_id, w.treated
    FROM line_worst w, env
)
SELECT ST_AsMVT(mvt, 'pieces', {EXTENT}, 'geom') FROM mvt
"""
"""Below ``GENERALISED_ZOOMS`` the layer ``pieces`` holds generalised lines: runs of
``pieces_per_line(z)`` consecutive pieces of a route (``road_line_shapes``), each with the
worst of its pieces (``piece_state.LINE_AGG_SQL``) and how many ``pieces`` it joins."""

_OBS_RAW_TILE = f"""
WITH {_ENV},
obs AS (
    SELECT o.geom, o.mu, o.t, o.run_id, o.applicator_on FROM observations o, env
    WHERE o.geom && env.e4326 AND o.t >= :since AND o.t < :until
    ORDER BY o.t DESC LIMIT {MAX_POINTS}
),
mvt AS (
    SELECT ST_AsMVTGeom(ST_Transform(obs.geom, 3857), env.e3857, {EXTENT}, 0, true) AS geom,
           obs.mu, extract(epoch FROM obs.t)::bigint AS t, obs.run_id, obs.applicator_on
    FROM obs, env
)
SELECT ST_AsMVT(mvt, 'observations', {EXTENT}, 'geom') FROM mvt
"""

_OBS_GRID_TILE = f"""
WITH {_ENV},
{CELLS_OF_TILE},
mvt AS (
    SELECT ST_AsMVTGeom(cells.g, env.e3857, {EXTENT}, 0, true) AS geom,
           cells.min_mu, cells.mu, cells.count
    FROM cells, env
)
SELECT ST_AsMVT(mvt, 'observations', {EXTENT}, 'geom') FROM mvt
"""
"""The grid from the roll-up: the cells of the window's hours and days, not the raw
observations (``observation_cells``)."""


_TREATED_TILE = f"""
WITH {_ENV},
src AS (
    SELECT * FROM json_to_recordset(CAST(:rows AS json)) AS x(
        geojson text, run_id bigint, truck_id bigint, t_start bigint, t_end bigint,
        length_m double precision)
),
mvt AS (
    SELECT ST_AsMVTGeom(ST_Transform(ST_SetSRID(ST_GeomFromGeoJSON(src.geojson), 4326), 3857),
                        env.e3857, {EXTENT}, 64, true) AS geom,
           src.run_id, src.truck_id, src.t_start, src.t_end, src.length_m
    FROM src, env
)
SELECT ST_AsMVT(mvt, 'treated', {EXTENT}, 'geom') FROM mvt WHERE geom IS NOT NULL
"""


def tile_bbox(z: int, x: int, y: int) -> BBox:
    """The tile's west, south, east and north edges in degrees (WGS 84)."""
    n = 1 << z

    def lat(row: int) -> float:
        return math.degrees(math.atan(math.sinh(math.pi * (1 - 2 * row / n))))

    return (x / n * 360.0 - 180.0, lat(y + 1), (x + 1) / n * 360.0 - 180.0, lat(y))


def _treated_rows(session: Session, z: int, x: int, y: int, window: Window) -> str:
    """The window's landed stretches touching the tile, as JSON rows for _TREATED_TILE."""
    rows = [
        {
            "geojson": json.dumps({"type": "LineString", "coordinates": lt.coordinates}),
            "run_id": lt.run_id,
            "truck_id": lt.truck_id,
            "t_start": int(lt.t_start.timestamp()),
            "t_end": int(lt.t_end.timestamp()),
            "length_m": lt.length_m,
        }
        for lt in treated.landed_in(session, window, tile_bbox(z, x, y))
    ]
    return json.dumps(rows)


def check_tile(z: int, x: int, y: int) -> None:
    n = 1 << z
    for name, v in (("x", x), ("y", y)):
        if not 0 <= v < n:
            raise InvalidInputError(
                f"tile {name}={v} is outside zoom {z} (0..{n - 1})",
                [FieldProblem(field=name, message=f"must be in 0..{n - 1}", type="out_of_range")],
            )


def default_layers(z: int) -> tuple[str, ...]:
    return ("pieces", "observations") if z >= OBSERVATIONS_MIN_ZOOM else ("pieces",)


def parse_layers(value: str | None, z: int) -> tuple[str, ...]:
    if value is None:
        return default_layers(z)
    names = tuple(v.strip() for v in value.split(",") if v.strip())
    for i, name in enumerate(names):
        if name not in LAYERS:
            raise InvalidInputError(
                f"unknown tile layer {name!r}; known: {', '.join(LAYERS)}",
                [FieldProblem(field="layers", index=i, message="unknown layer", type="enum")],
            )
    return names or default_layers(z)


def tile(
    session: Session, z: int, x: int, y: int, window: Window, layers: tuple[str, ...] = LAYERS
) -> bytes:
    """The MVT bytes of tile z/x/y with the requested layers (empty layers are left out).

    ``treated`` comes first in the tile: clients draw layers in tile order, so where
    material landed lies under the pieces' colours, as on the close-up map."""
    check_tile(z, x, y)
    params = {"z": z, "x": x, "y": y, "since": window.since, "until": window.until}
    out = b""
    if "treated" in layers:
        rows = _treated_rows(session, z, x, y, window)
        mvt = session.execute(text(_TREATED_TILE), {**params, "rows": rows}).scalar_one()
        out += bytes(mvt or b"")
    if "pieces" in layers:
        buckets = buckets_for(session, window.since, window.until)
        # the zoom inline (an int), so the planner takes that zoom's partial index
        if z < GENERALISED_ZOOMS:
            sql = _LINES_TILE.replace("{zoom}", str(int(z))).replace(
                "{per_line}", str(pieces_per_line(z))
            )
        else:
            sql = _PIECES_TILE.replace("{shape_zoom}", str(int(shape_zoom(z))))
        sql = sql.replace("{agg}", piece_agg_sql(buckets))
        out += bytes(session.execute(text(sql), {**params, **buckets.params()}).scalar_one() or b"")
    if "observations" in layers:
        if z >= RAW_ZOOM:
            sql, extra = _OBS_RAW_TILE, {}
        else:
            sql = _OBS_GRID_TILE
            extra = {
                "tile": tile_key(z, x, y),
                "cell_m": WORLD_M / (1 << z) / CELLS_PER_TILE,
                **window_buckets(window.since, window.until).params(),
            }
        out += bytes(session.execute(text(sql), {**params, **extra}).scalar_one() or b"")
    return out
