"""The observation grid's roll-up: what a tile's ``observations`` layer reads below
``RAW_ZOOM`` instead of the raw observations.

A grid tile of zoom z has one point per cell of 1/``CELLS_PER_TILE`` of the tile: the
observations in the tile snapped to the nearest grid node (``ST_SnapToGrid`` from the
tile's corner), with the cell's ``min_mu``, mean ``mu`` and ``count``. The nodes of one
zoom form one world-wide grid, but a node on a tile's edge gathers only the observations
inside that tile, so a cell is keyed by its tile (``tile = x · 2^z + y``) and its node in
the tile (``cell = kx · 257 + ky``, kx and ky in 0..256 from the tile's west and south
edges). A cell of zoom z is a union of "half cells" of zoom z + 1 (floor cells of half
its size: the grid nodes sit on their corners), and those nest from zoom to zoom, so every
zoom's key is computed from one integer half-cell index at the finest zoom.

Kept per run and UTC hour (``observation_cell_hours``, so refreshing a run replaces what it
gave: a late batch, a re-upload, deleted observations) and per UTC day over all runs
(``observation_cell_days``, recomputed for the cells a refreshed run had or has), in the
map refresh (``map_refresh.refresh_run``). A window reads its whole UTC days from the days
and the hours around them from the hours (``piece_state.window_buckets``): like the
pieces, the grid is kept per hour, so a window is widened to whole hours (from the hour
``since`` falls in to the end of the one ``until`` falls in). For a window of whole hours
the answer is what gridding the raw observations gives (``tests/server/test_observation_cells.py``
keeps that query as the reference).
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import datetime
from typing import Any

from sqlalchemy import Connection, text
from sqlalchemy.orm import Session

RAW_ZOOM = 15
"""tiles from this zoom on carry the observations themselves; below it, the grid"""
CELLS_PER_TILE = 256
"""grid cells along a tile's edge (16 × 16 pixels of a 4096-unit tile)"""
WORLD_M = 2 * 20037508.342789244
"""web Mercator's world width, m"""
_FINEST = RAW_ZOOM - 1
_HALF_CELL_M = WORLD_M / (1 << _FINEST) / (2 * CELLS_PER_TILE)
_LOCK_KEY = 0x464D_0017
"""the current state's advisory lock (``piece_state``): a cell-day is recomputed from one
snapshot holding every run's hours"""

_HALF_CELLS = f"""
SELECT o.run_id, date_trunc('hour', o.t, 'UTC') AS hour,
       floor((ST_X(o.p) + {WORLD_M / 2!r}) / {_HALF_CELL_M!r})::int AS ux,
       floor((ST_Y(o.p) + {WORLD_M / 2!r}) / {_HALF_CELL_M!r})::int AS uy,
       count(*) AS n, sum(o.mu::float8) AS mu_sum, min(o.mu) AS min_mu
FROM (
    SELECT run_id, t, mu, ST_Transform(geom, 3857) AS p FROM observations
    WHERE {{where}} AND ST_Y(geom) BETWEEN -85.0511 AND 85.0511
      AND ST_X(geom) >= -180 AND ST_X(geom) < 180
) o
GROUP BY 1, 2, 3, 4"""
"""per run and hour, the observations per half cell of the finest grid zoom (web Mercator
from the world's south-west corner); beyond web Mercator's ±85.05° there are no tiles.
The bounds are tested on lon/lat, so each point is transformed once."""


def _hours_sql() -> str:
    """Each zoom's cells from its half cells, the half cells of zoom z from those of z + 1
    (two by two: they nest), so a coarser zoom groups fewer rows. In a zoom's half cells,
    ``ax >> 9`` is the tile (512 half cells along its edge, tile rows counted from the
    south) and ``((ax & 511) + 1) >> 1`` the node (half cells ``2k − 1`` and ``2k`` round
    to node k)."""
    half = [f"f{_FINEST} AS MATERIALIZED ({_HALF_CELLS})"]
    for z in range(_FINEST - 1, -1, -1):
        half.append(
            f"f{z} AS MATERIALIZED (SELECT run_id, hour, ux >> 1 AS ux, uy >> 1 AS uy, "
            f"sum(n) AS n, sum(mu_sum) AS mu_sum, min(min_mu) AS min_mu FROM f{z + 1} "
            "GROUP BY 1, 2, 3, 4)"
        )
    cells = [
        f"SELECT {z}, (ux >> 9) * {1 << z} + ({(1 << z) - 1} - (uy >> 9)), hour, "
        "(((ux & 511) + 1) >> 1) * 257 + (((uy & 511) + 1) >> 1), run_id, "
        f"sum(n), sum(mu_sum), min(min_mu) FROM f{z} GROUP BY 2, 3, 4, 5"
        for z in range(_FINEST, -1, -1)
    ]
    return (
        "WITH " + ",\n".join(half) + "\n"
        "INSERT INTO observation_cell_hours (zoom, tile, hour, cell, run_id, n, mu_sum, min_mu)\n"
        + "\nUNION ALL\n".join(cells)
    )


HOURS_FROM_OBSERVATIONS = _hours_sql()

DAYS_FROM_HOURS = """
INSERT INTO observation_cell_days (zoom, tile, day, cell, n, mu_sum, min_mu)
SELECT h.zoom, h.tile, date_trunc('day', h.hour, 'UTC'), h.cell,
       sum(h.n), sum(h.mu_sum), min(h.min_mu)
FROM observation_cell_hours h {where}
GROUP BY 1, 2, 3, 4"""

