"""Slippery spots found along runs, and per-run-hour distance figures (made by map refresh)."""

from __future__ import annotations

from datetime import datetime

from geoalchemy2 import Geometry, WKBElement
from sqlalchemy import (
    REAL,
    BigInteger,
    DateTime,
    Float,
    ForeignKey,
    Identity,
    Index,
    Integer,
    String,
    Text,
)
from sqlalchemy.orm import Mapped, mapped_column

from domain.vocabulary import TreatmentStatus
from server.models._columns import one_of, utc_now_column
from server.models.base import Base


class SlipperySpot(Base):
    """A stretch of a run with μ below the threshold, and how much material covered it.

    ``start_m``/``end_m`` are distances along the run (the wheel's path)."""

    __tablename__ = "slippery_spots"
    __table_args__ = (
        one_of("status", TreatmentStatus, "status"),
        Index("ix_slippery_spots_run_id", "run_id"),
        Index("ix_slippery_spots_t_end", "t_end"),
    )

    id: Mapped[int] = mapped_column(BigInteger, Identity(), primary_key=True)
    run_id: Mapped[int] = mapped_column(BigInteger, ForeignKey("runs.id", ondelete="CASCADE"))
    truck_id: Mapped[int] = mapped_column(Integer)
    t_start: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    t_end: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    start_m: Mapped[float] = mapped_column(Float)
    end_m: Mapped[float] = mapped_column(Float)
    length_m: Mapped[float] = mapped_column(Float)
    min_mu: Mapped[float] = mapped_column(REAL)
    threshold: Mapped[float] = mapped_column(REAL)
    status: Mapped[str] = mapped_column(String(8))
    treated_m: Mapped[float] = mapped_column(Float)
    untreated_m: Mapped[float] = mapped_column(Float)
    geom: Mapped[WKBElement] = mapped_column(Geometry("LINESTRING", srid=4326), nullable=False)


class RunHourStat(Base):
    """Distance a run drove in one UTC hour, and how much of it was below the threshold."""

    __tablename__ = "run_hour_stats"
    __table_args__ = (Index("ix_run_hour_stats_hour", "hour"),)

    run_id: Mapped[int] = mapped_column(
        BigInteger, ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True
    )
    hour: Mapped[datetime] = mapped_column(DateTime(timezone=True), primary_key=True)
    truck_id: Mapped[int] = mapped_column(Integer)
    distance_m: Mapped[float] = mapped_column(Float)
    low_m: Mapped[float] = mapped_column(Float, doc="length of slippery spots starting this hour")
    low_treated_m: Mapped[float] = mapped_column(Float)


class SpotAcknowledgement(Base):
    """A supervisor saw a slippery spot and said so (who, when, a note).

    Keyed by the spot's run and start time, not its id: map refresh rebuilds a run's
    spots (new ids) as more of the run arrives, and the acknowledgement must survive."""

    __tablename__ = "spot_acknowledgements"

    run_id: Mapped[int] = mapped_column(
        BigInteger, ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True
    )
    spot_t_start: Mapped[datetime] = mapped_column(DateTime(timezone=True), primary_key=True)
    acknowledged_by: Mapped[str] = mapped_column(String(64))
    acknowledged_at: Mapped[datetime] = utc_now_column()
    note: Mapped[str] = mapped_column(Text, server_default="")
