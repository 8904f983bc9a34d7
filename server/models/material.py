"""Spread rates: how much material a truck lays per lane-km, set by an admin, over time.

A rate holds from its ``valid_from`` until the truck's next rate: changing a truck's rate
never rewrites the accounting of passes made before the change. A spreader controller may
report its rate per observation (``observations.spread_rate_kg_per_lane_km``), which then
wins over the rate set here.
"""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import (
    BigInteger,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Identity,
    Index,
    Integer,
    String,
    Text,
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


class RunMaterialHour(Base):
    """One run's material tally for one UTC hour, route and material
    (``server.services.material_tally``, kept by the map refresh): the sums the material
    report adds up, so a window of whole hours reads them instead of analysing the run."""

    __tablename__ = "run_material_hours"
    __table_args__ = (Index("ix_run_material_hours_hour", "hour"),)

    run_id: Mapped[int] = mapped_column(
        BigInteger, ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True
    )
    hour: Mapped[datetime] = mapped_column(DateTime(timezone=True), primary_key=True)
    route_id: Mapped[int] = mapped_column(
        Integer, primary_key=True, doc="the route the pieces were on, -1 for none"
    )
    material: Mapped[str] = mapped_column(String(32), primary_key=True)
    truck_id: Mapped[int] = mapped_column(Integer)
    km_driven: Mapped[float] = mapped_column(Float)
    lane_km_driven: Mapped[float] = mapped_column(Float)
    lane_km_treated: Mapped[float] = mapped_column(Float)
    low_mu_lane_km: Mapped[float] = mapped_column(Float)
    low_mu_treated_lane_km: Mapped[float] = mapped_column(Float)
    unrated_lane_km: Mapped[float] = mapped_column(Float)
    material_kg: Mapped[float] = mapped_column(Float)
    on_low_mu_kg: Mapped[float] = mapped_column(Float)
    on_segments_kg: Mapped[float] = mapped_column(Float)
    waste_kg: Mapped[float] = mapped_column(Float)
    always_on_kg: Mapped[float] = mapped_column(Float)


class RunMaterialState(Base):
    """What a run's tally in ``run_material_hours`` was computed from (its data, its
    truck's geometry and rates, the routes and the μ threshold, as one text): the run is
    tallied again when this differs from the current state."""

    __tablename__ = "run_material_state"

    run_id: Mapped[int] = mapped_column(
        BigInteger, ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True
    )
    state: Mapped[str] = mapped_column(Text)
    tallied_at: Mapped[datetime] = utc_now_column()
