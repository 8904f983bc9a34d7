"""Migration 0008_publish on a database with routes: they are published as they are, so
the trucks keep getting them after the upgrade."""

from __future__ import annotations

from sqlalchemy import create_engine, inspect, text

from server.migrate import downgrade, upgrade


def test_existing_routes_are_published_as_version_1(empty_database_url: str) -> None:
    upgrade(empty_database_url, "0007_sessions")
    eng = create_engine(empty_database_url)
    try:
        with eng.begin() as conn:
            rid = conn.execute(
                text(
                    "INSERT INTO routes (name, geom) VALUES ('old', "
                    "ST_GeomFromText('LINESTRING Z (-93.2 45 0, -93.2 45.01 0)', 4326)) "
                    "RETURNING id"
                )
            ).scalar_one()
            conn.execute(
                text(
                    "INSERT INTO treatment_segments (route_id, kind, geom, start_m, end_m, "
                    "enabled) VALUES (:r, 'bridge', ST_GeomFromText("
                    "'LINESTRING(-93.2 45.001, -93.2 45.002)', 4326), 111.2, 222.4, false)"
                ),
                {"r": rid},
            )
        upgrade(empty_database_url, "0008_publish")
        with eng.connect() as conn:
            row = conn.execute(
                text("SELECT route_id, version, published_by, content FROM route_publications")
            ).one()
        assert (row.route_id, row.version, row.published_by) == (rid, 1, "upgrade")
        assert row.content["name"] == "old" and len(row.content["coordinates"]) == 2
        (seg,) = row.content["segments"]
        assert (seg["kind"], seg["start_m"], seg["enabled"]) == ("bridge", 111.2, False)
        downgrade(empty_database_url, "0007_sessions")
        tables = set(inspect(eng).get_table_names())
        assert not tables & {"route_publications", "route_package_fetches", "spot_acknowledgements"}
    finally:
        eng.dispose()
