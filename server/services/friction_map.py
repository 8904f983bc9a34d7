"""The road friction map, raw observations, slippery spots and fleet figures, from PostGIS.

Time windows are half-open ``[since, until)``. The aggregated products (pieces, figures)
are kept per UTC hour (pieces also per UTC day: ``piece_state``), so for them the window is
widened to whole hours: from the hour
``since`` falls in up to the end of the hour ``until`` falls in. Raw observations and
spots use the exact window. JSON for large answers is built in SQL.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import text
from sqlalchemy.orm import Session

from server.errors import FieldProblem, InvalidInputError
from server.schemas.fields import INT8_MAX
from server.services.piece_state import buckets_for, piece_agg_sql

BBox = tuple[float, float, float, float]


@dataclass(frozen=True)
class Window:
    since: datetime
    until: datetime

    def members(self) -> dict[str, str]:
        return {"since": self.since.isoformat(), "until": self.until.isoformat()}


def _bbox_params(bbox: BBox | None) -> dict[str, float | None]:
    return dict(zip("wsen", bbox or (None, None, None, None), strict=True))


_PIECE_FILTER = """
(CAST(:w AS float8) IS NULL OR p.geom && ST_MakeEnvelope(:w, :s, :e, :n, 4326))
  AND (CAST(:route AS int) IS NULL OR p.route_id = :route)"""

_UNOBSERVED = (
    ',"latest_mu":null,"min_mu":null,"observations":0,"last_observed_at":null,'
    '"last_truck_id":null,"last_truck":null,"treated":false}}'
)

_PIECES_SQL = f"""
WITH pcs AS (SELECT p.id FROM road_pieces p WHERE {_PIECE_FILTER}),
{{agg}}
SELECT '[' || coalesce(string_agg(
    p.feature_head || CASE WHEN agg.piece_id IS NULL THEN CAST(:unobserved AS text) ELSE concat(
        ',"latest_mu":', agg.latest_mu, ',"min_mu":', agg.min_mu,
        ',"observations":', agg.n,
        ',"last_observed_at":', to_json(agg.last_t),
        ',"last_truck_id":', agg.truck_id,
        ',"last_truck":', to_json(t.name),
        ',"treated":', CASE WHEN agg.treated THEN 'true' ELSE 'false' END, '}}}}')
    END, ',' ORDER BY p.route_id, p.seq), '') || ']'
FROM road_pieces p LEFT JOIN agg ON agg.piece_id = p.id LEFT JOIN trucks t ON t.id = agg.truck_id
WHERE {_PIECE_FILTER} AND (NOT :observed_only OR agg.piece_id IS NOT NULL)
"""
"""Every value in the observed branch is non-null (aggregates over at least one bucket,
and the truck exists), so plain concatenation is valid JSON; the piece's static part
comes precomputed from ``road_pieces.feature_head``, and the window's values from the
current state (``piece_state``), not from the history."""


def pieces_features_json(
    session: Session,
    window: Window,
    bbox: BBox | None,
    *,
    route_id: int | None = None,
    observed_only: bool = False,
) -> str:
    """The pieces' GeoJSON features (a JSON array, as text)."""
    buckets = buckets_for(session, window.since, window.until)
    return str(
        session.execute(
            text(_PIECES_SQL.replace("{agg}", piece_agg_sql(buckets))),
            {
                **_bbox_params(bbox),
                **buckets.params(),
                "route": route_id,
                "observed_only": observed_only,
                "unobserved": _UNOBSERVED,
            },
        ).scalar_one()
    )


def pieces_geojson(
    session: Session, window: Window, bbox: BBox | None, threshold: float, **kw: Any
) -> str:
    meta = json.dumps({**window.members(), "mu_threshold": threshold, "resolution": "hour"})
    features = pieces_features_json(session, window, bbox, **kw)
    return f'{{"type": "FeatureCollection", "features": {features}, "meta": {meta}}}'


# ---- raw observations ------------------------------------------------------------------------

_OBS_SQL = """
WITH page AS (
    SELECT o.run_id, o.t, o.geom, o.mu, o.speed_mps, o.heading_deg, o.alt_m, o.applicator_on,
           o.applicator_reason, o.quality, o.fix_time, r.truck_id
    FROM observations o JOIN runs r ON r.id = o.run_id
    WHERE o.t >= :since AND o.t < :until
      AND (CAST(:w AS float8) IS NULL OR o.geom && ST_MakeEnvelope(:w, :s, :e, :n, 4326))
      AND (CAST(:run AS bigint) IS NULL OR o.run_id = :run)
      AND (CAST(:ct AS timestamptz) IS NULL OR (o.t, o.run_id) > (:ct, :cr))
    ORDER BY o.t, o.run_id
    LIMIT :limit
), numbered AS (
    SELECT page.*, row_number() OVER (ORDER BY t, run_id) AS k FROM page
)
SELECT coalesce(string_agg(concat(
    '{"type":"Feature","geometry":', ST_AsGeoJSON(geom, 7),
    ',"properties":{"run_id":', run_id, ',"truck_id":', truck_id, ',"t":', to_json(t),
    ',"fix_time":', coalesce(to_json(fix_time)::text, 'null'), ',"mu":', mu,
    ',"speed_mps":', coalesce(speed_mps::text, 'null'),
    ',"heading_deg":', coalesce(heading_deg::text, 'null'),
    ',"alt_m":', coalesce(alt_m::text, 'null'),
    ',"applicator_on":', CASE WHEN applicator_on THEN 'true' ELSE 'false' END,
    ',"applicator_reason":', to_json(applicator_reason), ',"quality":', to_json(quality), '}}'
    ), ',' ORDER BY k) FILTER (WHERE k <= :page_size), '') AS features,
    count(*) AS n,
    (array_agg(t ORDER BY k) FILTER (WHERE k = :page_size))[1] AS last_t,
    (array_agg(run_id ORDER BY k) FILTER (WHERE k = :page_size))[1] AS last_run
FROM numbered
"""


