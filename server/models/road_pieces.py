"""Road pieces (routes cut into ≤ 50 m cells) and the per-piece friction aggregates.

``road_piece_stats`` holds, per piece, run and UTC hour, the observations snapped to the
piece: count, min μ, the latest μ and when, and whether material landed there. It is kept
incrementally by ``server.services.map_refresh``: a statement trigger on ``observations``
and ``applicator_events`` queues the runs that got new rows in ``map_refresh_queue``, and a
refresh recomputes exactly those runs (idempotent, so late batches just re-queue a run).

The map reads the *current state* derived from it, kept in the same refresh: per piece and
hour, and per piece and UTC day, the observations of all runs together
(``road_piece_hours``, ``road_piece_days``), and per piece its latest observation
(``road_piece_latest``). A window reads at most one row per piece and day, however many
runs drove there. ``road_piece_shapes`` holds each piece's line in web Mercator, simplified
for each far zoom, so a tile does not transform and simplify thousands of lines per read.
"""

from __future__ import annotations

from datetime import datetime

from geoalchemy2 import Geometry, WKBElement
from sqlalchemy import (
    REAL,
    BigInteger,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Identity,
    Index,
    Integer,
    PrimaryKeyConstraint,
    SmallInteger,
    Text,
    UniqueConstraint,
    text,
)
from sqlalchemy.orm import Mapped, mapped_column

from server.models._columns import utc_now_column
from server.models.base import Base


class RoadPiece(Base):
    """Piece ``seq`` of a route, ``start_m``..``end_m`` along it (at most 50 m)."""

    __tablename__ = "road_pieces"
    __table_args__ = (UniqueConstraint("route_id", "seq", name="uq_road_pieces_route_seq"),)

    id: Mapped[int] = mapped_column(BigInteger, Identity(), primary_key=True)
    route_id: Mapped[int] = mapped_column(ForeignKey("routes.id", ondelete="CASCADE"))
    seq: Mapped[int] = mapped_column(Integer)
    start_m: Mapped[float] = mapped_column(Float)
    end_m: Mapped[float] = mapped_column(Float)
    geom: Mapped[WKBElement] = mapped_column(Geometry("LINESTRING", srid=4326), nullable=False)
    feature_head: Mapped[str] = mapped_column(
        Text,
        server_default="",
        doc="the piece's GeoJSON Feature up to its static properties (the map appends the "
        "window's values): building thousands of features per request in SQL is slow",
    )


class RoadPieceStat(Base):
    """Observations of one run on one piece within one UTC hour, aggregated."""

    __tablename__ = "road_piece_stats"
    __table_args__ = (
        Index("ix_road_piece_stats_run_id", "run_id"),
        Index("ix_road_piece_stats_hour", "hour"),
    )

    piece_id: Mapped[int] = mapped_column(
        BigInteger, ForeignKey("road_pieces.id", ondelete="CASCADE"), primary_key=True
    )
    hour: Mapped[datetime] = mapped_column(DateTime(timezone=True), primary_key=True)
    run_id: Mapped[int] = mapped_column(
        BigInteger, ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True
    )
    truck_id: Mapped[int] = mapped_column(Integer)
    n: Mapped[int] = mapped_column(Integer)
    min_mu: Mapped[float] = mapped_column(REAL)
    first_t: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    last_t: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    last_mu: Mapped[float] = mapped_column(REAL)
    treated: Mapped[bool] = mapped_column(Boolean, doc="material landed on the piece")


class MapRefreshQueue(Base):
    """Runs whose observations or events changed since their aggregates were computed."""

    __tablename__ = "map_refresh_queue"

    run_id: Mapped[int] = mapped_column(
        BigInteger, ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True
    )
    queued_at: Mapped[datetime] = utc_now_column()


class _PieceBucket:
    """What a window needs of one piece in one time bucket, over every run that drove it."""

    piece_id: Mapped[int] = mapped_column(
        BigInteger, ForeignKey("road_pieces.id", ondelete="CASCADE")
    )

    n: Mapped[int] = mapped_column(Integer, doc="observations snapped to the piece")
    min_mu: Mapped[float] = mapped_column(REAL)
    treated: Mapped[bool] = mapped_column(Boolean, doc="material landed on the piece")
    last_t: Mapped[datetime] = mapped_column(DateTime(timezone=True))


