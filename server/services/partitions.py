"""Monthly partitions of ``observations``: made on demand, dropped without locking writers.

A partition is created as a plain table and then attached: ``ATTACH PARTITION`` takes
only a SHARE UPDATE EXCLUSIVE lock on the parent, so uploads keep flowing (``CREATE
TABLE ... PARTITION OF`` would take ACCESS EXCLUSIVE). Month bounds are in UTC.
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import UTC, datetime

from sqlalchemy import Connection, Engine, text

from server.models.observations import PARTITION_PREFIX
from server.services import observation_cells

_LOCK_KEY = 0x6F62735F70617274  # advisory lock serialising partition DDL ("obs_part")


def month_of(t: datetime) -> tuple[int, int]:
    u = t.astimezone(UTC)
    return u.year, u.month


def months_touched(times: Iterable[datetime]) -> list[tuple[int, int]]:
    """The (year, month) of each time, once each, oldest first (UTC): only months that
    will hold a row get a partition, not every month between the first and the last."""
    return sorted({month_of(t) for t in times})


def months_between(first: datetime, last: datetime) -> list[tuple[int, int]]:
    """Every (year, month) from ``first``'s month to ``last``'s, inclusive (UTC)."""
    (y, m), end = month_of(first), month_of(last)
    out = []
    while (y, m) <= end:
        out.append((y, m))
        y, m = (y + 1, 1) if m == 12 else (y, m + 1)
    return out


def partition_name(year: int, month: int) -> str:
    return f"{PARTITION_PREFIX}{year:04d}_{month:02d}"


def _bounds(year: int, month: int) -> tuple[str, str]:
    ny, nm = (year + 1, 1) if month == 12 else (year, month + 1)
    return f"{year:04d}-{month:02d}-01 00:00:00+00", f"{ny:04d}-{nm:02d}-01 00:00:00+00"


def missing_months(conn: Connection, months: Iterable[tuple[int, int]]) -> list[tuple[int, int]]:
    names = {m: partition_name(*m) for m in months}
    found = conn.execute(
        text("SELECT relname FROM pg_class WHERE relname = ANY(:names) AND relispartition"),
        {"names": list(names.values())},
    ).scalars()
    have = set(found)
    return [m for m, name in names.items() if name not in have]


def create_months(engine: Engine, months: Iterable[tuple[int, int]]) -> list[str]:
    """Create and attach the partitions of ``months`` that do not exist; return their names."""
    created = []
    with engine.begin() as conn:
        conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _LOCK_KEY})
        for year, month in missing_months(conn, months):
            name = partition_name(year, month)
            lo, hi = _bounds(year, month)
            conn.execute(
                text(
                    f"CREATE TABLE {name} "
                    "(LIKE observations INCLUDING DEFAULTS INCLUDING CONSTRAINTS)"
                )
            )
            conn.execute(
                text(
                    f"ALTER TABLE observations ATTACH PARTITION {name} "
                    f"FOR VALUES FROM ('{lo}') TO ('{hi}')"
                )
            )
            created.append(name)
    return created


def ensure_months(engine: Engine, conn: Connection, months: Iterable[tuple[int, int]]) -> None:
    """Make sure partitions exist for ``months`` (checked on ``conn``, made on ``engine``)."""
    months = list(months)
    if missing_months(conn, months):
        create_months(engine, months)


def list_months(conn: Connection) -> list[str]:
    """Names of the existing partitions, oldest first."""
    rows = conn.execute(
        text(
            "SELECT c.relname FROM pg_inherits i JOIN pg_class c ON c.oid = i.inhrelid "
            "WHERE i.inhparent = 'observations'::regclass ORDER BY c.relname"
        )
    ).scalars()
    return list(rows)


def drop_month(engine: Engine, year: int, month: int) -> bool:
    """Detach (concurrently: writers are not blocked) and drop one month of observations,
    and the observation grid's roll-up of that month with them."""
    name = partition_name(year, month)
    with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        if name not in list_months(conn):
            return False
        conn.execute(text(f"ALTER TABLE observations DETACH PARTITION {name} CONCURRENTLY"))
        conn.execute(text(f"DROP TABLE {name}"))
    with engine.begin() as conn:
        observation_cells.forget_between(conn, *_bounds(year, month))
    return True
