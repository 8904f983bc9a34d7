"""Routes (a line with elevation) and their treatment segments (issue 6 builds on these)."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from typing import Any

from geoalchemy2 import Geometry, WKBElement
from sqlalchemy import Boolean, Float, ForeignKey, Identity, Integer, String, Text, text, true
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.orm import Mapped, mapped_column

from domain.vocabulary import SegmentKind
from server.models._columns import one_of, utc_now_column
from server.models.base import Base


class SegmentSource(StrEnum):
    """Who made a treatment segment."""

    AUTO = "auto"
    """Derived from the route's geometry (curvature, grade)."""
    MANUAL = "manual"
    """Drawn or edited by an operator."""


class Route(Base):
    """A plow route: a line with elevation (x=lon, y=lat, z=metres), SRID 4326."""

    __tablename__ = "routes"

    id: Mapped[int] = mapped_column(Integer, Identity(), primary_key=True)
    name: Mapped[str] = mapped_column(String(128), unique=True)
    description: Mapped[str] = mapped_column(Text, server_default="")
    geom: Mapped[WKBElement] = mapped_column(
        Geometry("LINESTRINGZ", srid=4326, dimension=3), nullable=False
    )
    created_at: Mapped[datetime] = utc_now_column()
    updated_at: Mapped[datetime] = utc_now_column()


class TreatmentSegment(Base):
    """A stretch of a route with default applicator use (report §3.6).

    ``params`` holds the kind's parameters, e.g. ``{"radius_m": 120}`` for a curve or
    ``{"grade_pct": 6.5}`` for a grade. ``start_m``/``end_m`` locate it along the route.
    """

    __tablename__ = "treatment_segments"
    __table_args__ = (
        one_of("kind", SegmentKind, "kind"),
        one_of("source", SegmentSource, "source"),
    )

    id: Mapped[int] = mapped_column(Integer, Identity(), primary_key=True)
    route_id: Mapped[int] = mapped_column(ForeignKey("routes.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(16))
    geom: Mapped[WKBElement] = mapped_column(Geometry("LINESTRING", srid=4326), nullable=False)
    start_m: Mapped[float | None] = mapped_column(Float, doc="distance along the route, metres")
    end_m: Mapped[float | None] = mapped_column(Float, doc="distance along the route, metres")
    source: Mapped[str] = mapped_column(String(8), server_default="manual")
    params: Mapped[dict[str, Any]] = mapped_column(JSONB, server_default=text("'{}'::jsonb"))
    enabled: Mapped[bool] = mapped_column(Boolean, server_default=true())
    created_at: Mapped[datetime] = utc_now_column()
    updated_at: Mapped[datetime] = utc_now_column()
