"""The friction map's current state: what a map window reads instead of the history.

``road_piece_stats`` (per piece, run and hour) grows with every run. The map reads three
tables derived from it in the same refresh (``map_refresh.refresh_run``), whose size is
bounded by pieces × hours, not by runs:

* ``road_piece_hours``: per piece and UTC hour, all runs together: count, min μ, whether
  material landed, and the latest observation (time, μ, truck);
* ``road_piece_days``: the same per UTC day (count, min μ, treated, latest time), rolled up
  from the hours, so a 7-30 day window reads one row per piece and day;
* ``road_piece_latest``: per piece its latest observation over all time, which is the
  window's latest for every live window (the common case); a window ending in the past
  looks the latest up in ``road_piece_hours`` by (piece, time).
* ``road_piece_since``: per piece and UTC day of the last ``SINCE_DAYS``, everything from
  that day on: a *live* window (no data at or after its end, the supervisor's "last 24 h"
  or "last 30 days") reads one row per piece for its whole days, the hours before them
  from the hours, so what it reads stops growing with the history (:func:`buckets_for`).

A window ``[since, until)`` covers the hours from the one ``since`` falls in up to the end
of the one ``until`` falls in (as before: ``meta.resolution = "hour"``). Its whole UTC days
are read from the days, the hours before the first and after the last whole day from the
hours (:func:`window_buckets`); a live window its days from ``road_piece_since``. The
answers are those of the history query, which ``tests/server/test_piece_state.py`` keeps
as the reference.

Far tiles (zooms below ``GENERALISED_ZOOMS``) draw a route as lines of
:func:`pieces_per_line` consecutive pieces (``road_line_shapes``), each with the worst of
its pieces (:data:`LINE_AGG_SQL`): a whole-area z10 tile has ~1,000 lines, not 8,000.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import text
from sqlalchemy.orm import Session

from server.models.road_pieces import GENERALISED_ZOOMS, SHAPE_ZOOMS
from server.services.utc_buckets import DAY, HOUR, ceil_utc, floor_utc

FULL_ZOOM = SHAPE_ZOOMS - 1
"""tiles from this zoom on use the pieces' lines unsimplified (``road_piece_shapes``)"""
SINCE_DAYS = 32
"""``road_piece_since`` keeps the days from this many days before today (UTC) on: enough
for a 30-day window starting mid-day"""
_RETAINED_SINCE = f"(date_trunc('day', now(), 'UTC') - make_interval(days => {SINCE_DAYS}))"
"""the first day ``road_piece_since`` holds (the database's clock: the refresh and the
reads use the same one, and a later read only ever asks for later days)"""
_LOCK_KEY = 0x464D_0017
"""advisory lock serialising bucket updates: two runs on one piece-hour must not both
compute it from a snapshot missing the other's rows"""


def shape_zoom(z: int) -> int:
    """The ``road_piece_shapes`` zoom a tile of zoom ``z`` reads."""
    return min(z, FULL_ZOOM)


def pieces_per_line(z: int) -> int:
    """How many consecutive pieces one generalised line of zoom ``z`` holds: about 3-4
    pixels of a 256-pixel tile at any zoom (z11: 4 pieces, 200 m; z10: 8, 400 m)."""
    if not 0 <= z < GENERALISED_ZOOMS:
        raise ValueError(f"zoom {z} has no generalised lines")
    return 1 << (FULL_ZOOM - z)


@dataclass(frozen=True)
class Buckets:
    """A window as bucket ranges (half-open): hours ``[h0, h1)`` and ``[h2, h3)``, days
    ``[d0, d1)``, and everything from day ``s0`` on (``road_piece_since``; None: nothing)."""

    h0: datetime
    h1: datetime
    h2: datetime
    h3: datetime
    d0: datetime
    d1: datetime
    s0: datetime | None = None

    def params(self) -> dict[str, datetime | None]:
        return {k: getattr(self, k) for k in ("h0", "h1", "h2", "h3", "d0", "d1", "s0")}


def window_buckets(since: datetime, until: datetime) -> Buckets:
    """The hour and day buckets of the window ``[since, until)`` widened to whole hours."""
    h_start, h_end = floor_utc(since, HOUR), ceil_utc(until, HOUR)
    d_start, d_end = ceil_utc(h_start, DAY), floor_utc(h_end, DAY)
    if d_start >= d_end:  # no whole day: hours only
        return Buckets(h_start, h_end, h_end, h_end, h_end, h_end)
    return Buckets(h_start, d_start, d_end, h_end, d_start, d_end)


