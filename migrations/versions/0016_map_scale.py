"""Map reads independent of history: ``road_piece_since`` (per piece and retained UTC day,
everything from that day on, for live windows) and ``road_line_shapes`` (far zooms' tiles
draw routes as generalised lines of consecutive pieces); both filled from what exists
(``server/services/piece_state.py`` keeps them from then on).

Revision ID: 0016_map_scale
Revises: 0015_alert_summaries
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op
from geoalchemy2 import Geometry

revision = "0016_map_scale"
down_revision = "0015_alert_summaries"
branch_labels = None
depends_on = None

GENERALISED_ZOOMS = 12
FULL_ZOOM = 13
SINCE_DAYS = 32
"""frozen copies of server.models.road_pieces.GENERALISED_ZOOMS and
server.services.piece_state's FULL_ZOOM and SINCE_DAYS"""
_RETAINED = f"(date_trunc('day', now(), 'UTC') - make_interval(days => {SINCE_DAYS}))"

# frozen copies of server.services.piece_state's SQL as of this revision
_SINCE = f"""
INSERT INTO road_piece_since (piece_id, day, n, min_mu, treated, last_t)
SELECT piece_id, day, n, min_mu, treated, last_t FROM (
    SELECT k.piece_id, g.day,
           sum(d.n) OVER w AS n, min(d.min_mu) OVER w AS min_mu,
           bool_or(d.treated) OVER w AS treated, max(d.last_t) OVER w AS last_t
    FROM (SELECT DISTINCT piece_id FROM road_piece_days WHERE day >= {_RETAINED}) AS k(piece_id)
    CROSS JOIN (
        SELECT g AT TIME ZONE 'UTC' AS day FROM generate_series(
            {_RETAINED} AT TIME ZONE 'UTC',
            (SELECT max(day) FROM road_piece_days) AT TIME ZONE 'UTC',
            interval '1 day') AS g
    ) g
    LEFT JOIN road_piece_days d ON d.piece_id = k.piece_id AND d.day = g.day
    WINDOW w AS (PARTITION BY k.piece_id ORDER BY g.day DESC ROWS UNBOUNDED PRECEDING)
) s WHERE n IS NOT NULL
"""
_LINES = f"""
INSERT INTO road_line_shapes (zoom, route_id, grp, geom)
SELECT z, p.route_id, p.seq / (1 << ({FULL_ZOOM} - z)),
       ST_Simplify(ST_Transform(ST_MakeLine(p.geom ORDER BY p.seq), 3857),
                   40075016.68557849 / (2 ^ z) / 4096 / 4, true)
FROM road_pieces p, generate_series(0, {GENERALISED_ZOOMS - 1}) AS z
GROUP BY 1, 2, 3
"""


def upgrade() -> None:
    op.create_table(
        "road_piece_since",
        sa.Column("piece_id", sa.BigInteger(), nullable=False),
        sa.Column("n", sa.Integer(), nullable=False),
        sa.Column("min_mu", sa.REAL(), nullable=False),
        sa.Column("treated", sa.Boolean(), nullable=False),
        sa.Column("last_t", sa.DateTime(timezone=True), nullable=False),
        sa.Column("day", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["piece_id"],
            ["road_pieces.id"],
            name=op.f("fk_road_piece_since_piece_id_road_pieces"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("day", "piece_id", name=op.f("pk_road_piece_since")),
    )
    op.create_index("ix_road_piece_since_piece_id", "road_piece_since", ["piece_id"])
    op.create_geospatial_table(
        "road_line_shapes",
        sa.Column("zoom", sa.SmallInteger(), nullable=False),
        sa.Column("route_id", sa.Integer(), nullable=False),
        sa.Column("grp", sa.Integer(), nullable=False),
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
        sa.ForeignKeyConstraint(
            ["route_id"],
            ["routes.id"],
            name=op.f("fk_road_line_shapes_route_id_routes"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("zoom", "route_id", "grp", name=op.f("pk_road_line_shapes")),
    )
    for z in range(GENERALISED_ZOOMS):  # one spatial index per zoom: a tile reads its zoom
        op.create_index(
            f"ix_road_line_shapes_geom_z{z}",
            "road_line_shapes",
            ["geom"],
            postgresql_using="gist",
            postgresql_where=sa.text(f"zoom = {z}"),
        )
    op.execute(_SINCE)
    op.execute(_LINES)


def downgrade() -> None:
    for z in range(GENERALISED_ZOOMS):
        op.drop_index(f"ix_road_line_shapes_geom_z{z}", table_name="road_line_shapes")
    op.drop_geospatial_table("road_line_shapes")
    op.drop_index("ix_road_piece_since_piece_id", table_name="road_piece_since")
    op.drop_table("road_piece_since")
