"""Monthly partitions: made on demand, invisible to autogenerate, dropped per month."""

from __future__ import annotations

from datetime import UTC, datetime

from alembic import command
from sqlalchemy import Engine, text

from server.migrate import alembic_config
from server.services import observation_cells, partitions


def test_months_between_crosses_years() -> None:
    first = datetime(2026, 11, 30, tzinfo=UTC)
    last = datetime(2027, 2, 1, tzinfo=UTC)
    assert partitions.months_between(first, last) == [(2026, 11), (2026, 12), (2027, 1), (2027, 2)]


def test_partitions_are_created_once_ignored_by_autogenerate_and_dropped(
    engine: Engine, database_url: str
) -> None:
    assert partitions.create_months(engine, [(2026, 1), (2026, 2)]) == [
        "observations_2026_01",
        "observations_2026_02",
    ]
    assert partitions.create_months(engine, [(2026, 2)]) == []
    command.check(alembic_config(database_url))  # raises when models and database differ
    with engine.begin() as conn:
        conn.execute(
            text(
                "INSERT INTO trucks (name, applicator_kind, wheel_to_applicator_m, token_sha256) "
                "VALUES ('p', 'conventional', 3, 'x');"
                "INSERT INTO runs (truck_id, client_run_id) VALUES (1, 'r');"
                "INSERT INTO observations (run_id, t, received_at, geom, mu) VALUES "
                "(1, '2026-01-15Z', now(), 'SRID=4326;POINT(-93 45)', 0.3),"
                "(1, '2026-02-15Z', now(), 'SRID=4326;POINT(-93 45)', 0.4)"
            )
        )
        idx = conn.execute(
            text("SELECT count(*) FROM pg_indexes WHERE tablename = 'observations_2026_01'")
        ).scalar()
    assert idx == 3  # primary key, GiST on geom, BRIN on t: inherited from the parent
    with engine.begin() as conn:  # the observation grid's roll-up of both months
        observation_cells.update_run(conn, 1)
    assert partitions.drop_month(engine, 2026, 1) is True
    assert partitions.drop_month(engine, 2026, 1) is False
    with engine.connect() as conn:
        assert partitions.list_months(conn) == ["observations_2026_02"]
        assert conn.execute(text("SELECT mu FROM observations")).scalars().all() == [
            conn.execute(text("SELECT 0.4::real")).scalar()
        ]
        # the dropped month's cells went with it (one per zoom below the raw zoom is left)
        for table, col in (("observation_cell_hours", "hour"), ("observation_cell_days", "day")):
            months = conn.execute(
                text(f"SELECT DISTINCT date_trunc('month', {col}, 'UTC') FROM {table}")
            ).scalars()
            assert [m.month for m in months] == [2], table
        cells = conn.execute(text("SELECT count(*) FROM observation_cell_days")).scalar()
        assert cells == observation_cells.RAW_ZOOM