_LIVE = text(f"SELECT (SELECT max(hour) FROM road_piece_hours), {_RETAINED_SINCE} AS retained")


def buckets_for(session: Session, since: datetime, until: datetime) -> Buckets:
    """The buckets a read of ``[since, until)`` takes: for a live window (nothing stored
    at or after its last hour) whose first day boundary is retained, the hours up to
    that boundary and ``road_piece_since`` from it; else :func:`window_buckets`."""
    b = window_buckets(since, until)
    first_day = ceil_utc(b.h0, DAY)
    if first_day >= b.h3:
        return b  # no day boundary inside: hours only
    last_hour, retained = session.execute(_LIVE).one()
    if (last_hour is None or last_hour < b.h3) and first_day >= retained:
        return Buckets(b.h0, first_day, b.h3, b.h3, b.h3, b.h3, s0=first_day)
    return b


PIECE_AGG_SQL = """
buckets AS (
    SELECT piece_id, n, min_mu, treated, last_t FROM road_piece_hours
    WHERE (hour >= :h0 AND hour < :h1) OR (hour >= :h2 AND hour < :h3)
    UNION ALL
    SELECT piece_id, n, min_mu, treated, last_t FROM road_piece_days
    WHERE day >= :d0 AND day < :d1
),
grouped AS (
    SELECT b.piece_id, min(b.min_mu) AS min_mu, sum(b.n) AS n, bool_or(b.treated) AS treated,
           max(b.last_t) AS last_t
    FROM buckets b JOIN pcs ON pcs.id = b.piece_id
    GROUP BY b.piece_id
),
agg AS (
    SELECT g.piece_id, g.min_mu, g.n, g.treated, g.last_t,
           coalesce(l.last_mu, h.last_mu) AS latest_mu,
           coalesce(l.last_truck_id, h.last_truck_id) AS truck_id
    FROM grouped g
    LEFT JOIN road_piece_latest l ON l.piece_id = g.piece_id AND l.last_t = g.last_t
    LEFT JOIN LATERAL (
        SELECT ph.last_mu, ph.last_truck_id FROM road_piece_hours ph
        WHERE l.piece_id IS NULL AND ph.piece_id = g.piece_id AND ph.last_t = g.last_t
        LIMIT 1
    ) h ON true
)"""
"""Per piece of the query's ``pcs`` (a CTE with ``id``): min μ, count, treated, and the
latest observation (time, μ, truck) in the window; parameters from :class:`Buckets`
(``s0`` None: a window that is not live)."""

LIVE_PIECE_AGG_SQL = """
agg AS (
    SELECT g.piece_id, g.min_mu, g.n, g.treated, l.last_t, l.last_mu AS latest_mu,
           l.last_truck_id AS truck_id
    FROM (
        SELECT b.piece_id, min(b.min_mu) AS min_mu, sum(b.n) AS n,
               bool_or(b.treated) AS treated
        FROM (
            SELECT piece_id, n, min_mu, treated FROM road_piece_hours
            WHERE hour >= :h0 AND hour < :h1
            UNION ALL
            SELECT piece_id, n, min_mu, treated FROM road_piece_since WHERE day = :s0
        ) b JOIN pcs ON pcs.id = b.piece_id
        GROUP BY b.piece_id
    ) g JOIN road_piece_latest l ON l.piece_id = g.piece_id
)"""
""":data:`PIECE_AGG_SQL` for a live window (``s0`` set): its hours before ``s0`` and one
``road_piece_since`` row per piece, and the window's latest observation is the piece's
latest of all (nothing is stored after the window), so no time is compared, no hour row
looked up, and the statement is small enough to plan quickly."""


def piece_agg_sql(buckets: Buckets) -> str:
    """The ``agg`` CTE(s) that read the window ``buckets``: :data:`LIVE_PIECE_AGG_SQL` for
    a live window, else :data:`PIECE_AGG_SQL`."""
    return PIECE_AGG_SQL if buckets.s0 is None else LIVE_PIECE_AGG_SQL


