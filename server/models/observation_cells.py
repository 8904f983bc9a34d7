"""The observation grid's roll-up (``server.services.observation_cells``): per grid cell of
each zoom below the raw zoom, the observations' count, μ sum and min μ, per run and UTC
hour and per UTC day over all runs, so a zoomed-out tile's ``observations`` layer reads
one row per cell and bucket instead of every observation."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import (
    REAL,
    BigInteger,
    DateTime,
    Float,
    Index,
    Integer,
    PrimaryKeyConstraint,
    SmallInteger,
)
from sqlalchemy.orm import Mapped, mapped_column

from server.models.base import Base


class _CellBucket:
    """A tile's read is ``zoom, tile`` and a range of buckets: the keys lead with them."""

    zoom: Mapped[int] = mapped_column(SmallInteger)
    tile: Mapped[int] = mapped_column(Integer, doc="x · 2^zoom + y of the tile")
    cell: Mapped[int] = mapped_column(Integer, doc="kx · 257 + ky: the grid node in the tile")
    n: Mapped[int] = mapped_column(Integer, doc="observations in the cell")
    mu_sum: Mapped[float] = mapped_column(Float, doc="their μ summed (the mean is sum / n)")
    min_mu: Mapped[float] = mapped_column(REAL)


class ObservationCellHour(_CellBucket, Base):
    """One run's observations in one grid cell within one UTC hour."""

    __tablename__ = "observation_cell_hours"
    __table_args__ = (
        PrimaryKeyConstraint("zoom", "tile", "hour", "cell", "run_id"),
        Index("ix_observation_cell_hours_run_id", "run_id"),
    )

    hour: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    run_id: Mapped[int] = mapped_column(BigInteger)


class ObservationCellDay(_CellBucket, Base):
    """All runs' observations in one grid cell within one UTC day."""

    __tablename__ = "observation_cell_days"
    __table_args__ = (PrimaryKeyConstraint("zoom", "tile", "day", "cell"),)

    day: Mapped[datetime] = mapped_column(DateTime(timezone=True))