class RoadPieceHour(_PieceBucket, Base):
    """All runs' observations on one piece within one UTC hour; with the latest of them
    (μ and truck), which a window ending mid-history looks up here."""

    __tablename__ = "road_piece_hours"
    __table_args__ = (
        PrimaryKeyConstraint("hour", "piece_id"),
        Index("ix_road_piece_hours_piece_id_last_t", "piece_id", "last_t"),
    )

    hour: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    last_mu: Mapped[float] = mapped_column(REAL)
    last_truck_id: Mapped[int] = mapped_column(Integer)


class RoadPieceDay(_PieceBucket, Base):
    """The daily roll-up of ``road_piece_hours`` (a UTC day), for windows of days."""

    __tablename__ = "road_piece_days"
    __table_args__ = (PrimaryKeyConstraint("day", "piece_id"),)

    day: Mapped[datetime] = mapped_column(DateTime(timezone=True))


class RoadPieceSince(_PieceBucket, Base):
    """Everything on one piece from the start of UTC day ``day`` on (all later days and
    hours together), for the days of the last ``server.services.piece_state.SINCE_DAYS``:
    a window that ends after the latest data (a live window) reads one row per piece for
    its whole days, however many days and runs they hold."""

    __tablename__ = "road_piece_since"
    __table_args__ = (
        PrimaryKeyConstraint("day", "piece_id"),
        Index("ix_road_piece_since_piece_id", "piece_id"),
    )

    day: Mapped[datetime] = mapped_column(DateTime(timezone=True))


class RoadPieceLatest(Base):
    """A piece's latest observation over all time: the live map's "latest μ"."""

    __tablename__ = "road_piece_latest"

    piece_id: Mapped[int] = mapped_column(
        BigInteger, ForeignKey("road_pieces.id", ondelete="CASCADE"), primary_key=True
    )
    last_t: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    last_mu: Mapped[float] = mapped_column(REAL)
    last_truck_id: Mapped[int] = mapped_column(Integer)


def _gist_per_zoom(table: str, zooms: int) -> tuple[Index, ...]:
    """One spatial index per zoom on ``table.geom``: a tile reads only its zoom's lines."""
    return tuple(
        Index(
            f"ix_{table}_geom_z{z}",
            "geom",
            postgresql_using="gist",
            postgresql_where=text(f"zoom = {z}"),
        )
        for z in range(zooms)
    )


SHAPE_ZOOMS = 14
"""zooms 0..13 have their own lines (``server.services.piece_state.FULL_ZOOM`` = 13 and up
use the last)"""


class RoadPieceShape(Base):
    """A piece's line in web Mercator (EPSG:3857) for tiles of zoom ``zoom``: simplified
    to a quarter of that zoom's tile unit below ``server.services.piece_state.FULL_ZOOM``,
    as it is from there on. Filled by a trigger when pieces are inserted."""

    __tablename__ = "road_piece_shapes"
    __table_args__ = _gist_per_zoom("road_piece_shapes", SHAPE_ZOOMS)

    zoom: Mapped[int] = mapped_column(SmallInteger, primary_key=True)
    piece_id: Mapped[int] = mapped_column(
        BigInteger, ForeignKey("road_pieces.id", ondelete="CASCADE"), primary_key=True
    )
    geom: Mapped[WKBElement] = mapped_column(
        Geometry("LINESTRING", srid=3857, spatial_index=False), nullable=False
    )


GENERALISED_ZOOMS = 12
"""zooms 0..11 draw routes as generalised lines (``road_line_shapes``), not pieces"""


class RoadLineShape(Base):
    """A stretch of consecutive pieces of one route as one line, for the tiles of zoom
    ``zoom`` below ``GENERALISED_ZOOMS``: group ``grp`` holds the pieces with
    ``seq // server.services.piece_state.pieces_per_line(zoom) = grp``, its line in web
    Mercator simplified as the zoom's piece shapes. Rebuilt with the route's pieces."""

    __tablename__ = "road_line_shapes"
    __table_args__ = _gist_per_zoom("road_line_shapes", GENERALISED_ZOOMS)

    zoom: Mapped[int] = mapped_column(SmallInteger, primary_key=True)
    route_id: Mapped[int] = mapped_column(
        ForeignKey("routes.id", ondelete="CASCADE"), primary_key=True
    )
    grp: Mapped[int] = mapped_column(Integer, primary_key=True)
    geom: Mapped[WKBElement] = mapped_column(
        Geometry("LINESTRING", srid=3857, spatial_index=False), nullable=False
    )
