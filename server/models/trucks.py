"""Trucks of the fleet, their upload token (hashed) and their last known state."""

from __future__ import annotations

from datetime import datetime

from geoalchemy2 import Geometry, WKBElement
from sqlalchemy import (
    REAL,
    Boolean,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Identity,
    Integer,
    String,
    text,
    true,
)
from sqlalchemy.orm import Mapped, mapped_column

from domain.vocabulary import (
    APPLICATOR_DELAY_S_DEFAULT,
    CONVENTIONAL_DROP_HEIGHT_M_DEFAULT,
    ApplicatorKind,
    ApplicatorReason,
)
from server.models._columns import one_of, utc_now_column
from server.models.base import Base


class Truck(Base):
    """A snowplow with a friction wheel.

    ``last_*`` columns are the truck's last known state. They only move forward in
    position time (GPS fix time, else device time) and ignore fixes dated after the
    server's receipt time (plus a small tolerance), so a late or future-dated fix
    never rewinds or freezes them. ``last_report_at`` is the server receipt time of
    the truck's latest accepted upload.
    """

    __tablename__ = "trucks"
    __table_args__ = (
        one_of("applicator_kind", ApplicatorKind, "applicator_kind"),
        one_of("last_applicator_reason", ApplicatorReason, "last_applicator_reason"),
        CheckConstraint("wheel_to_applicator_m >= 0", name="wheel_to_applicator_m"),
        # -- where its material lands (domain.landing): the truck's own delay and spinner
        CheckConstraint("applicator_delay_s >= 0", name="applicator_delay_s"),
        CheckConstraint("drop_height_m >= 0", name="drop_height_m"),
    )

    id: Mapped[int] = mapped_column(Integer, Identity(), primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    applicator_kind: Mapped[str] = mapped_column(String(16))
    wheel_to_applicator_m: Mapped[float] = mapped_column(
        Float, doc="distance from the friction wheel back to the applicator, metres"
    )
    applicator_delay_s: Mapped[float] = mapped_column(
        Float,
        server_default=text(repr(APPLICATOR_DELAY_S_DEFAULT)),
        doc="applicator hardware delay, command to material on the road, seconds",
    )
    drop_height_m: Mapped[float] = mapped_column(
        Float,
        server_default=text(repr(CONVENTIONAL_DROP_HEIGHT_M_DEFAULT)),
        doc="fall height of a conventional spinner's material, metres",
    )
    route_id: Mapped[int | None] = mapped_column(
        ForeignKey("routes.id", ondelete="SET NULL"), index=True
    )
    token_sha256: Mapped[str] = mapped_column(String(64), unique=True)
    token_created_at: Mapped[datetime] = utc_now_column()
    is_active: Mapped[bool] = mapped_column(Boolean, server_default=true())
    created_at: Mapped[datetime] = utc_now_column()

    last_position_time: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    last_position: Mapped[WKBElement | None] = mapped_column(
        Geometry("POINT", srid=4326, spatial_index=False)
    )
    last_mu: Mapped[float | None] = mapped_column(REAL)
    last_speed_mps: Mapped[float | None] = mapped_column(REAL)
    last_heading_deg: Mapped[float | None] = mapped_column(REAL)
    last_applicator_on: Mapped[bool | None] = mapped_column(Boolean)
    last_applicator_reason: Mapped[str | None] = mapped_column(String(16))
    last_report_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
