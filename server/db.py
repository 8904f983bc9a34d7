"""The one engine and session factory of the server."""

from __future__ import annotations

from collections.abc import Iterator

import psycopg
from psycopg import sql
from sqlalchemy import Engine, create_engine
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker


def make_engine(url: str, *, pool_size: int = 10) -> Engine:
    """An engine for ``url`` with pre-ping, so a restarted database is survived."""
    return create_engine(url, pool_pre_ping=True, pool_size=pool_size, max_overflow=20)


READ_CONNECT_TIMEOUT_S = 2
"""a standby that does not answer within this is taken as down (reads go to the primary)"""


def make_read_engine(url: str, *, pool_size: int = 10) -> Engine:
    """An engine for a read-only hot standby: pre-ping, and a short connect timeout so a
    standby that is down costs a read at most ``READ_CONNECT_TIMEOUT_S`` before the
    fallback to the primary."""
    return create_engine(
        url,
        pool_pre_ping=True,
        pool_size=pool_size,
        max_overflow=20,
        connect_args={"connect_timeout": READ_CONNECT_TIMEOUT_S},
    )


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(bind=engine, expire_on_commit=False)


def session_scope(factory: sessionmaker[Session]) -> Iterator[Session]:
    """Yield a session for one request; rolled back on error, always closed."""
    session = factory()
    try:
        yield session
    except Exception:
        session.rollback()
        raise
    finally:
        session.close()


def driver_connection(session: Session) -> psycopg.Connection:
    """The psycopg connection under ``session`` (same transaction): for hot paths where
    SQLAlchemy's statement building and execution would cost more than the query
    (the truck-token check and the upload, docs/server.md "Upload benchmark")."""
    raw = session.connection().connection.driver_connection
    assert isinstance(raw, psycopg.Connection)
    return raw


def libpq_conninfo(url: str) -> str:
    """The libpq connection string of a SQLAlchemy URL (for raw psycopg use, e.g. COPY)."""
    u = make_url(url)
    parts = {
        "host": u.query.get("host") or u.host,
        "port": u.port,
        "user": u.username,
        "password": u.password,
        "dbname": u.database,
    }
    return " ".join(f"{k}={v}" for k, v in parts.items() if v)


def create_database(admin_url: str, dbname: str, template: str | None = None) -> None:
    """Create database ``dbname`` on the server of ``admin_url`` unless it exists."""
    with psycopg.connect(libpq_conninfo(admin_url), autocommit=True) as conn:
        exists = conn.execute("SELECT 1 FROM pg_database WHERE datname = %s", (dbname,)).fetchone()
        if exists:
            return
        stmt = sql.SQL("CREATE DATABASE {}").format(sql.Identifier(dbname))
        if template:
            stmt = sql.SQL("CREATE DATABASE {} TEMPLATE {}").format(
                sql.Identifier(dbname), sql.Identifier(template)
            )
        conn.execute(stmt)


def drop_database(admin_url: str, dbname: str) -> None:
    with psycopg.connect(libpq_conninfo(admin_url), autocommit=True) as conn:
        conn.execute(
            sql.SQL("DROP DATABASE IF EXISTS {} WITH (FORCE)").format(sql.Identifier(dbname))
        )
