"""Road pieces keep their static GeoJSON (the friction map appends the window's values).

Revision ID: 0004_maps
Revises: 0003_maps
Create Date: 2026-12-13
"""

import sqlalchemy as sa
from alembic import op

revision = "0004_maps"
down_revision = "0003_maps"
branch_labels = None
depends_on = None

FEATURE_HEAD_SQL = """
UPDATE road_pieces SET feature_head = concat(
    '{"type":"Feature","id":', id, ',"geometry":', ST_AsGeoJSON(geom, 6),
    ',"properties":{"piece_id":', id, ',"route_id":', route_id, ',"seq":', seq,
    ',"start_m":', round(start_m::numeric, 2), ',"end_m":', round(end_m::numeric, 2))
"""


def upgrade() -> None:
    op.add_column(
        "road_pieces", sa.Column("feature_head", sa.Text(), server_default="", nullable=False)
    )
    op.execute(FEATURE_HEAD_SQL)


def downgrade() -> None:
    op.drop_column("road_pieces", "feature_head")
