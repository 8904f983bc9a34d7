"""The friction map's current state: per piece and hour, per piece and day, per piece its
latest observation, and each piece's line in web Mercator per far zoom; filled from the
existing aggregates (``server/services/piece_state.py`` keeps them from then on).

Revision ID: 0013_current_state
Revises: 0012_citus
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op
from geoalchemy2 import Geometry

revision = "0013_current_state"
down_revision = "0012_citus"
branch_labels = None
depends_on = None

FULL_ZOOM = 13
"""frozen copy of server.services.piece_state.FULL_ZOOM"""
SHAPES_FUNCTION = f"""
CREATE OR REPLACE FUNCTION fm_road_piece_shapes() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    INSERT INTO road_piece_shapes (zoom, piece_id, geom)
    SELECT z, n.id, CASE WHEN z < {FULL_ZOOM}
        THEN ST_Simplify(ST_Transform(n.geom, 3857),
                         40075016.68557849 / (2 ^ z) / 4096 / 4, true)
        ELSE ST_Transform(n.geom, 3857) END
    FROM new_rows n, generate_series(0, {FULL_ZOOM}) AS z;
    RETURN NULL;
END
$$
"""
"""a piece's line per zoom: simplified to a quarter of the zoom's tile unit (4096 per
tile) below FULL_ZOOM; a statement trigger, one INSERT per route rebuilt"""

# frozen copies of server.services.piece_state's SQL as of this revision
_HOURS = """
INSERT INTO road_piece_hours (piece_id, hour, n, min_mu, treated, last_t, last_mu, last_truck_id)
SELECT st.piece_id, st.hour, sum(st.n), min(st.min_mu), bool_or(st.treated), max(st.last_t),
       (array_agg(st.last_mu ORDER BY st.last_t DESC, st.run_id DESC))[1],
       (array_agg(st.truck_id ORDER BY st.last_t DESC, st.run_id DESC))[1]
FROM road_piece_stats st GROUP BY st.piece_id, st.hour
"""
_DAYS = """
INSERT INTO road_piece_days (piece_id, day, n, min_mu, treated, last_t)
SELECT h.piece_id, date_trunc('day', h.hour, 'UTC'), sum(h.n), min(h.min_mu),
       bool_or(h.treated), max(h.last_t)
FROM road_piece_hours h GROUP BY 1, 2
"""
_LATEST = """
INSERT INTO road_piece_latest (piece_id, last_t, last_mu, last_truck_id)
SELECT DISTINCT ON (h.piece_id) h.piece_id, h.last_t, h.last_mu, h.last_truck_id
FROM road_piece_hours h ORDER BY h.piece_id, h.last_t DESC
"""
_SHAPES = f"""
INSERT INTO road_piece_shapes (zoom, piece_id, geom)
SELECT z, p.id, CASE WHEN z < {FULL_ZOOM}
    THEN ST_Simplify(ST_Transform(p.geom, 3857), 40075016.68557849 / (2 ^ z) / 4096 / 4, true)
    ELSE ST_Transform(p.geom, 3857) END
FROM road_pieces p, generate_series(0, {FULL_ZOOM}) AS z
"""


def _piece_fk(table: str) -> sa.ForeignKeyConstraint:
    return sa.ForeignKeyConstraint(
        ["piece_id"],
        ["road_pieces.id"],
        name=op.f(f"fk_{table}_piece_id_road_pieces"),
        ondelete="CASCADE",
    )


def _bucket_columns() -> list[sa.Column]:
    return [
        sa.Column("piece_id", sa.BigInteger(), nullable=False),
        sa.Column("n", sa.Integer(), nullable=False),
        sa.Column("min_mu", sa.REAL(), nullable=False),
        sa.Column("treated", sa.Boolean(), nullable=False),
        sa.Column("last_t", sa.DateTime(timezone=True), nullable=False),
    ]


def upgrade() -> None:
    op.create_table(
        "road_piece_hours",
        *_bucket_columns(),
        sa.Column("hour", sa.DateTime(timezone=True), nullable=False),
        sa.Column("last_mu", sa.REAL(), nullable=False),
        sa.Column("last_truck_id", sa.Integer(), nullable=False),
        _piece_fk("road_piece_hours"),
        sa.PrimaryKeyConstraint("hour", "piece_id", name=op.f("pk_road_piece_hours")),
    )
    op.create_index(
        "ix_road_piece_hours_piece_id_last_t", "road_piece_hours", ["piece_id", "last_t"]
    )
    op.create_table(
        "road_piece_days",
        *_bucket_columns(),
        sa.Column("day", sa.DateTime(timezone=True), nullable=False),
        _piece_fk("road_piece_days"),
        sa.PrimaryKeyConstraint("day", "piece_id", name=op.f("pk_road_piece_days")),
    )
    op.create_table(
        "road_piece_latest",
        sa.Column("piece_id", sa.BigInteger(), nullable=False),
        sa.Column("last_t", sa.DateTime(timezone=True), nullable=False),
        sa.Column("last_mu", sa.REAL(), nullable=False),
        sa.Column("last_truck_id", sa.Integer(), nullable=False),
        _piece_fk("road_piece_latest"),
        sa.PrimaryKeyConstraint("piece_id", name=op.f("pk_road_piece_latest")),
    )
    op.create_geospatial_table(
        "road_piece_shapes",
        sa.Column("zoom", sa.SmallInteger(), nullable=False),
        sa.Column("piece_id", sa.BigInteger(), nullable=False),
        sa.Column(
            "geom",
            Geometry(
                geometry_type="LINESTRING",
                srid=3857,
                dimension=2,
                spatial_index=False,
                from_text="ST_GeomFromEWKT",
                name="geometry",
                nullable=False,
            ),
            nullable=False,
        ),
        _piece_fk("road_piece_shapes"),
        sa.PrimaryKeyConstraint("zoom", "piece_id", name=op.f("pk_road_piece_shapes")),
    )
    for z in range(FULL_ZOOM + 1):  # one spatial index per zoom: a tile reads its zoom
        op.create_index(
            f"ix_road_piece_shapes_geom_z{z}",
            "road_piece_shapes",
            ["geom"],
            postgresql_using="gist",
            postgresql_where=sa.text(f"zoom = {z}"),
        )
    op.execute(SHAPES_FUNCTION)
    op.execute(
        "CREATE TRIGGER road_pieces_shapes AFTER INSERT ON road_pieces "
        "REFERENCING NEW TABLE AS new_rows FOR EACH STATEMENT "
        "EXECUTE FUNCTION fm_road_piece_shapes()"
    )
    for sql in (_HOURS, _DAYS, _LATEST, _SHAPES):
        op.execute(sql)


def downgrade() -> None:
    op.execute("DROP TRIGGER IF EXISTS road_pieces_shapes ON road_pieces")
    op.execute("DROP FUNCTION IF EXISTS fm_road_piece_shapes()")
    for z in range(FULL_ZOOM + 1):
        op.drop_index(f"ix_road_piece_shapes_geom_z{z}", table_name="road_piece_shapes")
    op.drop_geospatial_table("road_piece_shapes")
    op.drop_table("road_piece_latest")
    op.drop_table("road_piece_days")
    op.drop_index("ix_road_piece_hours_piece_id_last_t", table_name="road_piece_hours")
    op.drop_table("road_piece_hours")
