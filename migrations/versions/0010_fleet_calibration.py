"""Cross-calibration of the fleet's wheels: the corrections an admin accepted.

Revision ID: 0010_fleet_calibration
Revises: 0009_truck_applicator
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op

revision = "0010_fleet_calibration"
down_revision = "0009_truck_applicator"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "wheel_corrections",
        sa.Column("id", sa.Integer(), sa.Identity(), nullable=False),
        sa.Column("truck_id", sa.Integer(), nullable=False),
        sa.Column("calibration_id", sa.String(length=64), nullable=False),
        sa.Column("base_calibration_id", sa.String(length=64), nullable=True),
        sa.Column("estimated_calibration_id", sa.String(length=64), nullable=True),
        sa.Column("gain", sa.Float(), nullable=False),
        sa.Column("offset_mu", sa.Float(), nullable=False),
        sa.Column("bias_mu", sa.Float(), nullable=False),
        sa.Column("wheel_gain", sa.Float(), nullable=False),
        sa.Column("pairs", sa.Integer(), nullable=False),
        sa.Column("since", sa.DateTime(timezone=True), nullable=False),
        sa.Column("until", sa.DateTime(timezone=True), nullable=False),
        sa.Column("accepted_by", sa.String(length=64), nullable=False),
        sa.Column(
            "accepted_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.Column("revoked_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("revoked_by", sa.String(length=64), nullable=True),
        sa.ForeignKeyConstraint(
            ["truck_id"],
            ["trucks.id"],
            name=op.f("fk_wheel_corrections_truck_id_trucks"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_wheel_corrections")),
        sa.UniqueConstraint("calibration_id", name=op.f("uq_wheel_corrections_calibration_id")),
    )
    op.create_index(
        "ix_wheel_corrections_truck_id", "wheel_corrections", ["truck_id"], unique=False
    )


def downgrade() -> None:
    op.drop_index("ix_wheel_corrections_truck_id", table_name="wheel_corrections")
    op.drop_table("wheel_corrections")
