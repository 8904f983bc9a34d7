"""The feed's three collections and the μ classes its road conditions are reported in.

Each collection is a SQL source over our tables that yields ``id``, ``geom`` and a JSON
``properties`` object with nothing about trucks, operators or runs, already restricted
to data older than the feed's cutoff (now − ``FRICTIONMAP_PUBLIC_FEED_DELAY_S``) and to
the request's bbox and time interval. :mod:`server.ogc.service` pages over it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

from domain.display import mu_classes

DEFAULT_WINDOW = timedelta(hours=24)
"""without ``datetime``, road conditions and spots of the 24 hours before the cutoff"""


def _classes_with_threshold_param() -> list[dict[str, Any]]:
    """domain/display.py's μ classes with NaN where the threshold setting goes."""
    return mu_classes(math.nan)


def mu_class_sql(column: str) -> str:
    """A SQL CASE naming the μ class of ``column`` (domain/display.py's classes: good,
    reduced, slippery, ice); the threshold is the ``:thr`` parameter."""
    arms = []
    for c in _classes_with_threshold_param():
        if c["min_mu"] is None:
            arms.append(f"ELSE '{c['key']}'")
        else:
            bound = ":thr" if math.isnan(c["min_mu"]) else repr(float(c["min_mu"]))
            arms.append(f"WHEN {column} >= {bound} THEN '{c['key']}'")
    return "CASE " + " ".join(arms) + " END"


def legend(threshold: float) -> list[dict[str, Any]]:
    """The classes (key, label, min_mu, color; the last has no ``min_mu``), for pages and
    collection descriptions: the supervisor map's legend, defined once in domain/display.py."""
    return [{k: c[k] for k in ("key", "label", "min_mu", "color")} for c in mu_classes(threshold)]


CLASS_COLORS = {c["key"]: c["color"] for c in _classes_with_threshold_param()}
"""colour by class key (the colours do not depend on the threshold)"""


_BBOX = """(CAST(:w AS float8) IS NULL
    OR ST_Intersects({geom}, ST_MakeEnvelope(:w, :s, :e, :n, 4326))
    OR (CAST(:w2 AS float8) IS NOT NULL
        AND ST_Intersects({geom}, ST_MakeEnvelope(:w2, :s, :e2, :n, 4326))))"""
"""bbox filter; a box across the antimeridian comes as two boxes (w..e and w2..e2)"""

_FID = "(CAST(:fid AS bigint) IS NULL OR {id} = :fid)"


def piece_latest_sql(pieces: str) -> str:
    """Per road piece among ``pieces`` (a SQL query of piece ids), its latest measurement in
    the interval [a, b] and before the cutoff: the μ then, whether material landed on that
    pass, and when. A stats row counts only when its last observation is before the cutoff,
    so nothing newer ever shows."""
    return f"""
SELECT st.piece_id,
       (array_agg(st.last_mu ORDER BY st.last_t DESC))[1] AS latest_mu,
       (array_agg(st.treated ORDER BY st.last_t DESC))[1] AS treated,
       max(st.last_t) AS measured_at
FROM road_piece_stats st
WHERE st.last_t <= :cutoff AND st.hour <= :cutoff
  AND (CAST(:b AS timestamptz) IS NULL OR (st.last_t <= :b AND st.hour <= :b))
  AND (CAST(:a AS timestamptz) IS NULL
       OR (st.last_t >= :a AND st.hour >= date_trunc('hour', CAST(:a AS timestamptz), 'UTC')))
  AND {_FID.format(id="st.piece_id")}
  AND st.piece_id IN ({pieces})
GROUP BY st.piece_id
"""


_PIECES_IN_BBOX = f"SELECT id FROM road_pieces WHERE {_BBOX.format(geom='geom')}"