LINE_AGG_SQL = """
line_worst AS (
    SELECT DISTINCT ON (pcs.route_id, pcs.grp) pcs.route_id, pcs.grp, pcs.geom,
           min(pcs.id) OVER line AS piece_id, count(*) OVER line AS pieces,
           min(agg.min_mu) OVER line AS min_mu,
           coalesce(bool_and(agg.treated) OVER line, false) AS treated,
           agg.latest_mu, agg.last_t, agg.truck_id
    FROM pcs LEFT JOIN agg ON agg.piece_id = pcs.id
    WINDOW line AS (PARTITION BY pcs.route_id, pcs.grp)
    ORDER BY pcs.route_id, pcs.grp, agg.latest_mu NULLS LAST, agg.last_t DESC
)"""
"""Per generalised line (``pcs``: its pieces' ``id`` with the line's ``route_id``, ``grp``
and ``geom``; ``agg`` from :func:`piece_agg_sql`) its worst piece, in one pass: ``latest_mu``
the lowest latest μ of its pieces, with that reading's time and truck; ``min_mu`` the
lowest μ; ``treated`` only when material landed on every observed piece; ``piece_id`` its
first piece, ``pieces`` how many it joins."""


# ---- keeping it ------------------------------------------------------------------------------

_KEYS = "unnest(CAST(:pieces AS bigint[]), CAST(:hours AS timestamptz[])) AS k(piece_id, hour)"
_DAY_KEYS = "unnest(CAST(:pieces AS bigint[]), CAST(:days AS timestamptz[])) AS k(piece_id, day)"

HOURS_FROM_STATS = """
SELECT st.piece_id, st.hour, sum(st.n), min(st.min_mu), bool_or(st.treated), max(st.last_t),
       (array_agg(st.last_mu ORDER BY st.last_t DESC, st.run_id DESC))[1],
       (array_agg(st.truck_id ORDER BY st.last_t DESC, st.run_id DESC))[1]
FROM road_piece_stats st {join}
GROUP BY st.piece_id, st.hour
"""
DAYS_FROM_HOURS = """
SELECT h.piece_id, date_trunc('day', h.hour, 'UTC') AS day, sum(h.n), min(h.min_mu),
       bool_or(h.treated), max(h.last_t)
FROM road_piece_hours h {join}
GROUP BY 1, 2
"""
LATEST_FROM_HOURS = """
SELECT DISTINCT ON (h.piece_id) h.piece_id, h.last_t, h.last_mu, h.last_truck_id
FROM road_piece_hours h {where}
ORDER BY h.piece_id, h.last_t DESC
"""
_INSERT_HOURS = (
    "INSERT INTO road_piece_hours (piece_id, hour, n, min_mu, treated, last_t, last_mu, "
    "last_truck_id) "
)
_INSERT_DAYS = "INSERT INTO road_piece_days (piece_id, day, n, min_mu, treated, last_t) "
_INSERT_LATEST = "INSERT INTO road_piece_latest (piece_id, last_t, last_mu, last_truck_id) "
SINCE_FROM_DAYS = f"""
SELECT piece_id, day, n, min_mu, treated, last_t FROM (
    SELECT k.piece_id, g.day,
           sum(d.n) OVER w AS n, min(d.min_mu) OVER w AS min_mu,
           bool_or(d.treated) OVER w AS treated, max(d.last_t) OVER w AS last_t
    FROM {{pieces}} AS k(piece_id)
    CROSS JOIN (
        SELECT g AT TIME ZONE 'UTC' AS day FROM generate_series(
            {_RETAINED_SINCE} AT TIME ZONE 'UTC',
            (SELECT max(day) FROM road_piece_days) AT TIME ZONE 'UTC',
            interval '1 day') AS g
    ) g
    LEFT JOIN road_piece_days d ON d.piece_id = k.piece_id AND d.day = g.day
    WINDOW w AS (PARTITION BY k.piece_id ORDER BY g.day DESC ROWS UNBOUNDED PRECEDING)
) s WHERE n IS NOT NULL
ORDER BY day, piece_id
"""
"""per piece of ``{pieces}`` and retained day: the aggregate of its days from then on
(days in UTC: generated as timestamps without a zone, whatever the session's zone); in
(day, piece) order, so the rows a live window reads (one day's) are inserted side by side
instead of one per heap page"""
_INSERT_SINCE = "INSERT INTO road_piece_since (piece_id, day, n, min_mu, treated, last_t) "
_PRUNE_SINCE = f"DELETE FROM road_piece_since WHERE day < {_RETAINED_SINCE}"


