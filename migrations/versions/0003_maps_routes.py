"""Friction maps and routes: road pieces and their aggregates, slippery spots, run-hour
figures, the refresh queue (fed by statement triggers), route assignments and route
package versions.

Revision ID: 0003_maps
Revises: 0002
Create Date: 2026-12-13
"""

import sqlalchemy as sa
from alembic import op
from geoalchemy2 import Geometry

revision = "0003_maps"
down_revision = "0002"
branch_labels = None
depends_on = None


QUEUED_TABLES = ("observations", "applicator_events")
QUEUE_FUNCTION = """
CREATE OR REPLACE FUNCTION fm_queue_map_refresh() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    INSERT INTO map_refresh_queue (run_id)
    SELECT DISTINCT run_id FROM new_rows
    ON CONFLICT (run_id) DO NOTHING;
    RETURN NULL;
END
$$
"""


def upgrade() -> None:
    op.create_geospatial_table(
        "road_pieces",
        sa.Column("id", sa.BigInteger(), sa.Identity(always=False), nullable=False),
        sa.Column("route_id", sa.Integer(), nullable=False),
        sa.Column("seq", sa.Integer(), nullable=False),
        sa.Column("start_m", sa.Float(), nullable=False),
        sa.Column("end_m", sa.Float(), nullable=False),
        sa.Column(
            "geom",
            Geometry(
                geometry_type="LINESTRING",
                srid=4326,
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
            name=op.f("fk_road_pieces_route_id_routes"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_road_pieces")),
        sa.UniqueConstraint("route_id", "seq", name="uq_road_pieces_route_seq"),
    )
    op.create_geospatial_index(
        "idx_road_pieces_geom",
        "road_pieces",
        ["geom"],
        unique=False,
        postgresql_using="gist",
        postgresql_ops={},
    )
    op.create_table(
        "route_assignments",
        sa.Column("route_id", sa.Integer(), nullable=False),
        sa.Column("truck_id", sa.Integer(), nullable=False),
        sa.ForeignKeyConstraint(
            ["route_id"],
            ["routes.id"],
            name=op.f("fk_route_assignments_route_id_routes"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["truck_id"],
            ["trucks.id"],
            name=op.f("fk_route_assignments_truck_id_trucks"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("route_id", "truck_id", name=op.f("pk_route_assignments")),
    )
    op.create_index(
        "ix_route_assignments_truck_id", "route_assignments", ["truck_id"], unique=False
    )
    op.create_table(
        "route_package_versions",
        sa.Column("truck_id", sa.Integer(), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("content_sha256", sa.String(length=64), nullable=False),
        sa.Column(
            "updated_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.ForeignKeyConstraint(
            ["truck_id"],
            ["trucks.id"],
            name=op.f("fk_route_package_versions_truck_id_trucks"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("truck_id", name=op.f("pk_route_package_versions")),
    )
    op.create_table(
        "map_refresh_queue",
        sa.Column("run_id", sa.BigInteger(), nullable=False),
        sa.Column(
            "queued_at", sa.DateTime(timezone=True), server_default=sa.text("now()"), nullable=False
        ),
        sa.ForeignKeyConstraint(
            ["run_id"],
            ["runs.id"],
            name=op.f("fk_map_refresh_queue_run_id_runs"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("run_id", name=op.f("pk_map_refresh_queue")),
    )
    op.create_table(
        "road_piece_stats",
        sa.Column("piece_id", sa.BigInteger(), nullable=False),
        sa.Column("hour", sa.DateTime(timezone=True), nullable=False),
        sa.Column("run_id", sa.BigInteger(), nullable=False),
        sa.Column("truck_id", sa.Integer(), nullable=False),
        sa.Column("n", sa.Integer(), nullable=False),
        sa.Column("min_mu", sa.REAL(), nullable=False),
        sa.Column("first_t", sa.DateTime(timezone=True), nullable=False),
        sa.Column("last_t", sa.DateTime(timezone=True), nullable=False),
        sa.Column("last_mu", sa.REAL(), nullable=False),
        sa.Column("treated", sa.Boolean(), nullable=False),
        sa.ForeignKeyConstraint(
            ["piece_id"],
            ["road_pieces.id"],
            name=op.f("fk_road_piece_stats_piece_id_road_pieces"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["run_id"],
            ["runs.id"],
            name=op.f("fk_road_piece_stats_run_id_runs"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("piece_id", "hour", "run_id", name=op.f("pk_road_piece_stats")),
    )
    op.create_index("ix_road_piece_stats_run_id", "road_piece_stats", ["run_id"], unique=False)
    op.create_table(
        "run_hour_stats",
        sa.Column("run_id", sa.BigInteger(), nullable=False),
        sa.Column("hour", sa.DateTime(timezone=True), nullable=False),
        sa.Column("truck_id", sa.Integer(), nullable=False),
        sa.Column("distance_m", sa.Float(), nullable=False),
        sa.Column("low_m", sa.Float(), nullable=False),
        sa.Column("low_treated_m", sa.Float(), nullable=False),
        sa.ForeignKeyConstraint(
            ["run_id"], ["runs.id"], name=op.f("fk_run_hour_stats_run_id_runs"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("run_id", "hour", name=op.f("pk_run_hour_stats")),
    )
    op.create_index("ix_run_hour_stats_hour", "run_hour_stats", ["hour"], unique=False)
    op.create_geospatial_table(
        "slippery_spots",
        sa.Column("id", sa.BigInteger(), sa.Identity(always=False), nullable=False),
        sa.Column("run_id", sa.BigInteger(), nullable=False),
        sa.Column("truck_id", sa.Integer(), nullable=False),
        sa.Column("t_start", sa.DateTime(timezone=True), nullable=False),
        sa.Column("t_end", sa.DateTime(timezone=True), nullable=False),
        sa.Column("start_m", sa.Float(), nullable=False),
        sa.Column("end_m", sa.Float(), nullable=False),
        sa.Column("length_m", sa.Float(), nullable=False),
        sa.Column("min_mu", sa.REAL(), nullable=False),
        sa.Column("threshold", sa.REAL(), nullable=False),
        sa.Column("status", sa.String(length=8), nullable=False),
        sa.Column("treated_m", sa.Float(), nullable=False),
        sa.Column("untreated_m", sa.Float(), nullable=False),
        sa.Column(
            "geom",
            Geometry(
                geometry_type="LINESTRING",
                srid=4326,
                dimension=2,
                spatial_index=False,
                from_text="ST_GeomFromEWKT",
                name="geometry",
                nullable=False,
            ),
            nullable=False,
        ),
        sa.CheckConstraint(
            "status IN ('fully', 'partly', 'not')", name=op.f("ck_slippery_spots_status")
        ),
        sa.ForeignKeyConstraint(
            ["run_id"], ["runs.id"], name=op.f("fk_slippery_spots_run_id_runs"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_slippery_spots")),
    )
    op.create_geospatial_index(
        "idx_slippery_spots_geom",
        "slippery_spots",
        ["geom"],
        unique=False,
        postgresql_using="gist",
        postgresql_ops={},
    )
    op.create_index("ix_slippery_spots_run_id", "slippery_spots", ["run_id"], unique=False)
    op.create_index("ix_slippery_spots_t_end", "slippery_spots", ["t_end"], unique=False)
    # a run whose observations or events change is queued for a map refresh; a statement
    # trigger with a transition table costs one small INSERT per COPY, not one per row
    op.execute(QUEUE_FUNCTION)
    for table in QUEUED_TABLES:
        op.execute(
            f"CREATE TRIGGER {table}_queue_map_refresh AFTER INSERT ON {table} "
            "REFERENCING NEW TABLE AS new_rows FOR EACH STATEMENT "
            "EXECUTE FUNCTION fm_queue_map_refresh()"
        )


def downgrade() -> None:
    for table in QUEUED_TABLES:
        op.execute(f"DROP TRIGGER IF EXISTS {table}_queue_map_refresh ON {table}")
    op.execute("DROP FUNCTION IF EXISTS fm_queue_map_refresh()")
    op.drop_index("ix_slippery_spots_t_end", table_name="slippery_spots")
    op.drop_index("ix_slippery_spots_run_id", table_name="slippery_spots")
    op.drop_geospatial_index(
        "idx_slippery_spots_geom",
        table_name="slippery_spots",
        postgresql_using="gist",
        column_name="geom",
    )
    op.drop_geospatial_table("slippery_spots")
    op.drop_index("ix_run_hour_stats_hour", table_name="run_hour_stats")
    op.drop_table("run_hour_stats")
    op.drop_index("ix_road_piece_stats_run_id", table_name="road_piece_stats")
    op.drop_table("road_piece_stats")
    op.drop_table("map_refresh_queue")
    op.drop_table("route_package_versions")
    op.drop_index("ix_route_assignments_truck_id", table_name="route_assignments")
    op.drop_table("route_assignments")
    op.drop_geospatial_index(
        "idx_road_pieces_geom",
        table_name="road_pieces",
        postgresql_using="gist",
        column_name="geom",
    )
    op.drop_geospatial_table("road_pieces")
