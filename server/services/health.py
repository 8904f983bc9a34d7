"""Database and PostGIS version report."""

from __future__ import annotations

from sqlalchemy import text
from sqlalchemy.orm import Session


def database_versions(session: Session) -> dict[str, str | None]:
    """PostgreSQL and PostGIS versions and the applied Alembic revision."""
    database = session.execute(text("SHOW server_version")).scalar_one()
    postgis = session.execute(text("SELECT postgis_lib_version()")).scalar_one()
    migration = session.execute(text("SELECT version_num FROM alembic_version")).scalar()
    return {"database": str(database), "postgis": str(postgis), "migration": migration}
