"""Fleet corrections of a truck's wheel that an admin accepted (cross-calibration)."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import DateTime, Float, ForeignKey, Identity, Index, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from server.models._columns import utc_now_column
from server.models.base import Base


class WheelCorrection(Base):
    """An accepted correction ``mu_fleet = gain * mu + offset`` of one truck's wheel.

    The truck applies the latest one not revoked (it comes in its route package) on top
    of its own calibration ``base_calibration_id`` and stamps its data with
    ``calibration_id``. ``bias_mu``, ``wheel_gain``, ``pairs`` and the window are the
    estimate the admin accepted (``GET /api/v1/fleet/calibration``), kept as the record.
    """

    __tablename__ = "wheel_corrections"
    __table_args__ = (Index("ix_wheel_corrections_truck_id", "truck_id"),)

    id: Mapped[int] = mapped_column(Integer, Identity(), primary_key=True)
    truck_id: Mapped[int] = mapped_column(ForeignKey("trucks.id", ondelete="CASCADE"))
    calibration_id: Mapped[str] = mapped_column(String(64), unique=True)
    base_calibration_id: Mapped[str | None] = mapped_column(
        String(64), doc="the truck's own calibration the correction goes on top of"
    )
    estimated_calibration_id: Mapped[str | None] = mapped_column(
        String(64), doc="the calibration id of the data the estimate came from"
    )
    gain: Mapped[float] = mapped_column(Float)
    offset_mu: Mapped[float] = mapped_column(Float)
    bias_mu: Mapped[float] = mapped_column(Float, doc="the estimated bias at the fleet's mean μ")
    wheel_gain: Mapped[float] = mapped_column(Float, doc="the estimated gain of the wheel")
    pairs: Mapped[int] = mapped_column(Integer)
    since: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    until: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    accepted_by: Mapped[str] = mapped_column(String(64))
    accepted_at: Mapped[datetime] = utc_now_column()
    revoked_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    revoked_by: Mapped[str | None] = mapped_column(String(64))
