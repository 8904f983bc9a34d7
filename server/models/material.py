"""Spread rates: how much material a truck lays per lane-km, set by an admin, over time.

A rate holds from its ``valid_from`` until the truck's next rate: changing a truck's rate
never rewrites the accounting of passes made before the change. A spreader controller may
report its rate per observation (``observations.spread_rate_kg_per_lane_km``), which then
wins over the rate set here.
"""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import (
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Identity,
    Integer,
    String,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, mapped_column

from server.models._columns import utc_now_column
from server.models.base import Base


class TruckSpreadRate(Base):
    __tablename__ = "truck_spread_rates"
    __table_args__ = (
        UniqueConstraint("truck_id", "valid_from", name="uq_truck_spread_rates_from"),
        CheckConstraint("kg_per_lane_km >= 0", name="kg_per_lane_km"),
        CheckConstraint("lanes > 0", name="lanes"),
    )

    id: Mapped[int] = mapped_column(Integer, Identity(), primary_key=True)
    truck_id: Mapped[int] = mapped_column(ForeignKey("trucks.id", ondelete="CASCADE"), index=True)
    material: Mapped[str] = mapped_column(String(32), doc="what the truck spreads, e.g. salt")
    kg_per_lane_km: Mapped[float] = mapped_column(Float, doc="spread rate, kg per lane-km")
    lanes: Mapped[float] = mapped_column(Float, server_default="1", doc="lanes one pass covers")
    valid_from: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    set_by: Mapped[str] = mapped_column(String(64))
    set_at: Mapped[datetime] = utc_now_column()
