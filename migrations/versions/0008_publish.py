"""The publish gate: published route versions, package fetches, spot acknowledgements.

Routes that exist at the upgrade are published as they are (version 1, by "upgrade"),
so trucks keep getting them; from then on only a publication reaches a truck.

Revision ID: 0008_publish
Revises: 0007_sessions
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision = "0008_publish"
down_revision = "0007_sessions"
branch_labels = None
depends_on = None

_SNAPSHOT = """
SELECT r.id, 1, 'upgrade', jsonb_build_object(
  'name', r.name,
  'coordinates', (ST_AsGeoJSON(r.geom, 8)::jsonb) -> 'coordinates',
  'segments', coalesce((
    SELECT jsonb_agg(jsonb_build_object(
      'id', s.id, 'kind', s.kind, 'source', s.source, 'start_m', s.start_m,
      'end_m', s.end_m, 'params', s.params, 'enabled', s.enabled,
      'coordinates', (ST_AsGeoJSON(s.geom, 8)::jsonb) -> 'coordinates'
    ) ORDER BY s.start_m, s.id)
    FROM treatment_segments s WHERE s.route_id = r.id), '[]'::jsonb)
) FROM routes r
"""
"""frozen copy of server.services.route_publish.SNAPSHOT_SQL as of this revision"""


def _now() -> sa.TextClause:
    return sa.text("now()")


def upgrade() -> None:
    op.create_table(
        "route_publications",
        sa.Column("route_id", sa.Integer(), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column(
            "published_at", sa.DateTime(timezone=True), server_default=_now(), nullable=False
        ),
        sa.Column("published_by", sa.String(length=64), nullable=False),
        sa.Column("content", postgresql.JSONB(astext_type=sa.Text()), nullable=False),
        sa.ForeignKeyConstraint(["route_id"], ["routes.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("route_id", "version"),
    )
    op.create_table(
        "route_package_fetches",
        sa.Column("truck_id", sa.Integer(), nullable=False),
        sa.Column("route_id", sa.Integer(), nullable=False),
        sa.Column("route_version", sa.Integer(), nullable=False),
        sa.Column(
            "first_fetched_at", sa.DateTime(timezone=True), server_default=_now(), nullable=False
        ),
        sa.Column(
            "last_fetched_at", sa.DateTime(timezone=True), server_default=_now(), nullable=False
        ),
        sa.ForeignKeyConstraint(["route_id"], ["routes.id"], ondelete="CASCADE"),
        sa.ForeignKeyConstraint(["truck_id"], ["trucks.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("truck_id", "route_id", "route_version"),
    )
    op.create_table(
        "spot_acknowledgements",
        sa.Column("run_id", sa.BigInteger(), nullable=False),
        sa.Column("spot_t_start", sa.DateTime(timezone=True), nullable=False),
        sa.Column("acknowledged_by", sa.String(length=64), nullable=False),
        sa.Column(
            "acknowledged_at", sa.DateTime(timezone=True), server_default=_now(), nullable=False
        ),
        sa.Column("note", sa.Text(), server_default="", nullable=False),
        sa.ForeignKeyConstraint(["run_id"], ["runs.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("run_id", "spot_t_start"),
    )
    op.execute(
        "INSERT INTO route_publications (route_id, version, published_by, content) " + _SNAPSHOT
    )


def downgrade() -> None:
    op.drop_table("spot_acknowledgements")
    op.drop_table("route_package_fetches")
    op.drop_table("route_publications")
