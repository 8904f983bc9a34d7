"""Index piece aggregates by hour: a map window reads a few hours of years of data.

Revision ID: 0005_maps
Revises: 0004_maps
Create Date: 2026-12-13
"""

from alembic import op

revision = "0005_maps"
down_revision = "0004_maps"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_index("ix_road_piece_stats_hour", "road_piece_stats", ["hour"], unique=False)


def downgrade() -> None:
    op.drop_index("ix_road_piece_stats_hour", table_name="road_piece_stats")
