"""Applicator events: the applicator was commanded on or off."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum

from geoalchemy2 import Geometry, WKBElement
from sqlalchemy import (
    BigInteger,
    DateTime,
    ForeignKeyConstraint,
    Identity,
    Index,
    Integer,
    String,
)
from sqlalchemy.orm import Mapped, mapped_column

from domain.vocabulary import ApplicatorReason
from server.models._columns import one_of
from server.models.base import Base


class ApplicatorEventKind(StrEnum):
    """The two commands (the wire format's ``event`` literal)."""

    ON = "applicator_on"
    OFF = "applicator_off"


class ApplicatorEvent(Base):
    __tablename__ = "applicator_events"
    __table_args__ = (
        one_of("reason", ApplicatorReason, "reason"),
        one_of("event", ApplicatorEventKind, "event"),
        Index("ix_applicator_events_run_t", "run_id", "t"),
        ForeignKeyConstraint(
            ["truck_id", "run_id"],
            ["runs.truck_id", "runs.id"],
            ondelete="CASCADE",
        ),
    )

    truck_id: Mapped[int] = mapped_column(
        Integer,
        primary_key=True,
        doc="the run's truck: the distribution column under Citus (docs/scaling.md)",
    )
    id: Mapped[int] = mapped_column(BigInteger, Identity(), primary_key=True)
    run_id: Mapped[int] = mapped_column(BigInteger)
    t: Mapped[datetime] = mapped_column(DateTime(timezone=True), doc="device time of the command")
    received_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    event: Mapped[str] = mapped_column(String(16), doc="applicator_on or applicator_off")
    reason: Mapped[str] = mapped_column(String(16))
    geom: Mapped[WKBElement | None] = mapped_column(Geometry("POINT", srid=4326))
