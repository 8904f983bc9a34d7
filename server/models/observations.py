"""Friction observations: the big table, range-partitioned by month of device time.

One row per μ-tagged position. Three clocks are kept apart: ``t`` (device time, the
partition key), ``fix_time`` (GPS fix) and ``received_at`` (server receipt).
Partitions are named ``observations_YYYY_MM`` and created on demand by
``server.services.partitions``; dropping an old month is ``DETACH ... CONCURRENTLY``
then ``DROP`` without locking writers.
"""

from __future__ import annotations

from datetime import datetime

from geoalchemy2 import Geometry, WKBElement
from sqlalchemy import (
    REAL,
    BigInteger,
    Boolean,
    DateTime,
    ForeignKeyConstraint,
    Index,
    Integer,
    String,
    false,
    text,
)
from sqlalchemy.dialects.postgresql import ARRAY
from sqlalchemy.orm import Mapped, mapped_column

from domain.vocabulary import ApplicatorReason
from server.models._columns import one_of
from server.models.base import Base

PARTITION_PREFIX = "observations_"
"""Child partitions are ``observations_YYYY_MM`` (migrations/env.py skips them)."""


class Observation(Base):
    __tablename__ = "observations"
    __table_args__ = (
        one_of("applicator_reason", ApplicatorReason, "applicator_reason"),
        Index("ix_observations_t_brin", "t", postgresql_using="brin"),
        ForeignKeyConstraint(
            ["truck_id", "run_id"],
            ["runs.truck_id", "runs.id"],
            ondelete="CASCADE",
        ),
        {"postgresql_partition_by": "RANGE (t)"},
    )

    truck_id: Mapped[int] = mapped_column(
        Integer,
        primary_key=True,
        doc="the run's truck: the distribution column under Citus (docs/scaling.md)",
    )
    run_id: Mapped[int] = mapped_column(BigInteger, primary_key=True)
    t: Mapped[datetime] = mapped_column(
        DateTime(timezone=True), primary_key=True, doc="device time of the sample"
    )
    fix_time: Mapped[datetime | None] = mapped_column(
        DateTime(timezone=True), doc="time of the GPS fix the position comes from"
    )
    received_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), doc="server receipt")
    geom: Mapped[WKBElement] = mapped_column(Geometry("POINT", srid=4326), nullable=False)
    mu: Mapped[float] = mapped_column(REAL, doc="friction coefficient μ")
    speed_mps: Mapped[float | None] = mapped_column(REAL)
    heading_deg: Mapped[float | None] = mapped_column(REAL)
    alt_m: Mapped[float | None] = mapped_column(REAL, doc="GPS altitude (GGA), m")
    spread_rate_kg_per_lane_km: Mapped[float | None] = mapped_column(
        REAL, doc="spread rate the spreader controller reported, kg per lane-km"
    )
    applicator_on: Mapped[bool] = mapped_column(Boolean, server_default=false())
    applicator_reason: Mapped[str] = mapped_column(String(16), server_default="none")
    quality: Mapped[list[str]] = mapped_column(
        ARRAY(String(32)), server_default=text("'{}'::varchar[]")
    )
    calibration_id: Mapped[str | None] = mapped_column(String(64))
