"""The observation grid read from its roll-up answers what gridding the raw observations did.

The reference is the grid's query before the roll-up existed (it snapped every observation
in the tile and window to the grid for each read), kept here verbatim. Runs of scattered
observations around a z12 tile corner (so cells on the edges of tiles of zooms 12-14 are
split between tiles), two of them in one hour, one across an hour boundary, over nine
days, are compared for windows of hours, days and weeks, ending in the past, and with
edges in the middle of hours and days, which the roll-up, kept per hour like the pieces,
widens to whole hours.
"""

from __future__ import annotations

import math
import uuid
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import text
from sqlalchemy.orm import Session

from server.models import Role
from server.services import map_refresh, observation_cells, tiles
from server.services.friction_map import Window
from server.services.piece_state import window_buckets
from tests.server.fleet import Accounts, iso
from tests.server.map_seed import ORIGIN, table_rows
from tests.server.mvt import decode
from tests.server.test_tiles import tile_of

NOW = datetime.now(UTC).replace(minute=0, second=0, microsecond=0) - timedelta(minutes=10)
"""50 minutes past an hour, in the past"""

_LEGACY_GRID = """
WITH env AS (SELECT ST_TileEnvelope(:z, :x, :y) AS e3857,
                    ST_Transform(ST_TileEnvelope(:z, :x, :y), 4326) AS e4326),
cells AS (
    SELECT ST_SnapToGrid(ST_Transform(o.geom, 3857), ST_XMin(env.e3857), ST_YMin(env.e3857),
                         :cell, :cell) AS g,
           min(o.mu) AS min_mu, avg(o.mu)::real AS mu, count(*) AS count
    FROM observations o, env
    WHERE o.geom && env.e4326 AND o.t >= :since AND o.t < :until
      AND {inside}
    GROUP BY 1
),
mvt AS (
    SELECT ST_AsMVTGeom(cells.g, env.e3857, 4096, 0, true) AS geom,
           cells.min_mu, cells.mu, cells.count
    FROM cells, env
)
SELECT ST_AsMVT(mvt, 'observations', 4096, 'geom') FROM mvt
"""
_INSIDE = """
ST_X(ST_Transform(o.geom, 3857)) >= ST_XMin(env.e3857)
AND ST_X(ST_Transform(o.geom, 3857)) < ST_XMax(env.e3857)
AND ST_Y(ST_Transform(o.geom, 3857)) >= ST_YMin(env.e3857)
AND ST_Y(ST_Transform(o.geom, 3857)) < ST_YMax(env.e3857)"""
"""Not in the old query: ``&&`` compares boxes rounded to float4 (~1 m at these
longitudes), so it also counted observations up to ~1 m outside the tile in its edge cells
(in both tiles). The roll-up puts each observation in one tile, west and south edges
included; the reference gets the exact test."""

_WORLD_M = 2 * 20037508.342789244


def _corner(z: int) -> tuple[int, int, float, float]:
    """The z-tile holding ORIGIN, and its north-west corner (lon, lat)."""
    x, y = tile_of(*ORIGIN, z)
    n = 1 << z
    return x, y, x / n * 360 - 180, math.degrees(math.atan(math.sinh(math.pi * (1 - 2 * y / n))))


RUNS = [  # (start before NOW, truck, seed): 600 observations at 1 Hz (10 minutes) each
    (timedelta(hours=1.5), "plow-1", 1),
    (timedelta(hours=1.4), "plow-2", 2),  # the same UTC hour as the run above
    (timedelta(hours=26), "plow-3", 3),  # 50 minutes past: crosses an hour boundary
    (timedelta(days=5, hours=3), "plow-1", 4),
    (timedelta(days=9), "plow-2", 5),
]


def upload_scattered(
    client: TestClient, accounts: Accounts, start: datetime, truck: str, seed: int, run: str
) -> None:
    """600 observations scattered over ~200 m around the z12 corner."""
    rng = np.random.default_rng(seed)
    _, _, lon0, lat0 = _corner(12)
    lon = lon0 + rng.uniform(-0.0015, 0.0015, 600)
    lat = lat0 + rng.uniform(-0.001, 0.001, 600)
    mu = np.round(rng.uniform(0.05, 0.9, 600), 4)
    obs = [
        {
            "t": iso(start + timedelta(seconds=k)),
            "lat": float(lat[k]),
            "lon": float(lon[k]),
            "mu": float(mu[k]),
            "speed_mps": 10.0,
            "heading_deg": 0.0,
            "applicator_on": False,
            "applicator_reason": "none",
        }
        for k in range(600)
    ]
    batch = {"batch_id": str(uuid.uuid4()), "run_id": run, "observations": obs, "events": []}
    r = client.post("/api/v1/uploads", json=batch, headers=accounts.headers(Role.TRUCK, truck))
    assert r.status_code in (200, 201), r.text


@pytest.fixture()
def scattered(client: TestClient, accounts: Accounts, session: Session) -> None:
    for before, truck, seed in RUNS:
        upload_scattered(client, accounts, NOW - before, truck, seed, f"grid-{seed}")
    map_refresh.refresh_pending(session, 0.4)


