"""Column helpers shared by the models: UTC timestamps and CHECK lists from domain enums."""

from __future__ import annotations

from collections.abc import Iterable
from datetime import datetime
from enum import StrEnum

from sqlalchemy import CheckConstraint, DateTime, func
from sqlalchemy.orm import mapped_column
from sqlalchemy.orm.properties import MappedColumn


def utc_now_column(*, server_default: bool = True) -> MappedColumn[datetime]:
    """A ``timestamptz NOT NULL`` column defaulting to the database's ``now()``."""
    default = func.now() if server_default else None
    return mapped_column(DateTime(timezone=True), nullable=False, server_default=default)


def one_of(column: str, values: Iterable[StrEnum], name: str) -> CheckConstraint:
    """CHECK that ``column`` holds one of ``values`` (varchar, not a native enum:
    adding a value is then a one-line migration, not an ``ALTER TYPE``)."""
    listed = ", ".join(f"'{v.value}'" for v in values)
    return CheckConstraint(f"{column} IN ({listed})", name=name)
