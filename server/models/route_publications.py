"""Published route versions (what trucks get) and which trucks fetched them.

A route's rows in ``routes`` and ``treatment_segments`` are the operator's working copy;
publishing freezes it into a ``RoutePublication`` and only publications go into route
packages, so saving an edit never changes what a truck drives with.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import ForeignKey, Integer, String
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.orm import Mapped, mapped_column

from server.models._columns import utc_now_column
from server.models.base import Base


class RoutePublication(Base):
    """One published version of a route: its name, line and segments as they were.

    ``content`` is ``{"name", "coordinates", "segments": [{"id", "kind", "source",
    "start_m", "end_m", "params", "enabled", "coordinates"}]}`` (the working copy's
    snapshot, ``server.services.route_publish.SNAPSHOT_SQL``)."""

    __tablename__ = "route_publications"

    route_id: Mapped[int] = mapped_column(
        ForeignKey("routes.id", ondelete="CASCADE"), primary_key=True
    )
    version: Mapped[int] = mapped_column(Integer, primary_key=True)
    published_at: Mapped[datetime] = utc_now_column()
    published_by: Mapped[str] = mapped_column(String(64))
    content: Mapped[dict[str, Any]] = mapped_column(JSONB)


class RoutePackageFetch(Base):
    """A truck downloaded (or confirmed with its ETag) a package holding this route version."""

    __tablename__ = "route_package_fetches"

    truck_id: Mapped[int] = mapped_column(
        ForeignKey("trucks.id", ondelete="CASCADE"), primary_key=True
    )
    route_id: Mapped[int] = mapped_column(
        ForeignKey("routes.id", ondelete="CASCADE"), primary_key=True
    )
    route_version: Mapped[int] = mapped_column(Integer, primary_key=True)
    first_fetched_at: Mapped[datetime] = utc_now_column()
    last_fetched_at: Mapped[datetime] = utc_now_column()
