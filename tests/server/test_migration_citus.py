"""0012_citus on plain PostgreSQL: stored rows get their truck, keys include it, nothing lost."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

from sqlalchemy import create_engine, text

from server.migrate import downgrade, upgrade

MIGRATION = Path(__file__).resolve().parents[2] / "migrations/versions/0012_citus.py"

_SEED = """
INSERT INTO trucks (name, token_sha256, applicator_kind, wheel_to_applicator_m)
VALUES ('a', repeat('a', 64), 'zero_velocity', 3), ('b', repeat('b', 64), 'zero_velocity', 3);
INSERT INTO runs (truck_id, client_run_id) SELECT id, 'r-' || name FROM trucks;
CREATE TABLE observations_2026_01 (LIKE observations INCLUDING DEFAULTS INCLUDING CONSTRAINTS);
ALTER TABLE observations ATTACH PARTITION observations_2026_01
    FOR VALUES FROM ('2026-01-01 00:00:00+00') TO ('2026-02-01 00:00:00+00');
INSERT INTO observations (run_id, t, received_at, geom, mu)
SELECT r.id, '2026-01-05T10:00:00Z'::timestamptz + i * interval '1 s', now(),
       ST_SetSRID(ST_MakePoint(-93.2, 45.0), 4326), 0.5
FROM runs r, generate_series(1, 3) i;
INSERT INTO applicator_events (run_id, t, received_at, event, reason)
SELECT id, '2026-01-05T10:00:00Z', now(), 'applicator_on', 'friction' FROM runs;
"""

_PK = """
SELECT array_agg(a.attname::text ORDER BY k.ord) FROM pg_index i
CROSS JOIN LATERAL unnest(i.indkey) WITH ORDINALITY k(attnum, ord)
JOIN pg_attribute a ON a.attrelid = i.indrelid AND a.attnum = k.attnum
WHERE i.indrelid = CAST(:t AS regclass) AND i.indisprimary
"""

_TRUCK_MATCHES = (
    "SELECT count(*) FILTER (WHERE x.truck_id = r.truck_id), count(*) "
    "FROM {table} x JOIN runs r ON r.id = x.run_id"
)


def _migration() -> ModuleType:
    spec = importlib.util.spec_from_file_location("m0009", MIGRATION)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_rows_get_their_truck_and_keys_include_it(empty_database_url: str) -> None:
    url = empty_database_url
    upgrade(url, "0008_publish")
    eng = create_engine(url)
    try:
        with eng.begin() as conn:
            conn.exec_driver_sql(_SEED)
        upgrade(url, "0012_citus")
        with eng.begin() as conn:
            for table in ("observations", "applicator_events"):
                matched, total = conn.execute(text(_TRUCK_MATCHES.format(table=table))).one()
                assert (matched, total) == ((6, 6) if table == "observations" else (2, 2))
            assert conn.execute(text(_PK), {"t": "observations"}).scalar() == [
                "truck_id", "run_id", "t",
            ]  # fmt: skip
            assert conn.execute(text(_PK), {"t": "applicator_events"}).scalar() == [
                "truck_id", "id",
            ]  # fmt: skip
            # a writer that does not know the column (a seeding tool) still stores rows
            conn.execute(
                text(
                    "INSERT INTO observations (run_id, t, received_at, geom, mu) "
                    "SELECT id, '2026-01-06T00:00:00Z', now(), "
                    "ST_SetSRID(ST_MakePoint(-93.2, 45.0), 4326), 0.4 FROM runs"
                )
            )
            matched, total = conn.execute(text(_TRUCK_MATCHES.format(table="observations"))).one()
            assert (matched, total) == (8, 8)
            blocking = conn.execute(
                text(_migration()._RUN_ONLY_REFERENCES),
                {"distributed": list(_migration().DISTRIBUTED_TABLES)},
            ).scalars()
            named = set(blocking)
            assert "upload_batches" in named and "road_piece_stats" in named
            assert not named & {"observations", "applicator_events", "runs"}
        downgrade(url, "0008_publish")
        with eng.begin() as conn:
            assert conn.execute(text("SELECT count(*) FROM observations")).scalar() == 8
            assert conn.execute(text(_PK), {"t": "observations"}).scalar() == ["run_id", "t"]
    finally:
        eng.dispose()
