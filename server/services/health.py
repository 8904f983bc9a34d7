"""Database health and the version report."""

from __future__ import annotations

import logging

from sqlalchemy import text
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session

log = logging.getLogger(__name__)


def database_ok(session: Session) -> bool:
    """Whether the database answers a trivial query (the failure is logged, not shown)."""
    try:
        session.execute(text("SELECT 1"))
    except SQLAlchemyError:
        log.warning("health check: the database does not answer", exc_info=True)
        session.rollback()
        return False
    return True


def database_versions(session: Session) -> dict[str, str | None]:
    """PostgreSQL and PostGIS versions and the applied Alembic revision."""
    database = session.execute(text("SHOW server_version")).scalar_one()
    postgis = session.execute(text("SELECT postgis_lib_version()")).scalar_one()
    migration = session.execute(text("SELECT version_num FROM alembic_version")).scalar()
    return {"database": str(database), "postgis": str(postgis), "migration": migration}
