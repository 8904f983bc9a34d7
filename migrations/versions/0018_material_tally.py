"""Material tally kept by the map refresh: ``run_material_hours`` (per run, UTC hour,
route and material, the sums of the material report) and ``run_material_state`` (what
each run's tally was computed from). Created empty: every run then has no state, so the
map refresh tallies it (``server/services/material_tally.py``), and until it has the
material report analyses such a run as before.

Revision ID: 0018_material_tally
Revises: 0017_grid_rollup
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op

revision = "0018_material_tally"
down_revision = "0017_grid_rollup"
branch_labels = None
depends_on = None

_SUMS = (
    "km_driven",
    "lane_km_driven",
    "lane_km_treated",
    "low_mu_lane_km",
    "low_mu_treated_lane_km",
    "unrated_lane_km",
    "material_kg",
    "on_low_mu_kg",
    "on_segments_kg",
    "waste_kg",
    "always_on_kg",
)
"""frozen copy of server.models.material.RunMaterialHour's sums"""


def upgrade() -> None:
    op.create_table(
        "run_material_hours",
        sa.Column("run_id", sa.BigInteger(), nullable=False),
        sa.Column("hour", sa.DateTime(timezone=True), nullable=False),
        sa.Column("route_id", sa.Integer(), nullable=False),
        sa.Column("material", sa.String(length=32), nullable=False),
        sa.Column("truck_id", sa.Integer(), nullable=False),
        *(sa.Column(name, sa.Float(), nullable=False) for name in _SUMS),
        sa.ForeignKeyConstraint(
            ["run_id"],
            ["runs.id"],
            name=op.f("fk_run_material_hours_run_id_runs"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint(
            "run_id", "hour", "route_id", "material", name=op.f("pk_run_material_hours")
        ),
    )
    op.create_index("ix_run_material_hours_hour", "run_material_hours", ["hour"])
    op.create_table(
        "run_material_state",
        sa.Column("run_id", sa.BigInteger(), nullable=False),
        sa.Column("state", sa.Text(), nullable=False),
        sa.Column(
            "tallied_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.ForeignKeyConstraint(
            ["run_id"],
            ["runs.id"],
            name=op.f("fk_run_material_state_run_id_runs"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("run_id", name=op.f("pk_run_material_state")),
    )


def downgrade() -> None:
    op.drop_table("run_material_state")
    op.drop_index("ix_run_material_hours_hour", table_name="run_material_hours")
    op.drop_table("run_material_hours")
