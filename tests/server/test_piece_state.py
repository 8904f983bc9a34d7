"""The map's current state (per piece and hour, day, latest) answers what the history did.

The reference is the map's query before the current state existed, which aggregated
``road_piece_stats`` (per piece, run and hour) for every read; it is kept here verbatim.
Runs are uploaded over ten days, by three trucks, two of them in the same hour, and the
pieces map and its tiles are compared for windows of hours, days, weeks, windows ending in
the past and windows with edges in the middle of hours and days.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import text
from sqlalchemy.orm import Session

from server.models import Role
from server.services import friction_map, map_refresh, piece_state, tiles
from server.services.friction_map import Window
from tests.server.fleet import Accounts
from tests.server.map_seed import (
    ORIGIN,
    RunPlan,
    create_route,
    lonlat_at,
    table_rows,
    upload_run,
)
from tests.server.mvt import decode
from tests.server.test_tiles import tile_of

NOW = datetime.now(UTC).replace(minute=0, second=0, microsecond=0) - timedelta(minutes=10)
"""50 minutes past an hour, in the past: the runs 1 h and 1.3 h before it share an hour"""

_LEGACY_AGG = """
agg AS (
    SELECT st.piece_id,
           min(st.min_mu) AS min_mu,
           sum(st.n) AS n,
           bool_or(st.treated) AS treated,
           (array_agg(st.last_mu ORDER BY st.last_t DESC))[1] AS latest_mu,
           max(st.last_t) AS last_t,
           (array_agg(st.truck_id ORDER BY st.last_t DESC))[1] AS truck_id
    FROM road_piece_stats st JOIN pcs ON pcs.id = st.piece_id
    WHERE st.hour >= date_trunc('hour', CAST(:since AS timestamptz), 'UTC')
      AND st.hour < :until
    GROUP BY st.piece_id
)"""
_LEGACY_PIECES = f"""
WITH pcs AS (
    SELECT p.id, p.route_id, p.seq, p.feature_head FROM road_pieces p
    WHERE (CAST(:w AS float8) IS NULL OR p.geom && ST_MakeEnvelope(:w, :s, :e, :n, 4326))
      AND (CAST(:route AS int) IS NULL OR p.route_id = :route)
), {_LEGACY_AGG}
SELECT '[' || coalesce(string_agg(
    pcs.feature_head || CASE WHEN agg.piece_id IS NULL THEN CAST(:unobserved AS text) ELSE concat(
        ',"latest_mu":', agg.latest_mu, ',"min_mu":', agg.min_mu,
        ',"observations":', agg.n,
        ',"last_observed_at":', to_json(agg.last_t),
        ',"last_truck_id":', agg.truck_id,
        ',"last_truck":', to_json(t.name),
        ',"treated":', CASE WHEN agg.treated THEN 'true' ELSE 'false' END, '}}}}')
    END, ',' ORDER BY pcs.route_id, pcs.seq), '') || ']'
FROM pcs LEFT JOIN agg ON agg.piece_id = pcs.id LEFT JOIN trucks t ON t.id = agg.truck_id
WHERE (NOT :observed_only OR agg.piece_id IS NOT NULL)
"""
_LEGACY_TILE = f"""
WITH env AS (SELECT ST_TileEnvelope(:z, :x, :y) AS e3857,
                    ST_Transform(ST_TileEnvelope(:z, :x, :y), 4326) AS e4326),
