"""Fleet core: users, trucks, runs, upload batches, observations, events, routes, segments.

``observations`` is range-partitioned by month of device time ``t``; its partitions
(``observations_YYYY_MM``) are created on demand by ``server.services.partitions`` and
are dropped with the parent on downgrade. See docs/server.md for why.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-13
"""

import sqlalchemy as sa
from alembic import op
from geoalchemy2 import Geometry
from sqlalchemy.dialects import postgresql

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_geospatial_table(
        "routes",
        sa.Column("id", sa.Integer(), sa.Identity(always=False), nullable=False),
        sa.Column("name", sa.String(length=128), nullable=False),
        sa.Column("description", sa.Text(), server_default="", nullable=False),
        sa.Column(
            "geom",
            Geometry(
                geometry_type="LINESTRINGZ",
                srid=4326,
                dimension=3,
                spatial_index=False,
                from_text="ST_GeomFromEWKT",
                name="geometry",
                nullable=False,
            ),
            nullable=False,
        ),
        sa.Column(
            "created_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.Column(
            "updated_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_routes")),
        sa.UniqueConstraint("name", name=op.f("uq_routes_name")),
    )
    op.create_geospatial_index(
        "idx_routes_geom",
        "routes",
        ["geom"],
        unique=False,
        postgresql_using="gist",
        postgresql_ops={},
    )
    op.create_table(
        "users",
        sa.Column("id", sa.Integer(), sa.Identity(always=False), nullable=False),
        sa.Column("username", sa.String(length=64), nullable=False),
        sa.Column("password_hash", sa.String(length=255), nullable=False),
        sa.Column("role", sa.String(length=16), nullable=False),
        sa.Column("is_active", sa.Boolean(), server_default=sa.text("true"), nullable=False),
        sa.Column(
            "created_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.CheckConstraint(
            "role IN ('admin', 'operator', 'supervisor')", name=op.f("ck_users_role")
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_users")),
        sa.UniqueConstraint("username", name=op.f("uq_users_username")),
    )
    op.create_geospatial_table(
        "treatment_segments",
        sa.Column("id", sa.Integer(), sa.Identity(always=False), nullable=False),
        sa.Column("route_id", sa.Integer(), nullable=False),
        sa.Column("kind", sa.String(length=16), nullable=False),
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
        sa.Column("start_m", sa.Float(), nullable=True),
        sa.Column("end_m", sa.Float(), nullable=True),
        sa.Column("source", sa.String(length=8), server_default="manual", nullable=False),
        sa.Column(
            "params",
            postgresql.JSONB(astext_type=sa.Text()),
            server_default=sa.text("'{}'::jsonb"),
            nullable=False,
        ),
        sa.Column("enabled", sa.Boolean(), server_default=sa.text("true"), nullable=False),
        sa.Column(
            "created_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.Column(
            "updated_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.CheckConstraint(
            "kind IN ('curve', 'grade', 'stop_sign', 'traffic_light', 'bridge', 'intersection', 'wind_drift', 'custom')",
            name=op.f("ck_treatment_segments_kind"),
        ),
        sa.CheckConstraint(
            "source IN ('auto', 'manual')", name=op.f("ck_treatment_segments_source")
        ),
        sa.ForeignKeyConstraint(
            ["route_id"],
            ["routes.id"],
            name=op.f("fk_treatment_segments_route_id_routes"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_treatment_segments")),
    )
    op.create_geospatial_index(
        "idx_treatment_segments_geom",
        "treatment_segments",
        ["geom"],
        unique=False,
        postgresql_using="gist",
        postgresql_ops={},
    )
    op.create_index(
        op.f("ix_treatment_segments_route_id"), "treatment_segments", ["route_id"], unique=False
    )
    op.create_geospatial_table(
        "trucks",
        sa.Column("id", sa.Integer(), sa.Identity(always=False), nullable=False),
        sa.Column("name", sa.String(length=64), nullable=False),
        sa.Column("applicator_kind", sa.String(length=16), nullable=False),
        sa.Column("wheel_to_applicator_m", sa.Float(), nullable=False),
        sa.Column("route_id", sa.Integer(), nullable=True),
        sa.Column("token_sha256", sa.String(length=64), nullable=False),
        sa.Column(
            "token_created_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.Column("is_active", sa.Boolean(), server_default=sa.text("true"), nullable=False),
        sa.Column(
            "created_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.Column("last_position_time", sa.DateTime(timezone=True), nullable=True),
        sa.Column(
            "last_position",
            Geometry(
                geometry_type="POINT",
                srid=4326,
                dimension=2,
                spatial_index=False,
                from_text="ST_GeomFromEWKT",
                name="geometry",
            ),
            nullable=True,
        ),
        sa.Column("last_mu", sa.REAL(), nullable=True),
        sa.Column("last_speed_mps", sa.REAL(), nullable=True),
        sa.Column("last_heading_deg", sa.REAL(), nullable=True),
        sa.Column("last_applicator_on", sa.Boolean(), nullable=True),
        sa.Column("last_applicator_reason", sa.String(length=16), nullable=True),
        sa.Column("last_report_at", sa.DateTime(timezone=True), nullable=True),
        sa.CheckConstraint(
            "applicator_kind IN ('zero_velocity', 'conventional')",
            name=op.f("ck_trucks_applicator_kind"),
        ),
        sa.CheckConstraint(
            "last_applicator_reason IN ('friction', 'gis', 'lookahead', 'manual', 'none')",
            name=op.f("ck_trucks_last_applicator_reason"),
        ),
        sa.CheckConstraint(
            "wheel_to_applicator_m >= 0", name=op.f("ck_trucks_wheel_to_applicator_m")
        ),
        sa.ForeignKeyConstraint(
            ["route_id"], ["routes.id"], name=op.f("fk_trucks_route_id_routes"), ondelete="SET NULL"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_trucks")),
        sa.UniqueConstraint("name", name=op.f("uq_trucks_name")),
        sa.UniqueConstraint("token_sha256", name=op.f("uq_trucks_token_sha256")),
    )
    op.create_index(op.f("ix_trucks_route_id"), "trucks", ["route_id"], unique=False)
    op.create_table(
        "runs",
        sa.Column("id", sa.BigInteger(), sa.Identity(always=False), nullable=False),
        sa.Column("truck_id", sa.Integer(), nullable=False),
        sa.Column("client_run_id", sa.String(length=64), nullable=False),
        sa.Column("calibration_id", sa.String(length=64), nullable=True),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("ended_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("observation_count", sa.BigInteger(), server_default="0", nullable=False),
        sa.Column("event_count", sa.Integer(), server_default="0", nullable=False),
        sa.Column(
            "first_received_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.Column(
            "last_received_at",
            sa.DateTime(timezone=True),
            server_default=sa.text("now()"),
            nullable=False,
        ),
        sa.ForeignKeyConstraint(
            ["truck_id"], ["trucks.id"], name=op.f("fk_runs_truck_id_trucks"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_runs")),
        sa.UniqueConstraint("truck_id", "client_run_id", name="uq_runs_truck_client"),
    )
    op.create_index(op.f("ix_runs_started_at"), "runs", ["started_at"], unique=False)
    op.create_index(op.f("ix_runs_truck_id"), "runs", ["truck_id"], unique=False)
    op.create_geospatial_table(
        "applicator_events",
        sa.Column("id", sa.BigInteger(), sa.Identity(always=False), nullable=False),
        sa.Column("run_id", sa.BigInteger(), nullable=False),
        sa.Column("t", sa.DateTime(timezone=True), nullable=False),
        sa.Column("received_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("event", sa.String(length=16), nullable=False),
        sa.Column("reason", sa.String(length=16), nullable=False),
        sa.Column(
            "geom",
            Geometry(
                geometry_type="POINT",
                srid=4326,
                dimension=2,
                spatial_index=False,
                from_text="ST_GeomFromEWKT",
                name="geometry",
            ),
            nullable=True,
        ),
        sa.CheckConstraint(
            "event IN ('applicator_on', 'applicator_off')", name=op.f("ck_applicator_events_event")
        ),
        sa.CheckConstraint(
            "reason IN ('friction', 'gis', 'lookahead', 'manual', 'none')",
            name=op.f("ck_applicator_events_reason"),
        ),
        sa.ForeignKeyConstraint(
            ["run_id"],
            ["runs.id"],
            name=op.f("fk_applicator_events_run_id_runs"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_applicator_events")),
    )
    op.create_geospatial_index(
        "idx_applicator_events_geom",
        "applicator_events",
        ["geom"],
        unique=False,
        postgresql_using="gist",
        postgresql_ops={},
    )
    op.create_index(
        "ix_applicator_events_run_t", "applicator_events", ["run_id", "t"], unique=False
    )
    op.create_geospatial_table(
        "observations",
        sa.Column("run_id", sa.BigInteger(), nullable=False),
        sa.Column("t", sa.DateTime(timezone=True), nullable=False),
        sa.Column("fix_time", sa.DateTime(timezone=True), nullable=True),
        sa.Column("received_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column(
            "geom",
            Geometry(
                geometry_type="POINT",
                srid=4326,
                dimension=2,
                spatial_index=False,
                from_text="ST_GeomFromEWKT",
                name="geometry",
                nullable=False,
            ),
            nullable=False,
        ),
        sa.Column("mu", sa.REAL(), nullable=False),
        sa.Column("speed_mps", sa.REAL(), nullable=True),
        sa.Column("heading_deg", sa.REAL(), nullable=True),
        sa.Column("applicator_on", sa.Boolean(), server_default=sa.text("false"), nullable=False),
        sa.Column("applicator_reason", sa.String(length=16), server_default="none", nullable=False),
        sa.Column(
            "quality",
            postgresql.ARRAY(sa.String(length=32)),
            server_default=sa.text("'{}'::varchar[]"),
            nullable=False,
        ),
        sa.Column("calibration_id", sa.String(length=64), nullable=True),
        sa.CheckConstraint(
            "applicator_reason IN ('friction', 'gis', 'lookahead', 'manual', 'none')",
            name=op.f("ck_observations_applicator_reason"),
        ),
        sa.ForeignKeyConstraint(
            ["run_id"], ["runs.id"], name=op.f("fk_observations_run_id_runs"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("run_id", "t", name=op.f("pk_observations")),
        postgresql_partition_by="RANGE (t)",
    )
    op.create_geospatial_index(
        "idx_observations_geom",
        "observations",
        ["geom"],
        unique=False,
        postgresql_using="gist",
        postgresql_ops={},
    )
    op.create_index(
        "ix_observations_t_brin", "observations", ["t"], unique=False, postgresql_using="brin"
    )
    op.create_table(
        "upload_batches",
        sa.Column("id", sa.BigInteger(), sa.Identity(always=False), nullable=False),
        sa.Column("batch_id", sa.Uuid(), nullable=False),
        sa.Column("truck_id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.BigInteger(), nullable=False),
        sa.Column("content_sha256", sa.String(length=64), nullable=False),
        sa.Column("observation_count", sa.Integer(), nullable=False),
        sa.Column("event_count", sa.Integer(), nullable=False),
        sa.Column("received_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["run_id"], ["runs.id"], name=op.f("fk_upload_batches_run_id_runs"), ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["truck_id"],
            ["trucks.id"],
            name=op.f("fk_upload_batches_truck_id_trucks"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_upload_batches")),
        sa.UniqueConstraint("batch_id", name=op.f("uq_upload_batches_batch_id")),
    )
    op.create_index(op.f("ix_upload_batches_run_id"), "upload_batches", ["run_id"], unique=False)
    op.create_index(
        op.f("ix_upload_batches_truck_id"), "upload_batches", ["truck_id"], unique=False
    )


def downgrade() -> None:
    op.drop_index(op.f("ix_upload_batches_truck_id"), table_name="upload_batches")
    op.drop_index(op.f("ix_upload_batches_run_id"), table_name="upload_batches")
    op.drop_table("upload_batches")
    op.drop_index("ix_observations_t_brin", table_name="observations", postgresql_using="brin")
    op.drop_geospatial_index(
        "idx_observations_geom",
        table_name="observations",
        postgresql_using="gist",
        column_name="geom",
    )
    op.drop_geospatial_table("observations")
    op.drop_index("ix_applicator_events_run_t", table_name="applicator_events")
    op.drop_geospatial_index(
        "idx_applicator_events_geom",
        table_name="applicator_events",
        postgresql_using="gist",
        column_name="geom",
    )
    op.drop_geospatial_table("applicator_events")
    op.drop_index(op.f("ix_runs_truck_id"), table_name="runs")
    op.drop_index(op.f("ix_runs_started_at"), table_name="runs")
    op.drop_table("runs")
    op.drop_index(op.f("ix_trucks_route_id"), table_name="trucks")
    op.drop_geospatial_table("trucks")
    op.drop_index(op.f("ix_treatment_segments_route_id"), table_name="treatment_segments")
    op.drop_geospatial_index(
        "idx_treatment_segments_geom",
        table_name="treatment_segments",
        postgresql_using="gist",
        column_name="geom",
    )
    op.drop_geospatial_table("treatment_segments")
    op.drop_table("users")
    op.drop_geospatial_index(
        "idx_routes_geom", table_name="routes", postgresql_using="gist", column_name="geom"
    )
    op.drop_geospatial_table("routes")
