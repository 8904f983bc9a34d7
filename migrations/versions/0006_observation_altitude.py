"""Observations keep the GPS altitude, so a route made from a run gets its grades.

Adding a nullable column without a default only changes the catalogue: the partitions
are not rewritten, however many years they hold.

Revision ID: 0006_altitude
Revises: 0005_maps
Create Date: 2026-12-13
"""

import sqlalchemy as sa
from alembic import op

revision = "0006_altitude"
down_revision = "0005_maps"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("observations", sa.Column("alt_m", sa.REAL(), nullable=True))


def downgrade() -> None:
    op.drop_column("observations", "alt_m")