pcs AS (SELECT p.id, p.route_id, p.geom FROM road_pieces p, env WHERE p.geom && env.e4326),
{_LEGACY_AGG},
mvt AS (
    SELECT ST_AsMVTGeom(ST_Transform(pcs.geom, 3857), env.e3857, 4096, 64, true) AS geom,
           pcs.id AS piece_id, pcs.route_id, agg.latest_mu, agg.min_mu,
           extract(epoch FROM agg.last_t)::bigint AS last_observed_at,
           agg.truck_id AS last_truck_id, coalesce(agg.treated, false) AS treated
    FROM pcs LEFT JOIN agg ON agg.piece_id = pcs.id, env
)
SELECT ST_AsMVT(mvt, 'pieces', 4096, 'geom') FROM mvt
"""

RUNS = [  # (hours before NOW, truck, ice (from, to, mu), seed)
    (1.0, "plow-1", (100.0, 180.0, 0.2), 1),
    (1.3, "plow-2", (150.0, 260.0, 0.15), 2),  # the same UTC hour as the run above
    (3.0, "plow-3", (400.0, 450.0, 0.3), 3),
    (26.0, "plow-1", (0.0, 90.0, 0.25), 4),
    (49.5, "plow-2", (200.0, 300.0, 0.1), 5),
    (100.0, "plow-3", (50.0, 120.0, 0.35), 6),
    (230.0, "plow-1", (300.0, 500.0, 0.05), 7),
]


@pytest.fixture()
def history(client: TestClient, accounts: Accounts) -> dict:
    route = create_route(client, accounts)
    for hours, truck, ice, seed in RUNS:
        plan = RunPlan(
            NOW - timedelta(hours=hours),
            [ice],
            on_off_m=[(ice[0] + 10, ice[1] + 40)],
            seed=seed,
            length_m=600.0,
        )
        upload_run(client, accounts.headers(Role.TRUCK, truck), plan, f"run-{seed}")
    # the map refreshes on read; read once so everything is aggregated
    r = client.get("/api/v1/maps/pieces", headers=accounts.headers(Role.SUPERVISOR))
    assert r.status_code == 200
    return route


def _windows() -> list[Window]:
    m = timedelta(minutes=1)
    h = timedelta(hours=1)
    return [
        Window(NOW - 24 * h, NOW),
        Window(NOW - 2 * h, NOW),  # hours only
        Window(NOW - 7 * 24 * h, NOW),
        Window(NOW - 30 * 24 * h, NOW),
        Window(NOW - 60 * h, NOW - 20 * h),  # ends in the past: the latest is not the state's
        Window(NOW - 1.2 * h, NOW - 1.1 * h),  # inside one hour
        Window(NOW - 5 * 24 * h - 7 * m, NOW - 25 * h - 13 * m),  # edges mid-hour, mid-day
        Window(NOW - 240 * h, NOW - 48 * h),
    ]


def _legacy(session: Session, window: Window, **kw: object) -> list[dict]:
    params = {
        "w": None,
        "s": None,
        "e": None,
        "n": None,
        "route": None,
        "observed_only": False,
        **kw,
        "since": window.since,
        "until": window.until,
        "unobserved": friction_map._UNOBSERVED,
    }
    return json.loads(session.execute(text(_LEGACY_PIECES), params).scalar_one())


def test_the_pieces_map_equals_the_history_query_for_every_window(
    session: Session, history: dict
) -> None:
    observed = 0
    live = [piece_state.buckets_for(session, w.since, w.until).s0 is not None for w in _windows()]
    # the live windows with a day boundary read road_piece_since, the others the buckets
    assert live == [True, NOW.hour < 2, True, True, False, False, False, False]
    for window in _windows():
        new = json.loads(friction_map.pieces_features_json(session, window, None))
        old = _legacy(session, window)
        assert new == old, window
        observed += sum(f["properties"]["observations"] > 0 for f in new)
    assert observed > 50  # the windows do hold data
    # a bbox over the first 300 m, only observed pieces, one route
    lon, lat = lonlat_at(np.array([0.0, 300.0]))
    bbox = (float(lon[0]) - 0.001, float(lat[0]) - 0.0001, float(lon[1]) + 0.001, float(lat[1]))
    for window in _windows()[:3]:
        new = json.loads(
            friction_map.pieces_features_json(
                session, window, bbox, route_id=history["id"], observed_only=True
            )
        )
        old = _legacy(
            session,
            window,
            **dict(zip("wsen", bbox, strict=True)),
            route=history["id"],
            observed_only=True,
        )
        assert new == old and 0 < len(new) < 20


def _legacy_tile(session: Session, z: int, x: int, y: int, window: Window) -> list[dict]:
    mvt = session.execute(
        text(_LEGACY_TILE), {"z": z, "x": x, "y": y, "since": window.since, "until": window.until}
    ).scalar_one()
    return decode(mvt or b"").get("pieces", [])


def test_tiles_equal_the_history_query(session: Session, history: dict) -> None:
    for z in (12, 13, 16):
        x, y = tile_of(*ORIGIN, z)
        for window in _windows():
            new = decode(tiles.tile(session, z, x, y, window, ("pieces",)))
            old = _legacy_tile(session, z, x, y, window)
            key = lambda f: f["piece_id"]  # noqa: E731
            assert sorted(new.get("pieces", []), key=key) == sorted(old, key=key), (z, window)
        # the pre-simplified lines land within one tile unit of the full ones
        far = session.execute(
            text(
                "SELECT max(ST_HausdorffDistance("
                "  ST_AsMVTGeom(ST_Transform(p.geom, 3857), ST_TileEnvelope(:z, :x, :y)),"
                "  ST_AsMVTGeom(sh.geom, ST_TileEnvelope(:z, :x, :y)))) "
                "FROM road_pieces p JOIN road_piece_shapes sh ON sh.piece_id = p.id "
                "AND sh.zoom = :sz"
            ),
            {"z": z, "x": x, "y": y, "sz": piece_state.shape_zoom(z)},
        ).scalar_one()
        assert far is not None and far <= 1.0, z


def _worst(pieces: list[dict]) -> dict:
    """What a generalised line shows: the worst of its pieces (the history's answer)."""
    seen = [f for f in pieces if "latest_mu" in f]
    worst = min(seen, key=lambda f: (f["latest_mu"], -f["last_observed_at"]), default={})
    return {
        "piece_id": min(f["piece_id"] for f in pieces),
        "route_id": pieces[0]["route_id"],
        "pieces": len(pieces),
        "treated": bool(seen) and all(f["treated"] for f in seen),
        **({"min_mu": min(f["min_mu"] for f in seen)} if seen else {}),
        **{k: worst[k] for k in ("latest_mu", "last_observed_at", "last_truck_id") if worst},
    }


def _far_tile_equals_the_history(session: Session, z: int, window: Window) -> list[dict]:
    """Assert the far tile over the route shows, per generalised line, the worst of its
    pieces by the history query; return its lines."""
    seq = dict(session.execute(text("SELECT id, seq FROM road_pieces")).tuples().all())
    per_line = piece_state.pieces_per_line(z)
    x, y = tile_of(*ORIGIN, z)
    lines = decode(tiles.tile(session, z, x, y, window, ("pieces",)))["pieces"]
    groups: dict[int, list[dict]] = {}
    for f in _legacy_tile(session, z, x, y, window):  # the whole route is in the tile
        groups.setdefault(seq[f["piece_id"]] // per_line, []).append(f)
    expected = sorted((_worst(g) for g in groups.values()), key=lambda f: f["piece_id"])
    got = sorted(
        ({k: v for k, v in f.items() if k != "_type"} for f in lines), key=lambda f: f["piece_id"]
    )
    assert got == expected, (z, window)
    return lines


def test_far_tiles_draw_generalised_lines_with_the_worst_of_their_pieces(
    session: Session, history: dict
) -> None:
    seq = dict(session.execute(text("SELECT id, seq FROM road_pieces")).tuples().all())
    for z in (10, 11):
        per_line = piece_state.pieces_per_line(z)
        x, y = tile_of(*ORIGIN, z)
        for window in _windows():
            lines = _far_tile_equals_the_history(session, z, window)
            assert len(lines) == -(-20 // per_line)  # 20 pieces: 3 lines at z10, 5 at z11
        # the generalised lines land within one tile unit of the pieces' full lines
        far = session.execute(
            text(
                "SELECT max(ST_HausdorffDistance("
                "  ST_AsMVTGeom(full_line, ST_TileEnvelope(:z, :x, :y)),"
                "  ST_AsMVTGeom(geom, ST_TileEnvelope(:z, :x, :y)))) FROM ("
                "  SELECT ln.geom,"
                "  ST_Transform(ST_MakeLine(p.geom ORDER BY p.seq), 3857) AS full_line"
                "  FROM road_line_shapes ln JOIN road_pieces p ON p.route_id = ln.route_id"
                "  AND p.seq / :k = ln.grp WHERE ln.zoom = :z"
                "  GROUP BY ln.route_id, ln.grp, ln.geom) g"
            ),
            {"z": z, "x": x, "y": y, "k": per_line},
        ).scalar_one()
        assert far is not None and far <= 1.0, z
    # a slippery reading on one piece colours its whole line: the line's worst changes
    piece = session.execute(text("SELECT id FROM road_pieces WHERE seq = 5")).scalar_one()
    window = _windows()[0]
    x, y = tile_of(*ORIGIN, 10)
    before = {f["piece_id"]: f for f in decode(tiles.tile(session, 10, x, y, window))["pieces"]}
    session.execute(
        text("UPDATE road_piece_latest SET last_mu = 0.01 WHERE piece_id = :p"), {"p": piece}
    )
    after = {f["piece_id"]: f for f in decode(tiles.tile(session, 10, x, y, window))["pieces"]}
    first_of_line = min(pid for pid, s_ in seq.items() if s_ // 8 == 5 // 8)
    assert (
        before[first_of_line]["latest_mu"]
        > 0.01
        == pytest.approx(after[first_of_line]["latest_mu"])
    )
    assert all(after[k] == before[k] for k in before if k != first_of_line)
    session.rollback()


def _state(session: Session) -> dict[str, list[tuple]]:
    return table_rows(session, piece_state.STATE_TABLES)


def test_refreshing_runs_keeps_the_state_equal_to_a_rebuild(
    client: TestClient, accounts: Accounts, session: Session, history: dict
) -> None:
    # a late batch on an old run, a run re-refreshed, and a route edit that rebuilds pieces
    upload_run(
        client,
        accounts.headers(Role.TRUCK, "plow-2"),
        RunPlan(NOW - timedelta(hours=49.4), [(10.0, 40.0, 0.01)], seed=11, length_m=200.0),
        "run-5",
    )
    map_refresh.queue_all_runs(session)
    session.commit()
    map_refresh.refresh_pending(session, 0.4)
    kept = _state(session)
    assert kept["road_piece_hours"] and kept["road_piece_days"] and kept["road_piece_latest"]
    piece_state.rebuild(session)
    assert _state(session) == kept
    session.rollback()
    # a piece-hour whose only run is gone leaves the state with it
    run_id = session.execute(text("SELECT id FROM runs ORDER BY started_at LIMIT 1")).scalar_one()
    before = len(kept["road_piece_hours"])
    session.execute(text("DELETE FROM observations WHERE run_id = :r"), {"r": run_id})
    map_refresh.refresh_run(session, run_id, 0.4)
    after = _state(session)
    piece_state.rebuild(session)
    assert _state(session) == after and len(after["road_piece_hours"]) < before
    session.rollback()


def test_a_route_edit_rebuilds_the_shapes(
    client: TestClient, accounts: Accounts, session: Session, history: dict
) -> None:
    count = "SELECT count(*) FROM road_piece_shapes sh JOIN road_pieces p ON p.id = sh.piece_id"
    assert session.execute(text(count)).scalar_one() == 20 * (piece_state.FULL_ZOOM + 1)

    def lines() -> int:  # generalised lines of the route, every far zoom together
        return int(session.execute(text("SELECT count(*) FROM road_line_shapes")).scalar_one())

    per_zoom = [piece_state.pieces_per_line(z) for z in range(12)]
    assert lines() == sum(-(-20 // k) for k in per_zoom)  # 20 pieces: 19 lines
    lon, lat = lonlat_at(np.array([0.0, 500.0]))
    r = client.patch(
        f"/api/v1/routes/{history['id']}",
        json={
            "geometry": {
                "type": "LineString",
                "coordinates": [[float(lon[0]), float(lat[0])], [float(lon[1]), float(lat[1])]],
            }
        },
        headers=accounts.headers(Role.OPERATOR),
    )
    assert r.status_code == 200, r.text
    session.rollback()
    assert session.execute(text(count)).scalar_one() == 10 * (piece_state.FULL_ZOOM + 1)
    assert session.execute(text("SELECT count(*) FROM road_piece_shapes")).scalar_one() == 10 * (
        piece_state.FULL_ZOOM + 1
    )
    assert lines() == sum(-(-10 // k) for k in per_zoom)  # 10 pieces now: 15 lines


def test_answers_after_a_route_edit_equal_the_history_query(
    client: TestClient, accounts: Accounts, session: Session, history: dict
) -> None:
    # the route bends east after 300 m: its last pieces are new, some unobserved, the first
    # ones keep runs of several days; the edit re-queues the runs near the route
    lon, lat = lonlat_at(np.array([0.0, 300.0, 500.0]), np.array([0.0, 0.0, 200.0]))
    r = client.patch(
        f"/api/v1/routes/{history['id']}",
        json={
            "geometry": {
                "type": "LineString",
                "coordinates": [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)],
            }
        },
        headers=accounts.headers(Role.OPERATOR),
    )
    assert r.status_code == 200, r.text
    assert client.get("/api/v1/maps/pieces", headers=accounts.headers(Role.SUPERVISOR)).is_success
    session.rollback()
    seen = unseen = 0
    for window in _windows():
        new = json.loads(friction_map.pieces_features_json(session, window, None))
        assert new == _legacy(session, window), window
        seen += sum(f["properties"]["observations"] > 0 for f in new)
        unseen += sum(f["properties"]["observations"] == 0 for f in new)
        x, y = tile_of(*ORIGIN, 12)
        got = decode(tiles.tile(session, 12, x, y, window, ("pieces",)))["pieces"]
        key = lambda f: f["piece_id"]  # noqa: E731
        assert sorted(got, key=key) == sorted(_legacy_tile(session, 12, x, y, window), key=key)
        lines = _far_tile_equals_the_history(session, 10, window)
        assert len(lines) == -(-len(new) // piece_state.pieces_per_line(10)), window
    assert seen > 20 and unseen > 20


def test_a_live_window_reads_one_day_of_since_rows_written_side_by_side(
    session: Session, history: dict
) -> None:
    """The refresh writes a piece's ``road_piece_since`` rows in (day, piece) order, so the
    rows of one day (what a live window reads) lie together in the table."""
    run_id = session.execute(text("SELECT id FROM runs ORDER BY started_at DESC LIMIT 1")).scalar()
    map_refresh.refresh_run(session, run_id, 0.4)
    rows = session.execute(
        text(
            "SELECT day, piece_id FROM road_piece_since "
            "WHERE xmin::text = txid_current()::text ORDER BY ctid"
        )
    ).all()
    assert len({d for d, _ in rows}) > 5 and len({p for _, p in rows}) > 5
    assert rows == sorted(rows)
    session.rollback()


def test_window_buckets_cover_the_hours_once() -> None:
    t = datetime(2026, 12, 14, 22, 40, tzinfo=UTC)
    b = piece_state.window_buckets(t, t + timedelta(days=3, hours=2))
    assert (b.h0, b.h1) == (t.replace(minute=0), datetime(2026, 12, 15, tzinfo=UTC))
    assert (b.d0, b.d1) == (datetime(2026, 12, 15, tzinfo=UTC), datetime(2026, 12, 18, tzinfo=UTC))
    assert (b.h2, b.h3) == (
        datetime(2026, 12, 18, tzinfo=UTC),
        datetime(2026, 12, 18, 1, tzinfo=UTC),
    )
    short = piece_state.window_buckets(t, t + timedelta(hours=5))
    assert (short.h0, short.h1) == (t.replace(minute=0), datetime(2026, 12, 15, 4, tzinfo=UTC))
    assert short.h2 == short.h3 and short.d0 == short.d1