def _tiles() -> list[tuple[int, int, int]]:
    """The tiles on each side of the corner at zooms 12-14, and the one holding it below."""
    out = []
    for z in (6, 8, 10, 11):
        x, y, _, _ = _corner(z)
        out.append((z, x, y))
    x12, y12, _, _ = _corner(12)
    for z in (12, 13, 14):
        k = 1 << (z - 12)
        out += [(z, x12 * k + dx, y12 * k + dy) for dx in (-1, 0) for dy in (-1, 0)]
    return out


def _windows() -> list[Window]:
    m, h = timedelta(minutes=1), timedelta(hours=1)
    return [
        Window(NOW - 24 * h, NOW),
        Window(NOW - 2 * h, NOW),  # hours only
        Window(NOW - 7 * 24 * h, NOW),
        Window(NOW - 10 * 24 * h, NOW),
        Window(NOW - 60 * h, NOW - 20 * h),  # ends in the past
        Window(NOW - 90 * m, NOW - 85 * m),  # inside one hour
        Window(NOW - 5 * 24 * h - 7 * m, NOW - 25 * h - 13 * m),  # edges mid-hour, mid-day
    ]


def _cells(tile: bytes) -> list[dict]:
    return sorted(decode(tile, geometry=True).get("observations", []), key=lambda c: c["_geom"])


def _legacy(session: Session, z: int, x: int, y: int, since: datetime, until: datetime) -> list:
    params = {"z": z, "x": x, "y": y, "since": since, "until": until}
    mvt = session.execute(
        text(_LEGACY_GRID.format(inside=_INSIDE)),
        {**params, "cell": _WORLD_M / (1 << z) / 4096 * 16},
    ).scalar_one()
    return _cells(bytes(mvt or b""))


def _assert_same(new: list[dict], old: list[dict], what: object) -> None:
    assert [(c["_geom"], c["count"], c["min_mu"]) for c in new] == [
        (c["_geom"], c["count"], c["min_mu"]) for c in old
    ], what
    assert [c["mu"] for c in new] == pytest.approx([c["mu"] for c in old], rel=1e-6), what


def test_the_grid_equals_gridding_the_raw_observations(session: Session, scattered: None) -> None:
    cells = 0
    for z, x, y in _tiles():
        for window in _windows():
            new = _cells(tiles.tile(session, z, x, y, window, ("observations",)))
            b = window_buckets(window.since, window.until)  # widened to whole hours
            _assert_same(new, _legacy(session, z, x, y, b.h0, b.h3), (z, x, y, window))
            cells += len(new)
    assert cells > 1000  # the tiles and windows do hold data
    # a window of whole hours is exactly the raw grid's; edge cells split between tiles
    whole = Window(NOW - timedelta(hours=2), NOW + timedelta(minutes=10))
    x12, y12, _, _ = _corner(12)
    z, x, y = 14, x12 * 4, y12 * 4  # its north-west corner is the z12 tile's
    new = _cells(tiles.tile(session, z, x, y, whole, ("observations",)))
    _assert_same(new, _legacy(session, z, x, y, whole.since, whole.until), whole)
    nodes = [c["_geom"][1:] for c in new]  # the points' zigzag coordinates
    assert any(gx == 0 for gx, _ in nodes) and any(gy == 0 for _, gy in nodes)  # on its edges


def _rollup(session: Session) -> dict[str, list[tuple]]:
    return table_rows(session, observation_cells.TABLES)


def test_refreshing_runs_keeps_the_roll_up_equal_to_a_rebuild(
    client: TestClient, accounts: Accounts, session: Session, scattered: None
) -> None:
    # a late batch on an old run (new hours and cells), then every run refreshed again
    upload_scattered(client, accounts, NOW - timedelta(days=5, hours=1), "plow-1", 9, "grid-4")
    map_refresh.queue_all_runs(session)
    session.commit()
    map_refresh.refresh_pending(session, 0.4)
    kept = _rollup(session)
    assert len(kept["observation_cell_hours"]) > len(kept["observation_cell_days"]) > 100
    observation_cells.rebuild(session)
    assert _rollup(session) == kept
    session.rollback()
    # a run's observations gone: its cells leave the hours and the days
    run_id = session.execute(text("SELECT id FROM runs ORDER BY started_at LIMIT 1")).scalar_one()
    session.execute(text("DELETE FROM observations WHERE run_id = :r"), {"r": run_id})
    map_refresh.refresh_run(session, run_id, 0.4)
    after = _rollup(session)
    assert len(after["observation_cell_days"]) < len(kept["observation_cell_days"])
    observation_cells.rebuild(session)
    assert _rollup(session) == after
    window = Window(NOW - timedelta(days=10), NOW)
    z, x, y = 13, *_corner(13)[:2]
    b = window_buckets(window.since, window.until)
    new = _cells(tiles.tile(session, z, x, y, window, ("observations",)))
    _assert_same(new, _legacy(session, z, x, y, b.h0, b.h3), "after the delete")
    session.rollback()
