"""Which trucks drive which routes, and the version of each truck's route package."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import ForeignKey, Index, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from server.models._columns import utc_now_column
from server.models.base import Base


class RouteAssignment(Base):
    """A route a truck drives, besides its main route (``trucks.route_id``)."""

    __tablename__ = "route_assignments"
    __table_args__ = (Index("ix_route_assignments_truck_id", "truck_id"),)

    route_id: Mapped[int] = mapped_column(
        ForeignKey("routes.id", ondelete="CASCADE"), primary_key=True
    )
    truck_id: Mapped[int] = mapped_column(
        ForeignKey("trucks.id", ondelete="CASCADE"), primary_key=True
    )


class RoutePackageVersion(Base):
    """The last route package content served to a truck; ``version`` grows on each change."""

    __tablename__ = "route_package_versions"

    truck_id: Mapped[int] = mapped_column(
        ForeignKey("trucks.id", ondelete="CASCADE"), primary_key=True
    )
    version: Mapped[int] = mapped_column(Integer)
    content_sha256: Mapped[str] = mapped_column(String(64))
    updated_at: Mapped[datetime] = utc_now_column()