def parse_cursor(cursor: str | None) -> tuple[datetime | None, int | None]:
    if not cursor:
        return None, None
    try:
        t_text, run_text = cursor.rsplit("|", 1)
        t, run_id = datetime.fromisoformat(t_text), int(run_text)
        if t.tzinfo is None or not 0 < run_id <= INT8_MAX:
            raise ValueError(cursor)
        return t, run_id
    except ValueError as exc:
        raise InvalidInputError(
            f"cursor {cursor!r} is not one this server made",
            [
                FieldProblem(
                    field="cursor", message="give next_cursor unchanged", type="value_error"
                )
            ],
        ) from exc


def observations_geojson(
    session: Session,
    window: Window,
    bbox: BBox | None,
    *,
    limit: int,
    cursor: str | None = None,
    run_id: int | None = None,
) -> str:
    """One page of observations in time order as a FeatureCollection (JSON text) with the
    cursor of the next page (null on the last); built in SQL."""
    ct, cr = parse_cursor(cursor)
    row = session.execute(
        text(_OBS_SQL),
        {
            **_bbox_params(bbox),
            "since": window.since,
            "until": window.until,
            "run": run_id,
            "ct": ct,
            "cr": cr,
            "limit": limit + 1,
            "page_size": limit,
        },
    ).one()
    nxt = f"{row.last_t.isoformat()}|{row.last_run}" if row.n > limit else None
    return (
        f'{{"type": "FeatureCollection", "features": [{row.features}], '
        f'"next_cursor": {json.dumps(nxt)}}}'
    )


# ---- slippery spots --------------------------------------------------------------------------

_SPOTS_WHERE = """
FROM slippery_spots sp JOIN trucks tr ON tr.id = sp.truck_id
WHERE sp.t_end >= :since AND sp.t_start < :until
  AND (CAST(:w AS float8) IS NULL OR sp.geom && ST_MakeEnvelope(:w, :s, :e, :n, 4326))
  AND (NOT :untreated OR sp.status <> 'fully')
  AND (CAST(:truck AS int) IS NULL OR sp.truck_id = :truck)
  AND (CAST(:run AS bigint) IS NULL OR sp.run_id = :run)
  AND sp.length_m >= :min_len
"""

_SPOTS_SQL = f"""
WITH page AS (
    SELECT sp.*, tr.name AS truck_name {_SPOTS_WHERE}
    ORDER BY sp.t_start DESC, sp.id DESC LIMIT :limit OFFSET :offset
)
SELECT coalesce(json_agg(json_build_object(
    'type', 'Feature', 'id', id, 'geometry', ST_AsGeoJSON(geom, 7)::json,
    'properties', json_build_object(
        'spot_id', id, 'run_id', run_id, 'truck_id', truck_id, 'truck', truck_name,
        'seen_at', t_start, 'seen_until', t_end,
        'start_m', round(start_m::numeric, 2), 'end_m', round(end_m::numeric, 2),
        'length_m', round(length_m::numeric, 2), 'min_mu', min_mu, 'mu_threshold', threshold,
        'treatment', status, 'treated_m', round(treated_m::numeric, 2),
        'untreated_m', round(untreated_m::numeric, 2))
    ) ORDER BY t_start DESC, id DESC), '[]'::json)::text
FROM page
"""


def spots_geojson(
    session: Session,
    window: Window,
    bbox: BBox | None,
    *,
    untreated: bool = False,
    truck_id: int | None = None,
    run_id: int | None = None,
    min_length_m: float = 0.0,
    limit: int = 500,
    offset: int = 0,
) -> str:
    """Slippery spots seen in the window, newest first, as a GeoJSON FeatureCollection."""
    params = {
        **_bbox_params(bbox),
        "since": window.since,
        "until": window.until,
        "untreated": untreated,
        "truck": truck_id,
        "run": run_id,
        "min_len": min_length_m,
        "limit": limit,
        "offset": offset,
    }
    features = session.execute(text(_SPOTS_SQL), params).scalar_one()
    total = session.execute(text(f"SELECT count(*) {_SPOTS_WHERE}"), params).scalar_one()
    meta = json.dumps({**window.members(), "total": total, "limit": limit, "offset": offset})
    return f'{{"type": "FeatureCollection", "features": {features}, "meta": {meta}}}'