def update(session: Session, keys: Iterable[tuple[int, datetime]]) -> None:
    """Recompute the hours, days and latest of the (piece id, UTC hour) pairs whose
    ``road_piece_stats`` changed (in the caller's transaction)."""
    pairs = sorted(set(keys))
    if not pairs:
        return
    session.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _LOCK_KEY})
    hours = {"pieces": [p for p, _ in pairs], "hours": [h for _, h in pairs]}
    session.execute(
        text(
            f"DELETE FROM road_piece_hours h USING {_KEYS} "
            "WHERE h.piece_id = k.piece_id AND h.hour = k.hour"
        ),
        hours,
    )
    session.execute(
        text(
            _INSERT_HOURS
            + HOURS_FROM_STATS.format(
                join=f"JOIN {_KEYS} ON st.piece_id = k.piece_id AND st.hour = k.hour"
            )
        ),
        hours,
    )
    day_pairs = sorted({(p, floor_utc(h, DAY)) for p, h in pairs})
    days = {"pieces": [p for p, _ in day_pairs], "days": [d for _, d in day_pairs]}
    session.execute(
        text(
            f"DELETE FROM road_piece_days d USING {_DAY_KEYS} "
            "WHERE d.piece_id = k.piece_id AND d.day = k.day"
        ),
        days,
    )
    session.execute(
        text(
            _INSERT_DAYS
            + DAYS_FROM_HOURS.format(
                join=f"JOIN {_DAY_KEYS} ON h.piece_id = k.piece_id "
                "AND h.hour >= k.day AND h.hour < k.day + interval '1 day'"
            )
        ),
        days,
    )
    pieces = {"p": sorted({p for p, _ in pairs})}
    session.execute(text("DELETE FROM road_piece_latest WHERE piece_id = ANY(:p)"), pieces)
    session.execute(
        text(_INSERT_LATEST + LATEST_FROM_HOURS.format(where="WHERE h.piece_id = ANY(:p)")),
        pieces,
    )
    session.execute(text(_PRUNE_SINCE))
    session.execute(text("DELETE FROM road_piece_since WHERE piece_id = ANY(:p)"), pieces)
    session.execute(
        text(_INSERT_SINCE + SINCE_FROM_DAYS.format(pieces="unnest(CAST(:p AS bigint[]))")),
        pieces,
    )


def rebuild(session: Session) -> None:
    """Recompute the whole current state from ``road_piece_stats`` (in the caller's
    transaction): after a bulk change that bypassed the refresh."""
    session.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _LOCK_KEY})
    for table in STATE_TABLES:
        session.execute(text(f"DELETE FROM {table}"))
    session.execute(text(_INSERT_HOURS + HOURS_FROM_STATS.format(join="")))
    session.execute(text(_INSERT_DAYS + DAYS_FROM_HOURS.format(join="")))
    session.execute(text(_INSERT_LATEST + LATEST_FROM_HOURS.format(where="")))
    session.execute(text(_INSERT_SINCE + SINCE_FROM_DAYS.format(pieces=SINCE_PIECES)))


SINCE_PIECES = f"(SELECT DISTINCT piece_id FROM road_piece_days WHERE day >= {_RETAINED_SINCE})"
"""the pieces with a retained day: what a rebuild of ``road_piece_since`` covers"""
STATE_TABLES = ("road_piece_since", "road_piece_latest", "road_piece_days", "road_piece_hours")


# ---- generalised lines -----------------------------------------------------------------------

LINES_FROM_PIECES = f"""
INSERT INTO road_line_shapes (zoom, route_id, grp, geom)
SELECT z, p.route_id, p.seq / (1 << ({FULL_ZOOM} - z)),
       ST_Simplify(ST_Transform(ST_MakeLine(p.geom ORDER BY p.seq), 3857),
                   40075016.68557849 / (2 ^ z) / 4096 / 4, true)
FROM road_pieces p, generate_series(0, {GENERALISED_ZOOMS - 1}) AS z
{{where}}
GROUP BY 1, 2, 3
"""
"""each route's pieces joined in ``seq`` order per line of :func:`pieces_per_line`, in web
Mercator, simplified to a quarter of the zoom's tile unit (as ``road_piece_shapes``)"""


def rebuild_lines(session: Session, route_id: int) -> None:
    """Rebuild a route's generalised lines from its pieces (after the pieces changed)."""
    session.execute(text("DELETE FROM road_line_shapes WHERE route_id = :r"), {"r": route_id})
    session.execute(text(LINES_FROM_PIECES.format(where="WHERE p.route_id = :r")), {"r": route_id})