_ROAD_CONDITIONS = f"""
SELECT p.id, p.geom, ml.measured_at AS t0, ml.measured_at AS t1,
       json_build_object(
           'route_id', p.route_id, 'seq', p.seq,
           'start_m', round(p.start_m::numeric, 1), 'end_m', round(p.end_m::numeric, 1),
           'mu_class', {mu_class_sql("ml.latest_mu")},
           'measured_at', ml.measured_at, 'treated', ml.treated) AS properties
FROM ({piece_latest_sql(_PIECES_IN_BBOX)}) ml
JOIN road_pieces p ON p.id = ml.piece_id
"""

_SLIPPERY_SPOTS = f"""
SELECT sp.id, sp.geom, sp.t_start AS t0, sp.t_end AS t1,
       json_build_object(
           'severity', {mu_class_sql("sp.min_mu")},
           'treatment', sp.status,
           'length_m', round(sp.length_m::numeric, 1),
           'untreated_m', round(sp.untreated_m::numeric, 1),
           'seen_from', sp.t_start, 'seen_until', sp.t_end) AS properties
FROM slippery_spots sp
WHERE sp.t_end <= :cutoff
  AND (CAST(:b AS timestamptz) IS NULL OR sp.t_start <= :b)
  AND (CAST(:a AS timestamptz) IS NULL OR sp.t_end >= :a)
  AND {_FID.format(id="sp.id")}
  AND {_BBOX.format(geom="sp.geom")}
"""

PUBLISHED_SEGMENTS_WHERE = """
s.enabled AND s.updated_at <= :cutoff
AND s.route_id IN (SELECT route_id FROM trucks WHERE route_id IS NOT NULL
                   UNION SELECT route_id FROM route_assignments)
"""
"""The segments trucks get in their route packages (enabled, on a route some truck
drives; server/services/route_package.py), unchanged for the feed's delay."""

_TREATMENT_SEGMENTS = f"""
SELECT s.id, s.geom, s.updated_at AS t0, CAST(NULL AS timestamptz) AS t1,
       json_build_object(
           'kind', s.kind, 'route_id', s.route_id,
           'start_m', round(s.start_m::numeric, 1), 'end_m', round(s.end_m::numeric, 1),
           'params', s.params, 'in_force_since', s.updated_at) AS properties
FROM treatment_segments s
WHERE {PUBLISHED_SEGMENTS_WHERE}
  AND (CAST(:b AS timestamptz) IS NULL OR s.updated_at <= :b)
  AND {_FID.format(id="s.id")}
  AND {_BBOX.format(geom="s.geom")}
"""


@dataclass(frozen=True)
class FeedCollection:
    id: str
    title: str
    description: str
    source_sql: str
    """yields id, geom, t0, t1 (the feature's time span, for the extent; t1 NULL when it has
    no end) and properties"""
    temporal: str
    """how ``datetime`` selects, for the docs and the OpenAPI document"""
    default_window: bool
    """without ``datetime``, only the ``DEFAULT_WINDOW`` before the cutoff"""


COLLECTIONS: dict[str, FeedCollection] = {
    c.id: c
    for c in (
        FeedCollection(
            "road_conditions",
            "Road conditions",
            "Road pieces (at most 50 m of a plow route) with the road-surface class of their "
            "latest friction measurement (mu_class: good, reduced, slippery, ice), when "
            "it was measured and whether de-icing material landed on that pass.",
            _ROAD_CONDITIONS,
            "measured_at: each piece's latest measurement within the interval",
            True,
        ),
        FeedCollection(
            "slippery_spots",
            "Slippery spots",
            "Stretches of road measured below the friction threshold, with their severity "
            "(the μ class of their lowest friction) and whether material covered them "
            "(treatment: fully, partly, not).",
            _SLIPPERY_SPOTS,
            "seen_from..seen_until intersects the interval",
            True,
        ),
        FeedCollection(
            "treatment_segments",
            "Treatment segments",
            "Stretches of plow routes that get de-icing material by default (curves, grades, "
            "bridges, stop signs, traffic lights, ...), as published to the trucks.",
            _TREATMENT_SEGMENTS,
            "in force since in_force_since: selected when that is before the interval's end",
            False,
        ),
    )
}
