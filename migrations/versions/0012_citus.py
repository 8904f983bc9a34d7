"""Ready for Citus: the write-heavy tables carry the truck, and their keys include it.

Citus distributes a table by one column and can only enforce keys that include it. The
truck is the natural tenant: every upload, and most reads (a truck's runs, its latest
state), name one truck. So ``truck_id`` becomes the distribution column of ``runs``,
``observations`` and ``applicator_events``:

* ``observations`` and ``applicator_events`` get ``truck_id`` (filled from their run),
  primary keys ``(truck_id, run_id, t)`` and ``(truck_id, id)``, and a foreign key
  ``(truck_id, run_id) -> runs (truck_id, id)``; ``runs`` gets the unique key
  ``(truck_id, id)`` that the foreign keys need.
* The upload path writes ``truck_id`` itself; for other writers (seeding tools, old
  scripts) a trigger fills it from the run when left out (on plain PostgreSQL only).

On plain PostgreSQL this changes no behaviour (same rows, same uniqueness: a run id is
unique anyway). Where the ``citus`` extension is installed, the tables are distributed
(co-located by ``truck_id``) and the small, read-mostly tables made reference tables;
see docs/scaling.md for what that takes and which queries fan out.

Revision ID: 0012_citus
Revises: 0011_material
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op

revision = "0012_citus"
down_revision = "0011_material"
branch_labels = None
depends_on = None

DISTRIBUTED_TABLES = ("runs", "observations", "applicator_events")
"""Distributed by ``truck_id``, co-located (a run's rows live on its truck's shard)."""
REFERENCE_TABLES = ("trucks", "users", "routes", "treatment_segments", "road_pieces")
"""Small, read-mostly, joined by everything: one full copy on every node."""

_FILL_TRUCK = """
CREATE FUNCTION fill_truck_id() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    SELECT truck_id INTO NEW.truck_id FROM runs WHERE id = NEW.run_id;
    RETURN NEW;
END $$
"""


_RUN_ONLY_REFERENCES = """
SELECT DISTINCT c.conrelid::regclass::text FROM pg_constraint c
WHERE c.contype = 'f' AND c.confrelid = 'runs'::regclass
  AND NOT c.conrelid::regclass::text = ANY(:distributed)
  AND NOT EXISTS (SELECT 1 FROM pg_attribute a WHERE a.attrelid = c.conrelid
                  AND a.attnum = ANY(c.conkey) AND a.attname = 'truck_id')
ORDER BY 1
"""
"""Tables whose foreign key names a run by its id alone: Citus cannot co-locate them."""


def _citus() -> bool:
    bind = op.get_bind()
    return bool(
        bind.execute(sa.text("SELECT 1 FROM pg_extension WHERE extname = 'citus'")).scalar()
    )


def upgrade() -> None:
    op.create_unique_constraint(op.f("uq_runs_truck_id"), "runs", ["truck_id", "id"])
    for table in ("observations", "applicator_events"):
        op.add_column(table, sa.Column("truck_id", sa.Integer(), nullable=True))
        op.execute(f"UPDATE {table} x SET truck_id = r.truck_id FROM runs r WHERE r.id = x.run_id")
        op.alter_column(table, "truck_id", nullable=False)
    keys = {"observations": ["truck_id", "run_id", "t"], "applicator_events": ["truck_id", "id"]}
    for table, key in keys.items():
        op.drop_constraint(op.f(f"fk_{table}_run_id_runs"), table, type_="foreignkey")
        op.drop_constraint(op.f(f"pk_{table}"), table, type_="primary")
        op.create_primary_key(op.f(f"pk_{table}"), table, key)
        op.create_foreign_key(
            op.f(f"fk_{table}_truck_id_runs"),
            table,
            "runs",
            ["truck_id", "run_id"],
            ["truck_id", "id"],
            ondelete="CASCADE",
        )
    if _citus():
        blocking = op.get_bind().execute(
            sa.text(_RUN_ONLY_REFERENCES), {"distributed": list(DISTRIBUTED_TABLES)}
        )
        if names := list(blocking.scalars()):
            raise RuntimeError(
                f"cannot distribute runs by truck_id yet: {', '.join(names)} refer to a run "
                "by its id alone; give them truck_id first (docs/scaling.md)"
            )
        for table in REFERENCE_TABLES:
            op.execute(f"SELECT create_reference_table('{table}')")
        op.execute("SELECT create_distributed_table('runs', 'truck_id')")
        for table in DISTRIBUTED_TABLES[1:]:
            op.execute(
                f"SELECT create_distributed_table('{table}', 'truck_id', colocate_with => 'runs')"
            )
        return
    op.execute(_FILL_TRUCK)
    for table in ("observations", "applicator_events"):
        op.execute(
            f"CREATE TRIGGER {table}_fill_truck_id BEFORE INSERT ON {table} FOR EACH ROW "
            "WHEN (NEW.truck_id IS NULL) EXECUTE FUNCTION fill_truck_id()"
        )


def downgrade() -> None:
    for table in ("observations", "applicator_events"):
        op.execute(f"DROP TRIGGER IF EXISTS {table}_fill_truck_id ON {table}")
    op.execute("DROP FUNCTION IF EXISTS fill_truck_id()")
    keys = {"observations": ["run_id", "t"], "applicator_events": ["id"]}
    for table, key in keys.items():
        op.drop_constraint(op.f(f"fk_{table}_truck_id_runs"), table, type_="foreignkey")
        op.drop_constraint(op.f(f"pk_{table}"), table, type_="primary")
        op.create_primary_key(op.f(f"pk_{table}"), table, key)
        op.create_foreign_key(
            op.f(f"fk_{table}_run_id_runs"), table, "runs", ["run_id"], ["id"], ondelete="CASCADE"
        )
        op.drop_column(table, "truck_id")
    op.drop_constraint(op.f("uq_runs_truck_id"), "runs", type_="unique")
