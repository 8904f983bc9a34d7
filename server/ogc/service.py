"""The feed's queries: pages of a collection's features, one feature, extents, the data
version behind the ETag, and the road-conditions vector tile. SQL with PostGIS throughout.

Everything is read as of a *cutoff*: now − the feed delay, rounded down to
``CUTOFF_STEP_S``, so answers within one step are the same and can be cached.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import text
from sqlalchemy.orm import Session

from server.ogc.collections import (
    DEFAULT_WINDOW,
    FeedCollection,
    mu_class_sql,
    piece_latest_sql,
)
from server.ogc.params import BBox, Interval
from server.services.tiles import EXTENT, check_tile

CUTOFF_STEP_S = 60
"""the cutoff moves in whole minutes"""
COORD_DECIMALS = 7
"""about 1 cm: finer than any GPS fix"""


def cutoff_of(now: datetime, delay_s: float) -> datetime:
    """now − delay, rounded down to a whole ``CUTOFF_STEP_S`` (UTC)."""
    t = (now - timedelta(seconds=delay_s)).astimezone(UTC)
    epoch = int(t.timestamp()) // CUTOFF_STEP_S * CUTOFF_STEP_S
    return datetime.fromtimestamp(epoch, UTC)


@dataclass(frozen=True)
class Query:
    """What a request selects, the cutoff included."""

    cutoff: datetime
    threshold: float
    boxes: list[BBox] | None = None
    interval: Interval | None = None
    default_window: bool = False

    def params(self, fid: int | None = None) -> dict[str, Any]:
        start = self.interval.start if self.interval else None
        end = self.interval.end if self.interval else None
        if self.interval is None and self.default_window:
            start = self.cutoff - DEFAULT_WINDOW
        boxes = self.boxes or []
        first = boxes[0] if boxes else (None, None, None, None)
        second = boxes[1] if len(boxes) > 1 else (None, None, None, None)
        return {
            "cutoff": self.cutoff,
            "thr": self.threshold,
            "a": start,
            "b": end,
            "fid": fid,
            "w": first[0],
            "s": first[1],
            "e": first[2],
            "n": first[3],
            "w2": second[0],
            "e2": second[2],
        }


def _features_sql(source: str) -> str:
    return f"""
WITH sel AS ({source}),
page AS (SELECT * FROM sel ORDER BY id LIMIT :limit OFFSET :offset)
SELECT (SELECT count(*) FROM sel) AS matched,
       coalesce((SELECT json_agg(json_build_object(
           'type', 'Feature', 'id', id,
           'geometry', ST_AsGeoJSON(geom, {COORD_DECIMALS})::json,
           'properties', properties) ORDER BY id) FROM page), '[]'::json)::text AS features
"""


def features_page(
    session: Session, coll: FeedCollection, query: Query, limit: int, offset: int
) -> tuple[int, list[dict[str, Any]]]:
    """(numberMatched, the page's features in id order)."""
    row = session.execute(
        text(_features_sql(coll.source_sql)),
        {**query.params(), "limit": limit, "offset": offset},
    ).one()
    return int(row.matched), json.loads(row.features)


def feature(
    session: Session, coll: FeedCollection, query: Query, fid: int
) -> dict[str, Any] | None:
    """One feature by id, or None when the collection does not show it."""
    row = session.execute(
        text(_features_sql(coll.source_sql)), {**query.params(fid), "limit": 1, "offset": 0}
    ).one()
    found: list[dict[str, Any]] = json.loads(row.features)
    return found[0] if found else None


def extent(
    session: Session, coll: FeedCollection, query: Query
) -> tuple[list[float] | None, list[str | None] | None]:
    """The bbox and time interval of everything the collection shows at the cutoff; the
    interval is open at the end for features without an end time (segments in force)."""
    row = session.execute(
        text(
            f"SELECT ST_XMin(x) AS w, ST_YMin(x) AS s, ST_XMax(x) AS e, ST_YMax(x) AS n, t0, t1 "
            f"FROM (SELECT ST_Extent(geom) AS x, min(t0) AS t0, max(t1) AS t1 "
            f"FROM ({coll.source_sql}) src) agg"
        ),
        query.params(),
    ).one()
    bbox = None if row.w is None else [row.w, row.s, row.e, row.n]
    if row.t0 is None:
        return bbox, None
    return bbox, [row.t0.isoformat(), None if row.t1 is None else row.t1.isoformat()]


_VERSION_SQL = """
SELECT concat_ws('|',
    (SELECT count(*) || ':' || coalesce(max(last_received_at)::text, '') FROM runs),
    (SELECT count(*) || ':' || coalesce(max(updated_at)::text, '') FROM routes),
    (SELECT count(*) || ':' || coalesce(max(updated_at)::text, '') FROM treatment_segments),
    (SELECT count(*) FROM map_refresh_queue),
    (SELECT count(*) || ':' || coalesce(sum(hashtext(truck_id || ':' || route_id)), 0)
     FROM (SELECT id AS truck_id, route_id FROM trucks WHERE route_id IS NOT NULL
           UNION ALL SELECT truck_id, route_id FROM route_assignments) a))
"""
"""What the feed's content depends on: uploads (runs' receipt times), route and segment
edits, map aggregates still pending, and which routes trucks drive. Cheap: no scan of
observations or aggregates."""


def data_version(session: Session, query: Query) -> str:
    """A digest that changes whenever what the feed shows at this cutoff may change."""
    state = str(session.execute(text(_VERSION_SQL)).scalar_one())
    key = f"{state}|{query.cutoff.isoformat()}|{query.threshold}"
    return hashlib.sha256(key.encode()).hexdigest()[:24]


_PIECES_IN_TILE = "SELECT p.id FROM road_pieces p, env WHERE p.geom && env.e4326"

_TILE_SQL = f"""
WITH env AS (SELECT ST_TileEnvelope(:z, :x, :y) AS e3857,
                    ST_Transform(ST_TileEnvelope(:z, :x, :y), 4326) AS e4326),
ml AS ({piece_latest_sql(_PIECES_IN_TILE)}),
mvt AS (
    SELECT ST_AsMVTGeom(ST_Transform(p.geom, 3857), env.e3857, {EXTENT}, 64, true) AS geom,
           p.id AS piece_id, p.route_id, {mu_class_sql("ml.latest_mu")} AS mu_class,
           extract(epoch FROM ml.measured_at)::bigint AS measured_at, ml.treated
    FROM road_pieces p JOIN ml ON ml.piece_id = p.id, env
    WHERE p.geom && env.e4326
)
SELECT ST_AsMVT(mvt, 'road_conditions', {EXTENT}, 'geom') FROM mvt
"""


def road_conditions_tile(session: Session, z: int, x: int, y: int, query: Query) -> bytes:
    """Layer ``road_conditions``: piece_id, route_id, mu_class, measured_at (Unix s), treated;
    the same selection as the collection's items (server/services/tiles.py's envelope)."""
    check_tile(z, x, y)
    params = {**query.params(), "z": z, "x": x, "y": y}
    return bytes(session.execute(text(_TILE_SQL), params).scalar_one() or b"")
