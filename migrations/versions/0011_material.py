"""Material accounting: spread rates per truck over time, and the rate a spreader
controller may report with each observation.

Revision ID: 0011_material
Revises: 0010_fleet_calibration
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op

revision = "0011_material"
down_revision = "0010_fleet_calibration"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # on the partitioned parent: every month's partition gets the column (no rewrite)
    op.add_column("observations", sa.Column("spread_rate_kg_per_lane_km", sa.REAL()))
    op.create_table(
        "truck_spread_rates",
        sa.Column("id", sa.Integer(), sa.Identity(), nullable=False),
        sa.Column("truck_id", sa.Integer(), nullable=False),
        sa.Column("material", sa.String(length=32), nullable=False),
        sa.Column("kg_per_lane_km", sa.Float(), nullable=False),
        sa.Column("lanes", sa.Float(), server_default="1", nullable=False),
        sa.Column("valid_from", sa.DateTime(timezone=True), nullable=False),
        sa.Column("set_by", sa.String(length=64), nullable=False),
        sa.Column(
            "set_at", sa.DateTime(timezone=True), server_default=sa.text("now()"), nullable=False
        ),
        sa.CheckConstraint(
            "kg_per_lane_km >= 0", name=op.f("ck_truck_spread_rates_kg_per_lane_km")
        ),
        sa.CheckConstraint("lanes > 0", name=op.f("ck_truck_spread_rates_lanes")),
        sa.ForeignKeyConstraint(
            ["truck_id"],
            ["trucks.id"],
            ondelete="CASCADE",
            name=op.f("fk_truck_spread_rates_truck_id_trucks"),
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_truck_spread_rates")),
        sa.UniqueConstraint("truck_id", "valid_from", name="uq_truck_spread_rates_from"),
    )
    op.create_index("ix_truck_spread_rates_truck_id", "truck_spread_rates", ["truck_id"])


def downgrade() -> None:
    op.drop_index("ix_truck_spread_rates_truck_id", table_name="truck_spread_rates")
    op.drop_table("truck_spread_rates")
    op.drop_column("observations", "spread_rate_kg_per_lane_km")
