"""Runs (one truck's trip) and the upload batches they arrived in."""

from __future__ import annotations

import uuid
from datetime import datetime

from sqlalchemy import (
    BigInteger,
    DateTime,
    ForeignKey,
    Identity,
    Integer,
    String,
    UniqueConstraint,
    Uuid,
)
from sqlalchemy.orm import Mapped, mapped_column

from server.models._columns import utc_now_column
from server.models.base import Base


class Run(Base):
    """A truck's run, named by the truck (``client_run_id``); spans the device times seen."""

    __tablename__ = "runs"
    __table_args__ = (
        UniqueConstraint("truck_id", "client_run_id", name="uq_runs_truck_client"),
        # the key the distributed tables refer to (docs/scaling.md: Citus by truck_id)
        UniqueConstraint("truck_id", "id", name="uq_runs_truck_id"),
    )

    id: Mapped[int] = mapped_column(BigInteger, Identity(), primary_key=True)
    truck_id: Mapped[int] = mapped_column(ForeignKey("trucks.id", ondelete="CASCADE"), index=True)
    client_run_id: Mapped[str] = mapped_column(String(64))
    calibration_id: Mapped[str | None] = mapped_column(String(64))
    started_at: Mapped[datetime | None] = mapped_column(
        DateTime(timezone=True), index=True, doc="earliest device time seen"
    )
    ended_at: Mapped[datetime | None] = mapped_column(
        DateTime(timezone=True), doc="latest device time seen"
    )
    observation_count: Mapped[int] = mapped_column(BigInteger, server_default="0")
    event_count: Mapped[int] = mapped_column(Integer, server_default="0")
    first_received_at: Mapped[datetime] = utc_now_column()
    last_received_at: Mapped[datetime] = utc_now_column()


class ReceivedBatch(Base):
    """An accepted upload: ``batch_id`` is the truck's; the hash makes retries idempotent."""

    __tablename__ = "upload_batches"

    id: Mapped[int] = mapped_column(BigInteger, Identity(), primary_key=True)
    batch_id: Mapped[uuid.UUID] = mapped_column(Uuid, unique=True)
    truck_id: Mapped[int] = mapped_column(ForeignKey("trucks.id", ondelete="CASCADE"), index=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    content_sha256: Mapped[str] = mapped_column(
        String(64), doc="SHA-256 of the batch's canonical JSON"
    )
    observation_count: Mapped[int] = mapped_column(Integer)
    event_count: Mapped[int] = mapped_column(Integer)
    received_at: Mapped[datetime] = utc_now_column(server_default=False)