_TILE_DAYS = (
    "unnest(CAST(:zoom AS smallint[]), CAST(:tile AS int[]), CAST(:day AS timestamptz[])) "
    "AS k(zoom, tile, day)"
)
_DAYS_OF_TILE_DAYS = f"""
INSERT INTO observation_cell_days (zoom, tile, day, cell, n, mu_sum, min_mu)
SELECT k.zoom, k.tile, k.day, h.cell, sum(h.n), sum(h.mu_sum), min(h.min_mu)
FROM {_TILE_DAYS}
CROSS JOIN LATERAL (
    SELECT h.cell, h.n, h.mu_sum, h.min_mu FROM observation_cell_hours h
    WHERE h.zoom = k.zoom AND h.tile = k.tile
      AND h.hour >= k.day AND h.hour < k.day + interval '1 day'
) h
GROUP BY 1, 2, 3, 4"""
"""the days of whole tile-days from their hours, each read by the hours' key prefix (zoom,
tile, hour): a run touches a few dozen tile-days, and a plan per tile-day cannot turn into
a scan of the days or of a tile's whole history per cell"""

TABLES = ("observation_cell_days", "observation_cell_hours")


def _tile_days(rows: Iterable[tuple[int, int, datetime]]) -> dict[str, list[object]]:
    keys = sorted(set(rows))
    return {"zoom": [k[0] for k in keys], "tile": [k[1] for k in keys], "day": [k[2] for k in keys]}


_TILE_DAY = "zoom, tile, date_trunc('day', hour, 'UTC')"
_RUN = "truck_id = (SELECT truck_id FROM runs WHERE id = :r) AND run_id = :r"
"""one run's observations by the primary key's prefix (truck, run)"""


def update_run(session: Session | Connection, run_id: int) -> None:
    """Replace the run's cell-hours with those of its observations now, and recompute the
    days of every tile-day it had or has (in the caller's transaction)."""
    session.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _LOCK_KEY})
    # the zooms' grouping of a run (~100,000 rows) sorts in memory, not on disk
    session.execute(text("SET LOCAL work_mem = '64MB'"))
    rows: list[Any] = list(
        session.execute(
            text(
                "WITH d AS (DELETE FROM observation_cell_hours WHERE run_id = :r "
                f"RETURNING {_TILE_DAY}) SELECT DISTINCT * FROM d"
            ),
            {"r": run_id},
        ).all()
    )
    rows += session.execute(
        text(
            "WITH i AS ("
            + HOURS_FROM_OBSERVATIONS.format(where=_RUN)
            + f" RETURNING {_TILE_DAY}) SELECT DISTINCT * FROM i"
        ),
        {"r": run_id},
    ).all()
    if not rows:
        return
    keys = _tile_days(rows)
    session.execute(
        text(
            f"DELETE FROM observation_cell_days d USING {_TILE_DAYS} "
            "WHERE d.zoom = k.zoom AND d.tile = k.tile AND d.day = k.day"
        ),
        keys,
    )
    session.execute(text(_DAYS_OF_TILE_DAYS), keys)


def rebuild(session: Session) -> None:
    """Recompute the whole roll-up from the observations (in the caller's transaction)."""
    session.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _LOCK_KEY})
    for table in TABLES:
        session.execute(text(f"DELETE FROM {table}"))
    session.execute(text(HOURS_FROM_OBSERVATIONS.format(where="true")))
    session.execute(text(DAYS_FROM_HOURS.format(where="")))


def forget_between(session: Session | Connection, since: object, until: object) -> None:
    """Drop the roll-up of ``[since, until)`` (whole UTC days): its observations are gone
    (a dropped month)."""
    session.execute(
        text("DELETE FROM observation_cell_hours WHERE hour >= :a AND hour < :b"),
        {"a": since, "b": until},
    )
    session.execute(
        text("DELETE FROM observation_cell_days WHERE day >= :a AND day < :b"),
        {"a": since, "b": until},
    )


def tile_key(z: int, x: int, y: int) -> int:
    """The roll-up's ``tile`` of tile z/x/y."""
    return x * (1 << z) + y


CELLS_OF_TILE = """
buckets AS (
    SELECT cell, n, mu_sum, min_mu FROM observation_cell_hours
    WHERE zoom = :z AND tile = :tile
      AND ((hour >= :h0 AND hour < :h1) OR (hour >= :h2 AND hour < :h3))
    UNION ALL
    SELECT cell, n, mu_sum, min_mu FROM observation_cell_days
    WHERE zoom = :z AND tile = :tile AND day >= :d0 AND day < :d1
),
grouped AS (
    SELECT cell, min(min_mu) AS min_mu, (sum(mu_sum) / sum(n))::real AS mu, sum(n) AS count
    FROM buckets GROUP BY cell
),
cells AS (
    SELECT ST_SetSRID(ST_MakePoint((g.cell / 257) * :cell_m + ST_XMin(env.e3857),
                                   (g.cell % 257) * :cell_m + ST_YMin(env.e3857)), 3857) AS g,
           g.min_mu, g.mu, g.count
    FROM grouped g, env
)"""
"""The grid cells of tile ``:z``/``:tile`` for the window's buckets (``piece_state.Buckets``
parameters ``h0``-``h3``, ``d0``, ``d1``), at their nodes in web Mercator (``:cell_m`` the
cell size), from a query's ``env`` (``e3857``: the tile's envelope)."""
